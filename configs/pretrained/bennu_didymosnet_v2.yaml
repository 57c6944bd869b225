# Previously shipped didymosnet weights (session 4), superseded by bennu_didymosnet_v3.yaml; kept as the
# 14-epoch comparison run of docs/training.md (its metrics: docs/results/training/bennu_didymosnet_v2.csv).
# Trained on rendered Bennu, the 100k build (scripts/build_standard_datasets.sh with its defaults,
# orientation check 30°; here OUT=/work/data/dn_v2); the other bodies are held out.
# Budget: one session on a 2-core CPU, hynet and didymosnet side by side with one thread each,
# 14 epochs each (equal steps). Paper: 200 epochs on ~570k patches.
model: didymosnet
data:
  train: /work/data/dn_v2/bennu_sift.h5
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
train:
  epochs: 14
  batch_pairs: 512
  lr: 0.01
  seed: 0
  threads: 1
  compile: true
