# Shipped pretrained weights for didymosnet_pmp (docs/training.md, "Pretrained weights").
# Trained on rendered Bennu (scripts/build_standard_datasets.sh, orientation check 30°); the other
# bodies are held out.
# Budget: one session on a 2-core CPU, two runs side by side with one thread each
# (scripts/train_pretrained.sh). Paper: 200 epochs on ~570k patches.
model: didymosnet_pmp
data:
  train: /work/data/didymosnet/bennu_sift.h5
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
train:
  epochs: 12
  batch_pairs: 512
  lr: 0.001   # 0.01 (paper) collapsed: val FPR95 100 % after 2 epochs (docs/training.md)
  seed: 0
  threads: 1
  compile: true
