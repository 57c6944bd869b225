# Budgeted CPU run (see docs/training.md): DidymosNet on one chunk of rendered Bennu patches.
model: didymosnet
data:
  train: /work/data/didymosnet/chunks/bennu_c00_sift.h5
  val_fraction: 0.05
  val_pairs: 5000
  max_perspective: 60
train:
  epochs: 15
  batch_pairs: 512
  lr: 0.01
  seed: 0
  threads: 2
  compile: true
