# Universal DidymosNet, fourth try (issue #16; session 15): v3 plus self-distillation from the shipped
# Bennu-only net ("learning without forgetting", Li & Hoiem, ECCV 2016): the distillation term
# (docs/training.md, "Binary nets") with the shipped DidymosNet as teacher, weight 100. At the warm start
# only the head's training dropout separates student from teacher, and the term grows as the student's
# distances drift from the teacher's, so the run can learn the other bodies while it is held near what the
# Bennu-only net does well. v2 and v3 lost on 67P SIFT and Itokawa SIFT; that is what this term is for.
# Ablation: weight 0 and 100 (this file: 100), side by side at 1 thread; weight 0 is v3 on this data.
# Data (outside the repo; commands in docs/training.md, "Session 15 runs"):
#   /work/data/bennu1/bennu_{sift,fast}.h5       one 60-image Bennu chunk, SEED=0 (the first chunk of
#                                               the shipped net's training build)
#   /work/data/train_other/<body>_{sift,fast}.h5  one 60-image chunk per body, SEED=1 (test sets: SEED=0)
#   /work/data/real/tag_train_{sift,fast}.h5     TAG frames 0-17, --homographic --views 8 --mask tag
#   /work/data/real/near_{sift,fast}.h5          the 2 NEAR MSI frames, --homographic --views 16
model: didymosnet
data:
  train: [/work/data/bennu1/bennu_sift.h5, /work/data/bennu1/bennu_fast.h5,
          /work/data/train_other/eros_sift.h5, /work/data/train_other/eros_fast.h5,
          /work/data/train_other/itokawa_sift.h5, /work/data/train_other/itokawa_fast.h5,
          /work/data/train_other/67p_sift.h5, /work/data/train_other/67p_fast.h5,
          /work/data/train_other/phobos_sift.h5, /work/data/train_other/phobos_fast.h5,
          /work/data/real/tag_train_sift.h5, /work/data/real/tag_train_fast.h5,
          /work/data/real/near_sift.h5, /work/data/real/near_fast.h5]
  weights: [0.18, 0.12, 0.09, 0.06, 0.09, 0.06, 0.09, 0.06, 0.09, 0.06, 0.04, 0.027, 0.02, 0.013]
  val_fraction: 0.05
  val_pairs: 2000
  max_perspective: 60
init:
  weights: pretrained:didymosnet
train:
  epochs: 2
  max_steps_per_epoch: 60
  batch_pairs: 512
  lr: 0.0007
  seed: 0
  threads: 1
  compile: true
  ede_from: 0.9
distill:
  weight: 100
  teacher: didymosnet
  weights: pretrained:didymosnet
