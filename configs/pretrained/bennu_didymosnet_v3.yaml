# Shipped pretrained weights for didymosnet (docs/training.md, "Pretrained weights").
# Trained on rendered Bennu, the 100k build (scripts/build_standard_datasets.sh with its defaults,
# orientation check 30°; here OUT=/work/data/dn_v2); the other bodies are held out.
# Budget: one run alone on the 2-core CPU (two threads), 48 epochs (3.4× the v2 run's 14),
# from scratch. Paper: 200 epochs on ~570k patches.
model: didymosnet
data:
  train: /work/data/dn_v2/bennu_sift.h5
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
train:
  epochs: 48
  batch_pairs: 512
  lr: 0.01
  seed: 0
  threads: 2
  compile: true
