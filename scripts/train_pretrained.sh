#!/usr/bin/env bash
# Train the four shipped models on rendered Bennu, then copy each run's best-validation weights
# into the package.
#   RUNS=/work/runs bash scripts/train_pretrained.sh        # --resume continues killed runs
# First two lanes side by side (one thread each): hynet (configs/pretrained/bennu_hynet_v2.yaml,
# the 100k Bennu build, 14 epochs) then didymosnet_pm, and didymosnet_pmp (bennu_<model>.yaml, the
# first build). Then didymosnet alone on both cores (bennu_didymosnet_v3.yaml, 100k build, 48 epochs).
set -euo pipefail
RUNS=${RUNS:-/work/runs}
CONF=$(dirname "$0")/../configs/pretrained
train_seq() {
  for r in "$@"; do
    didymosnet train "$CONF/$r.yaml" --run-dir "$RUNS/$r" --resume > "$RUNS/$r.log" 2>&1
  done
}
mkdir -p "$RUNS"
train_seq bennu_didymosnet_pmp &
train_seq bennu_hynet_v2 bennu_didymosnet_pm &
wait
train_seq bennu_didymosnet_v3
python "$(dirname "$0")/install_weights.py" --runs "$RUNS" didymosnet_pm didymosnet_pmp
python "$(dirname "$0")/install_weights.py" --runs "$RUNS" --suffix _v2 hynet
python "$(dirname "$0")/install_weights.py" --runs "$RUNS" --suffix _v3 didymosnet
