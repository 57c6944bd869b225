# Sim-to-real ablation (issue #16; session 12), run C: as run A (bennu_auto_didymosnet.yaml: the shipped
# DidymosNet fine-tuned on one 60-image chunk of Bennu renders, FAST and SIFT half and half, 52 steps), but
# rendered with the session-12 `bennu` preset (boulder albedo sigma 0.25) at the TAG frames' documented
# geometry (benchmarks/realism.py REAL_GEOMETRY: 4.0-11.8 cm/px, phase 25-70 deg, one descent site) instead
# of the preset's survey-to-contact campaign. Realism of such renders: 72.1 % (matched protocol; A's 74.6).
# Data (outside the repo; render seed 2000 as A and B; 2026-12-18):
#   (the steps:)
#   python -c "import sys; sys.path.insert(0, 'benchmarks'); from realism import matched_campaign; \
#     from didymosnet.scenes.presets import preset_conf; from didymosnet.scenes.render import render_scene; \
#     render_scene('bennu', '/work/data/bennu_matched/scene', 60, seed=2000, \
#       conf=preset_conf('bennu', 'bennu', size=384, campaign=matched_campaign('bennu', 384)), workers=2)"
#   didymosnet make-patches /work/data/bennu_matched/scene --out /work/data/bennu_matched/bennu_{sift,fast}.h5 \
#     --detector {sift,fast} --n-features 4000 --seed 2 --workers 2 --angle-tol 30
model: didymosnet
data:
  train: [/work/data/bennu_matched/bennu_sift.h5, /work/data/bennu_matched/bennu_fast.h5]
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
