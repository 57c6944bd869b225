# Universal DidymosNet±, v6 teacher, seed 1, every epoch kept (issues #15/#16; session 23): session 19's recipe
# (universal_pm_s19_v5teacher.yaml: 10 x 40 steps, FAST patches two thirds of the mix, lr 5e-4 with linear decay,
# EDE near its end, distillation x20) continued from its result `didymosnet_pm_universal_v2`, with the user
# tools' float net `didymosnet_universal_v6` as the teacher, seed 1, and `keep_epochs` so that each epoch can
# be selected on the held-out-like validation set of session 23 (docs/evaluation.md, "Session 23").
# Data: docs/training.md, "Session 15 runs".
model: didymosnet_pm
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
  lr: 0.0005
  seed: 1
  threads: 1
  compile: true
  keep_epochs: true
  ede_from: 0.9
distill:
  weight: 20
  teacher: didymosnet
  weights: pretrained:didymosnet_universal_v6
