# Universal DidymosNet (issue #16): every bundled body rendered, plus real images through random
# homographies; warm start from the shipped Bennu-only DidymosNet (docs/training.md, "Mixing sources").
# Data (all outside the repo; commands in docs/training.md, "Universal weights"):
#   /work/data/dn_v2/bennu_sift.h5            Bennu 100k build (scripts/build_standard_datasets.sh, SEED=0)
#   /work/data/train_other/<body>_sift.h5     one 60-image chunk per body, SEED=1 (render seeds 1000+;
#                                             the held-out test sets use SEED=0)
#   /work/data/real/tag_train_sift.h5         TAG frames 0-17 (make-patches --homographic, --views 8)
#   /work/data/real/near_sift.h5              the 2 NEAR MSI frames (make-patches --homographic, --views 16)
# Shares per batch: Bennu 0.3, the four other bodies 0.075 each, TAG 0.3, NEAR 0.1.
# Fine-tuning budget: 4 epochs at lr 0.002 (an 8-epoch run at lr 0.005 made no progress in its first
# epoch: mixed-validation FPR95 12.2 -> 12.3 %, the EDE schedule still soft; it was stopped).
model: didymosnet
data:
  train: [/work/data/dn_v2/bennu_sift.h5, /work/data/train_other/eros_sift.h5, /work/data/train_other/itokawa_sift.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/phobos_sift.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/near_sift.h5]
  weights: [0.3, 0.075, 0.075, 0.075, 0.075, 0.3, 0.1]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet
train:
  epochs: 4
  batch_pairs: 512
  lr: 0.002
  seed: 0
  threads: 2
  compile: true
