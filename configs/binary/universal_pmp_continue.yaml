# Universal DidymosNet±′ (issues #15/#16; session 16), the control: the shipped DidymosNet±′ (every tensor)
# continued on the universal mix of every body + real frames (the mix of universal_pm_distill_universal.yaml:
# FAST and SIFT patches half each), no distillation (the ±′ ablation of session 6 found distillation from
# the float net no help for ±′). EDE continued near its end (ede_from 0.9), lr 5e-4 (the shipped ±′ used
# 1e-3; 1e-2 collapses), 8 × 40 steps. Data: docs/training.md, "Session 15 runs" (the v4 files).
model: didymosnet_pmp
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.15, 0.15, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.035, 0.035, 0.015, 0.015]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_pmp
train:
  epochs: 8
  max_steps_per_epoch: 40
  batch_pairs: 512
  lr: 0.0005
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
