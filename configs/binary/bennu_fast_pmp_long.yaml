# Session 8 long run (issue #15): continue the shipped didymosnet_pmp (recipe "warm",
# 4 epochs) for 10 more epochs with the same data and loss (distillation hurt ±′ in the ablation);
# every tensor copied from the shipped file; the EDE k/t schedule restarts over the 10 epochs. Data: Bennu FAST 31η patches
# of the 100k build (scripts/build_standard_datasets.sh with DETECTOR=fast, OUT=/work/data/dn_v2).
# seed 0 as before, so the validation split is the one the shipped file never trained on.
model: didymosnet_pmp
data:
  train: /work/data/dn_v2/bennu_fast.h5
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
train:
  epochs: 10
  batch_pairs: 512
  lr: 0.001
  seed: 0
  threads: 1
  compile: true
init:
  weights: pretrained:didymosnet_pmp
