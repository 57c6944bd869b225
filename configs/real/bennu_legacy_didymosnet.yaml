# Sim-to-real ablation (issue #16; session 11), run B (the control of bennu_auto_didymosnet.yaml):
# the same recipe on new legacy-renderer Bennu renders (seed 2 as run A: new views, never trained on).
# FAST and SIFT patches half and half; only the renderer differs from run A.
# The recipe is v2's (universal_didymosnet_v2.yaml: lr 0.002, the EDE schedule continued from 0.9), run for
# the first quarter of its schedule, as v2's kept epoch was.
# Data (outside the repo):
#   OUT=/work/data/bennu_legacy2 BODIES=bennu PRESET=legacy SEED=2 MAX_CHUNKS=1 TARGET=9999999 \
#     DETECTOR=sift|fast scripts/build_standard_datasets.sh
model: didymosnet
data:
  train: [/work/data/bennu_legacy2/bennu_sift.h5, /work/data/bennu_legacy2/bennu_fast.h5]
  weights: [0.5, 0.5]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
  # as many training patches as run A has (its two files: 7,096 SIFT + 12,840 FAST, less the 5 % of
  # tracks kept for validation): the legacy renders give ~3x more per image, which would confound the renderer
  max_patches: 18939
init:
  weights: pretrained:didymosnet
train:
  # one chunk of renders is ~13-15 batches of 512 pairs: 16 epochs of 13 steps = v2's 240-step schedule
  # nearly (208), and stop_after 4 = 52 steps, both runs alike
  epochs: 16
  stop_after: 4
  max_steps_per_epoch: 13
  batch_pairs: 512
  lr: 0.002
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
