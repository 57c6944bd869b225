# Session 13 experiment (issues #15/#16): does fine-tuning the shipped DidymosNet± on real homographic
# FAST patches of the TAG training frames raise its SfM points on the held-out TAG frames? Warm start from
# the shipped didymosnet_pm (every tensor), distilled from the shipped DidymosNet; 40 steps.
# Data (frames 22-41 held out; benchmarks/tag_colmap.py --frames heldout scores it):
#   didymosnet make-patches --homographic "$(didymosnet data tag_gif)" --frames 0-17 --mask tag --body bennu \
#       --views 8 --detector fast --out /work/data/real/tag_train_fast.h5      # 53,246 patches
# Run: didymosnet train configs/real/tag_didymosnet_pm.yaml --run-dir /work/runs/s13_tag_pm
model: didymosnet_pm
data:
  train: /work/data/real/tag_train_fast.h5
  val_fraction: 0.05
  val_pairs: 2000
init:
  weights: pretrained:didymosnet_pm
distill:
  weight: 20.0
  teacher: didymosnet
  weights: pretrained:didymosnet
train:
  epochs: 2
  max_steps_per_epoch: 20
  batch_pairs: 512
  lr: 0.001
  seed: 0
  threads: 2
