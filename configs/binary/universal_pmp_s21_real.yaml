# Universal DidymosNet±′, real-heavy continuation (issues #15/#16; session 21): `didymosnet_pmp_universal`
# (session 20, kept epoch 9) continued with the continuation recipe of sessions 16-20 (every tensor, lr 5e-4
# restarted with linear decay, EDE near its end, distillation x20 from `didymosnet_universal_v5`), but with
# the real homographic patches (TAG training frames 0-17, NEAR MSI) at three times their session-20 share:
# 0.10 -> 0.30 of each batch, FAST two thirds within every source as before. Why: on the held-out TAG frames
# the universal ±′ has only 1.04-1.08x SIFT's F-inliers per pair (docs/evaluation.md, "Session 20").
# Selection: validation FPR95 (the same validation pairs as session 20's runs: the split is per track and
# the pairs do not depend on the mix), then the TAG *training* frames; never the held-out halves.
# 8 x 40 steps. Data: docs/training.md, "Session 15 runs".
model: didymosnet_pmp
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.0778, 0.1556, 0.0389, 0.0778, 0.0389, 0.0778, 0.0389, 0.0778, 0.0389, 0.0778, 0.07, 0.14, 0.03, 0.06]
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
