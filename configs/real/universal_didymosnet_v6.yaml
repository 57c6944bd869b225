# Universal DidymosNet v6 (issue #16; session 21): v5 continued with the real homographic patches given
# three times their v5 share of the mix (TAG training frames 0-17 and NEAR MSI, 0.10 -> 0.30 of each batch;
# the rendered bodies scaled down in proportion), self-distilled x100 from the Bennu-only `didymosnet` as
# in v4/v5 so that the rendered bodies are not forgotten, lr 5e-4 restarted (linear decay), EDE near its
# end. Why: on the held-out TAG frames the v5 descriptor adds only 1.02-1.04x F-inliers over SIFT's own
# descriptor on the same `dog+` keypoints (docs/evaluation.md, "Session 19"), so more real-domain patches are
# the lever tried here. Selection: validation FPR95, then the TAG *training* frames (never the held-out
# halves). Data: docs/training.md, "Session 15 runs".
model: didymosnet
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.14, 0.0933, 0.07, 0.0467, 0.07, 0.0467, 0.07, 0.0467, 0.07, 0.0467, 0.12, 0.08, 0.06, 0.04]
  val_fraction: 0.05
  val_pairs: 10000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_universal_v5
train:
  epochs: 6
  max_steps_per_epoch: 60
  batch_pairs: 512
  lr: 0.0005
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
distill:
  weight: 100
  teacher: didymosnet
  weights: pretrained:didymosnet
