# Universal DidymosNet, third try (issue #16; session 11). Changes from universal_didymosnet_v2.yaml,
# after its session-10 result (better than the Bennu-only net on the four FAST files and Phobos SIFT,
# worse on 67P SIFT +4.4 and Itokawa SIFT +1.9; the weight-space midpoint of v2 and the shipped net,
# WiSE-FT, was as mixed: docs/evaluation.md, "Session 11"):
#   * SIFT patches 0.6 of every body's share (v2: 0.5): Table 1's SIFT columns are where v2 lost;
#   * lr 0.0007 instead of 0.002 (a smaller step from the shipped net), over 2 epochs of 60 steps;
#   * the real share 0.1 (v2 0.15), Bennu 0.3 (v2 0.25), each other body 0.15 as in v2.
# Data as in v2 (outside the repo; commands in docs/training.md, "Session 10 runs").
model: didymosnet
data:
  train: [/work/data/dn_v2/bennu_sift.h5, /work/data/dn_v2/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.18, 0.12, 0.09, 0.06, 0.09, 0.06, 0.09, 0.06, 0.09, 0.06, 0.04, 0.027, 0.02, 0.013]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet
train:
  epochs: 2
  max_steps_per_epoch: 60
  batch_pairs: 512
  lr: 0.0007
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
