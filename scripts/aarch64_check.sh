#!/usr/bin/env bash
# The engine on AArch64 under emulation (issue #18): a Debian arm64 root file system run through
# qemu-user, numpy + numba aarch64 wheels, then the cross-architecture bit check and the kernel tests.
# Needs root, Debian's qemu-user-static / debootstrap / binfmt-support, and ~1 GB of disk.
#
#   bash scripts/aarch64_check.sh [ROOTFS]        (default /work/arm64; rerunning reuses it)
#
# Steps: (1) debootstrap bookworm arm64 with python3 (~5 min); (2) pip downloads the aarch64 wheels of
# numba / numpy / pytest on the host (the emulated pip is slow) and installs them in a venv inside; (3) on
# the host, `benchmarks/engine_crossarch.py write` exports the shipped nets and their outputs on fixed
# patches; (4) inside, `engine_crossarch.py check` compares (the JSON comes back as
# benchmarks/results/engine_crossarch_aarch64.json) and tests/test_engine_kernels.py runs (the torch
# comparisons skip: no torch there). numba compiles the kernels under emulation: ~10 min on 2 cores.
# Timings under qemu mean nothing; only the bits do.
set -euo pipefail
ROOT=${1:-/work/arm64}
REPO=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-python}
NUMBA=$($PY -c "import numba; print(numba.__version__)")
NUMPY=$($PY -c "import numpy; print(numpy.__version__)")

command -v qemu-aarch64-static >/dev/null || apt-get install -y -q qemu-user-static debootstrap binfmt-support
[ -e /proc/sys/fs/binfmt_misc/register ] || mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc
update-binfmts --enable qemu-aarch64 >/dev/null 2>&1 || true
if [ ! -x "$ROOT/usr/bin/python3" ]; then
  debootstrap --arch=arm64 --variant=minbase --include=python3,python3-venv bookworm "$ROOT"
fi
mountpoint -q "$ROOT/proc" || mount -t proc proc "$ROOT/proc"
mkdir -p "$ROOT/opt/whl"
pip download -q -d "$ROOT/opt/whl" --only-binary=:all: --platform manylinux_2_28_aarch64 \
  --platform manylinux2014_aarch64 --python-version 3.11 --implementation cp \
  "numba==$NUMBA" "numpy==$NUMPY" pytest
IN="env -i HOME=/root PATH=/usr/bin:/bin:/usr/sbin:/sbin PYTHONPATH=/opt/dn/src chroot $ROOT"
[ -x "$ROOT/opt/venv/bin/python" ] || $IN python3 -m venv /opt/venv
$IN sh -c '/opt/venv/bin/pip install -q --no-index /opt/whl/*.whl'

rm -rf "$ROOT/opt/dn" && mkdir -p "$ROOT/opt/dn"
cp -r "$REPO/src" "$REPO/tests" "$REPO/benchmarks" "$ROOT/opt/dn/"
find "$ROOT/opt/dn" -name __pycache__ -prune -exec rm -rf {} +
$PY "$REPO/benchmarks/engine_crossarch.py" write "$ROOT/opt/dn/xarch"
$IN sh -c 'cd /opt/dn && /opt/venv/bin/python benchmarks/engine_crossarch.py check xarch --out engine_crossarch_aarch64.json'
cp "$ROOT/opt/dn/engine_crossarch_aarch64.json" "$REPO/benchmarks/results/engine_crossarch_aarch64.json"
$IN sh -c 'cd /opt/dn && /opt/venv/bin/python -m pytest -q -p no:cacheprovider tests/test_engine_kernels.py'
