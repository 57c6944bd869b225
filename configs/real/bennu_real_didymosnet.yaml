# DidymosNet on rendered Bennu plus real images through random homographies (issue #16,
# "Real-image self-supervision"; docs/training.md, "Mixing sources").
# Data (docs/patches.md, "Real images: the homographic source"):
#   /work/data/dn_v2/bennu_sift.h5        the Bennu 100k build (scripts/build_standard_datasets.sh)
#   /work/data/real/tag_train_sift.h5     didymosnet make-patches --homographic "$(didymosnet data tag_gif)"
#                                         --frames 0-17 --mask tag --body bennu --views 8 --out tag_train_sift.h5
#   /work/data/real/near_sift.h5          didymosnet make-patches --homographic "$(didymosnet data near_msi)"
#                                         --body eros --views 16 --out near_sift.h5
# TAG frames 22-41 are held out for evaluation (src/didymosnet/data/orex_tag_sequence/SOURCES.md).
# Warm start from the shipped Bennu-only DidymosNet; half of every batch is renders, 40 % TAG, 10 % NEAR.
model: didymosnet
data:
  train: [/work/data/dn_v2/bennu_sift.h5, /work/data/real/tag_train_sift.h5, /work/data/real/near_sift.h5]
  weights: [0.5, 0.4, 0.1]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet
train:
  epochs: 12
  batch_pairs: 512
  lr: 0.005
  seed: 0
  threads: 2
  compile: true
