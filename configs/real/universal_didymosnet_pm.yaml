# Universal DidymosNet± (issues #15/#16): the binary-net recipe (docs/training.md, "Binary nets") on
# every bundled body's FAST patches plus the real homographic ones; continues the shipped
# Bennu-only didymosnet_pm (warm start: every tensor copied), distilled from the shipped DidymosNet.
# Data: as configs/real/universal_didymosnet.yaml with --detector fast:
#   /work/data/dn_v2/bennu_fast.h5, /work/data/train_other/<body>_fast.h5 (SEED=1),
#   /work/data/real/tag_train_fast.h5 (TAG frames 0-17), /work/data/real/near_fast.h5
model: didymosnet_pm
data:
  train: [/work/data/dn_v2/bennu_fast.h5, /work/data/train_other/eros_fast.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_fast.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_fast.h5, /work/data/real/near_fast.h5]
  weights: [0.3, 0.075, 0.075, 0.075, 0.075, 0.3, 0.1]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_pm
distill:
  weight: 20.0
  teacher: didymosnet
  weights: pretrained:didymosnet
train:
  epochs: 2
  batch_pairs: 512
  lr: 0.001
  seed: 0
  threads: 1
  compile: true
