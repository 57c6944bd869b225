# Leave-one-body-out run for issue #16 (session 11): universal_didymosnet_v2.yaml without the
# 67p renders (train_other/67p_*), the other shares as there (the trainer normalises them).
# stop_after 1: the first 60 steps of v2's 240-step schedule, the epoch v2 shipped as its model.pt,
# so this run and v2's epoch 1 differ only in the left-out body. Test: heldout2/67p_{fast,sift}.h5.
model: didymosnet
data:
  train: [/work/data/dn_v2/bennu_sift.h5, /work/data/dn_v2/bennu_fast.h5, /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
    /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5, /work/data/train_other/phobos_sift.h5,
    /work/data/train_other/phobos_fast.h5, /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
    /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.125, 0.125, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075, 0.05, 0.05, 0.025, 0.025]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init: {weights: 'pretrained:didymosnet'}
train: {epochs: 4, max_steps_per_epoch: 60, batch_pairs: 512, lr: 0.002, seed: 0, threads: 1, compile: true, ede_from: 0.9,
  stop_after: 1}
