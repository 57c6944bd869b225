"""Process-interleaved A/B of the engine's describe between two source trees (issue #18).

    python benchmarks/engine_ab.py OLD_SRC NEW_SRC [--rounds 3] [--out ab.json]

e.g. OLD_SRC = a `git worktree` of the old commit's `src`. Fresh processes alternate between the
two trees (PYTHONPATH), each at 1 thread (NUMBA_NUM_THREADS=1), and time `describe` of 4,000 fixed
random patches per shipped net (min of 5 after a warm-up). The min over rounds per tree is reported,
so slow spells of a noisy VM hit both trees alike. ms per descriptor; A/B > 1 means NEW is faster.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

NETS = ("didymosnet", "didymosnet_pm", "didymosnet_pmp")
CHILD = r"""
import json, time
import numpy as np
from didymosnet.extractors import load_describer
p = np.random.default_rng(0).integers(0, 256, (4000, 32, 32), dtype=np.uint8)
out = {}
for m in %r:
    d = load_describer(m, threads=1, cache=False)
    d.describe(p[:256])
    ts = []
    for _ in range(5):
        t = time.perf_counter(); d.describe(p); ts.append(time.perf_counter() - t)
    out[m] = min(ts) / len(p) * 1e3
print(json.dumps(out))
""" % (NETS,)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old_src")
    ap.add_argument("new_src")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", help="write the result JSON here")
    a = ap.parse_args(argv)
    runs = {a.old_src: [], a.new_src: []}
    for _ in range(a.rounds):
        for src in (a.old_src, a.new_src):
            env = dict(os.environ, PYTHONPATH=src, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
            o = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True)
            if o.returncode:
                raise SystemExit(f"engine_ab: {src}: {o.stderr.strip().splitlines()[-1]}")
            runs[src].append(json.loads(o.stdout.strip().splitlines()[-1]))
            print(src, runs[src][-1], flush=True)
    res = {"old_src": a.old_src, "new_src": a.new_src, "rounds": a.rounds, "nets": {}}
    for m in NETS:
        old, new = min(r[m] for r in runs[a.old_src]), min(r[m] for r in runs[a.new_src])
        res["nets"][m] = {"old_ms_per_desc": round(old, 4), "new_ms_per_desc": round(new, 4), "old_over_new": round(old / new, 3)}
        print(f"{m}: old {old:.4f}  new {new:.4f} ms/desc  old/new {old / new:.3f}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
