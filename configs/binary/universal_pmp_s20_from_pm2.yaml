# Universal DidymosNet±′ (issues #15/#16; session 20): the staged schedule of the BNN literature (Martinez et
# al. 2020; Bulat & Tzimiropoulos 2019; docs/training.md, "Session 9 runs") started from the best universal
# DidymosNet± (`didymosnet_pm_universal_v2`, session 19: binary trunk and binary descriptor) instead of the
# Bennu-only ±: stage 2 binarises the two 2x2 head convs, starting from the ± head weights as latent weights.
# Session 9's Bennu-only staged run recovered most of the warm-start loss in 83 steps at lr 1e-3 with the full
# EDE schedule; this run keeps that lr and schedule, and adds what helped the universal nets: the universal mix
# with FAST patches two thirds of it (as universal_pm_s19_v5teacher.yaml) and distillation x20 from
# `didymosnet_universal_v5` (session 16's ablation: distillation from a universal teacher helped ±' on 8 of 8
# files). 10 x 40 steps, validation on 10,000 + 10,000 pairs. Data: docs/training.md, "Session 15 runs".
model: didymosnet_pmp
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.10, 0.20, 0.05, 0.10, 0.05, 0.10, 0.05, 0.10, 0.05, 0.10, 0.023, 0.047, 0.01, 0.02]
  val_fraction: 0.05
  val_pairs: 10000
  max_perspective: 60
init:
  weights: pretrained:didymosnet_pm_universal_v2
train:
  epochs: 10
  max_steps_per_epoch: 40
  batch_pairs: 512
  lr: 0.001
  seed: 0
  threads: 1
  compile: true
distill:
  weight: 20
  teacher: didymosnet
  weights: pretrained:didymosnet_universal_v5
