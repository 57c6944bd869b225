#!/usr/bin/env bash
# Train the four shipped models on rendered Bennu, two runs side by side (one thread each),
# then copy each run's best-validation weights into the package.
#   RUNS=/work/runs bash scripts/train_pretrained.sh        # --resume continues killed runs
set -euo pipefail
RUNS=${RUNS:-/work/runs}
CONF=$(dirname "$0")/../configs/pretrained
train_seq() {
  for m in "$@"; do
    didymosnet train "$CONF/bennu_$m.yaml" --run-dir "$RUNS/bennu_$m" --resume > "$RUNS/bennu_$m.log" 2>&1
  done
}
mkdir -p "$RUNS"
train_seq didymosnet didymosnet_pmp &
train_seq hynet didymosnet_pm &
wait
