# Universal DidymosNet± (issues #15/#16; session 19): session 17's recipe (universal_pm_s17_continue.yaml:
# the shipped `didymosnet_pm_universal` continued 10 x 40 steps, FAST patches two thirds of the mix, lr 5e-4
# restarted with linear decay, EDE near its end, validation on 10,000 + 10,000 pairs) with one change: the
# distillation teacher is `didymosnet_universal_v5` (session 17's better universal float net, the user tools'
# DidymosNet) instead of `didymosnet_universal` (v4). Data: docs/training.md, "Session 15 runs".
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
  weights: pretrained:didymosnet_universal_v5
