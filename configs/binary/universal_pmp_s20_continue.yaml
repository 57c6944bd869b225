# Universal DidymosNet±′ continued (issue #15; session 20): `didymosnet_pmp_universal` (the staged run of
# universal_pmp_s20_from_pm2.yaml, kept epoch 9) continued with the continuation recipe of sessions 16-19:
# every tensor, lr 5e-4 restarted with linear decay, EDE near its end (ede_from 0.9), the same universal mix
# (FAST two thirds) and distillation x20 from `didymosnet_universal_v5`; 8 x 40 steps, validation on
# 10,000 + 10,000 pairs. Its files missed "at most SIFT's FPR95" only on Phobos (by 1.5 and 0.3 points).
# Data: docs/training.md, "Session 15 runs".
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
  weights: pretrained:didymosnet_pmp_universal
train:
  epochs: 8
  max_steps_per_epoch: 40
  batch_pairs: 512
  lr: 0.0005
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
distill:
  weight: 20
  teacher: didymosnet
  weights: pretrained:didymosnet_universal_v5
