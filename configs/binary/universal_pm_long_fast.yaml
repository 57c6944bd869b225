# Universal DidymosNet± (issues #15/#16; session 16): session 15's universal ± (s15_universal_pm, kept epoch
# 2; every tensor) continued for 6 × 40 more steps, distilled ×20 from `didymosnet_universal`, with FAST
# patches two thirds of the mix (session 15's half-half mix lost on three FAST files, where the net runs).
# EDE continued near its end (ede_from 0.9), lr 5e-4. Data: docs/training.md, "Session 15 runs" (the v4 files).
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
  val_pairs: 2000
  max_perspective: 60
init:
  weights: /work/runs/s15_universal_pm/model.pt
train:
  epochs: 6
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
  weights: pretrained:didymosnet_universal
