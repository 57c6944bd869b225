# Sim-to-real ablation (issue #16; session 11), run A: the shipped DidymosNet fine-tuned on Bennu
# renders of the session-11 `bennu` preset (angular, textured boulders; Hapke; the TAG-like camera
# and campaign: docs/scenes.md, "Session 11"), FAST and SIFT patches half and half. Run B
# (bennu_legacy_didymosnet.yaml) is the same on the legacy renders: only the renderer differs.
# The recipe is v2's (universal_didymosnet_v2.yaml: lr 0.002, the EDE schedule continued from 0.9), run for
# the first quarter of its schedule, as v2's kept epoch was.
# Data (outside the repo):
#   OUT=/work/data/bennu_auto BODIES=bennu PRESET=auto SEED=2 MAX_CHUNKS=1 TARGET=9999999 \
#     DETECTOR=sift|fast scripts/build_standard_datasets.sh
model: didymosnet
data:
  train: [/work/data/bennu_auto/bennu_sift.h5, /work/data/bennu_auto/bennu_fast.h5]
  weights: [0.5, 0.5]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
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
