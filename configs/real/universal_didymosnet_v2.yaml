# Universal DidymosNet, second try (issue #16; session 10). Changes from universal_didymosnet.yaml,
# after its session-7 result (better than the Bennu-only net on 2 of 8 held-out files, worst on the
# FAST files):
#   * FAST as well as SIFT patches of every body (Table 1 scores both kinds of keypoint);
#   * the real homographic share cut from 0.4 to 0.15 (it rewards 2-D warp invariance only);
#   * the EDE schedule continues where the warm-start net's ended (train.ede_from 0.9: the shipped
#     DidymosNet stopped at epoch 44 of 48, position 0.92) instead of restarting soft.
# Data (outside the repo; commands in docs/training.md, "Session 10 runs"):
#   /work/data/dn_v2/bennu_{sift,fast}.h5      the Bennu 100k builds (build_standard_datasets.sh, SEED=0)
#   /work/data/train_other/<body>_{sift,fast}.h5  one 60-image chunk per body, SEED=1 (render seeds 1000+;
#                                              the held-out test sets use SEED=0)
#   /work/data/real/tag_train_{sift,fast}.h5   TAG frames 0-17 (make-patches --homographic --views 8)
#   /work/data/real/near_{sift,fast}.h5        the 2 NEAR MSI frames (make-patches --homographic --views 16)
# Shares per batch: Bennu 0.25, each other body 0.15, TAG 0.1, NEAR 0.05 (each split SIFT/FAST).
model: didymosnet
data:
  train: [/work/data/dn_v2/bennu_sift.h5, /work/data/dn_v2/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.125, 0.125, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.05, 0.05, 0.025, 0.025]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet
train:
  epochs: 4
  max_steps_per_epoch: 60
  batch_pairs: 512
  lr: 0.002
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
