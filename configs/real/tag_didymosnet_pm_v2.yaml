# Session 14 experiment (issues #15/#16), v2 of configs/real/tag_didymosnet_pm.yaml: the same warm start
# (every tensor of the shipped didymosnet_pm), distillation (x20 from the shipped DidymosNet) and data (FAST
# homographic patches of the TAG training frames 0-17 only; frames 18-21 unused, 22-41 held out), with the
# fine-tuning settings the session-13 run lacked: the EDE schedule continued near its end (ede_from 0.9,
# as a trained net's gradients; the session-13 run restarted it soft) and a 3x lower lr, 4 x 25 steps.
# Data:
#   didymosnet make-patches --homographic "$(didymosnet data tag_gif)" --frames 0-17 --mask tag --body bennu \
#       --views 8 --detector fast --out /work/data/real/tag_train_fast.h5      # 53,246 patches
# Run: didymosnet train configs/real/tag_didymosnet_pm_v2.yaml --run-dir /work/runs/s14_tag_pm_v2
# Score: python benchmarks/tag_colmap.py --frames heldout --masks tag \
#   --features sift,fast+didymosnet_pm,fast+didymosnet_pm@/work/runs/s14_tag_pm_v2/model.pt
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
  epochs: 4
  max_steps_per_epoch: 25
  batch_pairs: 512
  lr: 0.0003
  ede_from: 0.9
  seed: 0
  threads: 1
