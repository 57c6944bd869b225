# Binary-net recipe (issue #15; session 10): continue the shipped didymosnet_pm on a FAST + SIFT
# mixture of the Bennu patches (half of every batch from each), with the EDE schedule continuing
# where the shipped run's ended (4 of 4 epochs planned: position 0.75) instead of restarting soft
# as the session-8 continuation did (bennu_fast_pm_long.yaml: worse on the held-out bodies).
# No distillation (its teacher pass costs ~45 min on a CPU without VPOPCNTDQ).
# Data: scripts/build_standard_datasets.sh with DETECTOR=fast and DETECTOR=sift, OUT=/work/data/dn_v2.
model: didymosnet_pm
data:
  train: [/work/data/dn_v2/bennu_fast.h5, /work/data/dn_v2/bennu_sift.h5]
  weights: [0.5, 0.5]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_pm
train:
  epochs: 4
  max_steps_per_epoch: 60
  batch_pairs: 512
  lr: 0.0005
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.75
