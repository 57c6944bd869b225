# Universal DidymosNet v5 (issue #16; session 17): the shipped `didymosnet_universal` (v4, weight 100, kept
# epoch 2 of 2 x 60 steps) continued with v4's recipe for 6 x 60 more steps: the same data and mix,
# self-distilled x100 from the Bennu-only `didymosnet` ("learning without forgetting"), lr 7e-4 restarted
# (linear decay), EDE near its end. Validation on 10,000 + 10,000 pairs (v4: 2,000). It is the teacher of the
# binary nets, whose FPR95 sits above it (docs/evaluation.md, "Session 16"). Data: docs/training.md,
# "Session 15 runs".
model: didymosnet
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.18, 0.12, 0.09, 0.06, 0.09, 0.06, 0.09, 0.06, 0.09, 0.06, 0.04, 0.027, 0.02, 0.013]
  val_fraction: 0.05
  val_pairs: 10000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_universal
train:
  epochs: 6
  max_steps_per_epoch: 60
  batch_pairs: 512
  lr: 0.0007
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
distill:
  weight: 100
  teacher: didymosnet
  weights: pretrained:didymosnet
