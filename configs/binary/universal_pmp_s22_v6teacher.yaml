# Universal DidymosNet±′ with the v6 teacher (issue #15; session 22): session 20's shipped recipe
# (universal_pmp_s20_from_pm2.yaml: from `didymosnet_pm_universal_v2`, 10 x 40 steps, lr 1e-3 with linear decay,
# the full EDE schedule, the universal mix with FAST patches two thirds, distillation x20) with the teacher
# `didymosnet_universal_v6` (validation 10.77 %) instead of v5 (11.83 %). Same data, seed and steps, so it
# measures the teacher against the shipped `didymosnet_pmp_universal`. Data: docs/training.md, "Session 15 runs".
model: didymosnet_pmp
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.10, 0.20, 0.05, 0.10, 0.05, 0.10, 0.05, 0.10, 0.05, 0.10, 0.023, 0.047, 0.01, 0.02]
  val_fraction: 0.05
  val_pairs: 10000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_pm_universal_v2
train:
  epochs: 10
  max_steps_per_epoch: 40
  batch_pairs: 512
  lr: 0.001
  seed: 0
  threads: 1
  compile: true
distill:
  weight: 20
  teacher: didymosnet
  weights: pretrained:didymosnet_universal_v6
