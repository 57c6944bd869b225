#!/usr/bin/env bash
# Reproduce the paper's Table 1 (patch matching, FPR95) and Table 2 (AstroVision stereo
# benchmark) on the bundled bodies, plus Figures 3-4 style qualitative figures.
#
#   benchmarks/paper_tables.sh [--weights-dir DIR] [--label TEXT]
#
# Writes docs/results/patch_table.{md,json}, docs/results/stereo_table.{md,json} and
# docs/figures/stereo_<scene>_{float,binary}.png (feature cache under $CACHE).
#
# --weights-dir  directory with <model>.pt for hynet, didymosnet, didymosnet_pm, didymosnet_pmp
#                (default: the shipped src/didymosnet/weights/); models without a file there
#                are reported as unavailable, never scored with random weights.
# --label        text put above both tables (e.g. "PRELIMINARY: didymosnet = epoch-3 Bennu run").
#
# Environment overrides (defaults in brackets):
#   DATA        [/work/data/didymosnet]  root of chunks/ and scenes/
#   PATCH_FILES [$DATA/{bennu,eros,itokawa,67p,phobos}_sift.h5]   standard datasets (orientation check 30°)
#   PAPER_PATCH_FILES [$DATA/<body>_sift_paper.h5 where present]  the paper's procedure (no orientation
#               check): a second Table 1, docs/results/patch_table_paper.{md,json}
#   SCENES      [$DATA/scenes/<body>/c01 where complete, else c00] (bennu: in the training data)
#   MODELS      [sift,hynet,didymosnet,didymosnet_pm,didymosnet_pmp]           (Table 1 rows)
#   FEATURES    [sift,superpoint,dogf+hynet,dogf+didymosnet,orb,fasto+didymosnet_pm,fasto+didymosnet_pmp]
#               (dogf: the paper's full DoG pyramid; the `dog+` default starts at octave 0 on large frames)
#   N_PAIRS     [50000]  matching (and as many non-matching) patch pairs per file
#   MAX_PAIRS   [30]     image pairs per scene
#   SUPERPOINT_WEIGHTS   SuperPoint weights file (without: SuperPoint is n/a)
#   CACHE       [/tmp/didymosnet_eval_cache]  stereo feature cache
#   SKIP_STEREO [unset]  set to 1 to rebuild only the Table 1 files (e.g. after new patch datasets)
#   SKIP_PATCHES [unset] set to 1 to rebuild only the Table 2 files (e.g. after new weights of one net)
#   PYTHON      [python on PATH, else /work/venv/bin/python]
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WEIGHTS_DIR="$ROOT/src/didymosnet/weights"
LABEL=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --weights-dir) WEIGHTS_DIR="$2"; shift 2 ;;
    --label) LABEL="$2"; shift 2 ;;
    -h|--help) sed -n '2,29p' "$0"; exit 0 ;;
    *) echo "paper_tables.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done

DATA="${DATA:-/work/data/didymosnet}"
PY="${PYTHON:-$(command -v python || echo /work/venv/bin/python)}"
[[ -x /work/venv/bin/python && -z "${PYTHON:-}" ]] && PY=/work/venv/bin/python
BODIES="bennu eros itokawa 67p phobos"
if [[ -z "${PATCH_FILES:-}" ]]; then
  PATCH_FILES=""
  for b in $BODIES; do f="$DATA/${b}_sift.h5"; if [[ -f "$f" ]]; then PATCH_FILES+=" $f"; fi; done
fi
if [[ -z "${PAPER_PATCH_FILES+x}" ]]; then
  PAPER_PATCH_FILES=""
  for b in $BODIES; do f="$DATA/${b}_sift_paper.h5"; if [[ -f "$f" ]]; then PAPER_PATCH_FILES+=" $f"; fi; done
fi
if [[ -z "${SCENES:-}" ]]; then
  SCENES=""
  for b in $BODIES; do
    s="$DATA/scenes/$b/c01"
    n_img=$( (ls "$s/images" 2>/dev/null || true) | wc -l); n_dep=$( (ls "$s/depth" 2>/dev/null || true) | wc -l)
    if [[ "$n_img" -lt 60 || "$n_dep" -lt "$n_img" ]]; then s="$DATA/scenes/$b/c00"; fi
    if [[ -d "$s" ]]; then SCENES+=" $s"; fi
  done
fi
MODELS="${MODELS:-sift,hynet,didymosnet,didymosnet_pm,didymosnet_pmp}"
FEATURES="${FEATURES:-sift,superpoint,dogf+hynet,dogf+didymosnet,orb,fasto+didymosnet_pm,fasto+didymosnet_pmp}"
N_PAIRS="${N_PAIRS:-50000}"
MAX_PAIRS="${MAX_PAIRS:-30}"
CACHE="${CACHE:-/tmp/didymosnet_eval_cache}"
RES="$ROOT/docs/results"; FIG="$ROOT/docs/figures"
mkdir -p "$RES" "$FIG" "$CACHE"
SP=(); [[ -n "${SUPERPOINT_WEIGHTS:-}" ]] && SP=(--superpoint-weights "$SUPERPOINT_WEIGHTS")

echo "weights dir: $WEIGHTS_DIR" >&2
TABLES=""
if [[ -z "${SKIP_PATCHES:-}" ]]; then
# shellcheck disable=SC2086
"$PY" -m didymosnet eval patches $PATCH_FILES --models "$MODELS" --weights-dir "$WEIGHTS_DIR" \
  --n-pairs "$N_PAIRS" --json "$RES/patch_table.json" --table "$RES/patch_table.md"
TABLES="patch_table"
fi
if [[ -z "${SKIP_STEREO:-}" ]]; then TABLES="$TABLES stereo_table"; fi
if [[ -n "$PAPER_PATCH_FILES" && -z "${SKIP_PATCHES:-}" ]]; then
  # shellcheck disable=SC2086
  "$PY" -m didymosnet eval patches $PAPER_PATCH_FILES --models "$MODELS" --weights-dir "$WEIGHTS_DIR" \
    --n-pairs "$N_PAIRS" --json "$RES/patch_table_paper.json" --table "$RES/patch_table_paper.md"
  TABLES="$TABLES patch_table_paper"
fi
if [[ -z "${SKIP_STEREO:-}" ]]; then
# shellcheck disable=SC2086
"$PY" -m didymosnet eval stereo $SCENES --features "$FEATURES" --n-features 500,1000 \
  --weights-dir "$WEIGHTS_DIR" --max-pairs "$MAX_PAIRS" "${SP[@]}" --cache "$CACHE" \
  --json "$RES/stereo_table.json" --table "$RES/stereo_table.md" --plots "$FIG"
fi

# provenance header: label, weights used (checksums), command, date
"$PY" - "$RES" "$WEIGHTS_DIR" "$LABEL" $TABLES <<'EOF'
import hashlib, json, sys, datetime
from pathlib import Path
res, wdir, label, tables = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], sys.argv[4:]
lines = []
for p in sorted(wdir.glob("*.pt")):
    lines.append(f"- `{p.name}`: sha256 {hashlib.sha256(p.read_bytes()).hexdigest()[:16]}")
head = (f"**{label}**\n\n" if label else "") + f"Weights dir `{wdir}`:\n" + ("\n".join(lines) or "- (none)") + \
       f"\n\nGenerated {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC by benchmarks/paper_tables.sh.\n\n"
for name in tables:
    md = res / f"{name}.md"
    md.write_text(head + md.read_text())
    js = res / f"{name}.json"
    d = json.loads(js.read_text()); d["label"] = label; d["weights_dir"] = str(wdir)
    js.write_text(json.dumps(d, indent=1) + "\n")
EOF
ls -la "$RES" >&2
