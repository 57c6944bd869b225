#!/usr/bin/env bash
# Evaluate the universal weights against the shipped Bennu-only ones (issue #16), side by side:
#   1. the held-out TAG frames 22-40 (arm masked): F-RANSAC inliers per pair, pycolmap frames and points
#   2. Table 1 (FPR95) on the small held-out sets (one 60-image chunk per body, SEED=0 renders;
#      the universal training renders use SEED=1)
# Usage: UNIV=run/model.pt UNIVPM=run_pm/model.pt H=/work/data/heldout2 bash scripts/eval_universal.sh
set -euo pipefail
H=${H:-/work/data/heldout2}
OUT=${OUT:-benchmarks/results}
UNIV=${UNIV:?weights of the universal DidymosNet}
UNIVPM=${UNIVPM:-}
feats="sift,orb,xfeat,dog+didymosnet,dog+didymosnet@$UNIV,fast+didymosnet_pm"
[ -n "$UNIVPM" ] && feats="$feats,fast+didymosnet_pm@$UNIVPM"
python benchmarks/tag_colmap.py --frames heldout --masks tag --features "$feats" --out "$OUT/tag_colmap_heldout.json"
S="$H/eros_sift.h5 $H/itokawa_sift.h5 $H/67p_sift.h5 $H/phobos_sift.h5"
F="$H/eros_fast.h5 $H/itokawa_fast.h5 $H/67p_fast.h5 $H/phobos_fast.h5"
didymosnet eval patches $S $F --models sift,didymosnet --n-pairs 10000 --json "$OUT/universal_table1_bennu.json"
didymosnet eval patches $S $F --models didymosnet --weights "$UNIV" --train-body all --n-pairs 10000 \
    --json "$OUT/universal_table1_univ.json"
if [ -n "$UNIVPM" ]; then
  didymosnet eval patches $S $F --models didymosnet_pm --n-pairs 10000 --json "$OUT/universal_table1_bennu_pm.json"
  didymosnet eval patches $S $F --models didymosnet_pm --weights "$UNIVPM" --train-body all --n-pairs 10000 \
      --json "$OUT/universal_table1_univ_pm.json"
fi
