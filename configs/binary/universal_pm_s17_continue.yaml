# Universal DidymosNet± (issues #15/#16; session 17): the shipped `didymosnet_pm_universal` (session 16's
# universal_pm_long_fast.yaml, kept epoch 4) continued with the same recipe for 10 x 40 more steps: distilled
# x20 from `didymosnet_universal`, FAST patches two thirds of the mix, lr 5e-4 restarted (linear decay), EDE
# near its end. Validation on 10,000 + 10,000 pairs instead of 2,000 (session 16: 2,000 pairs move the
# epoch pick by +-5 points at a flat loss). Data: docs/training.md, "Session 15 runs".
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
  weights: pretrained:didymosnet_pm_universal
train:
  epochs: 10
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
