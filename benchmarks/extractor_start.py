"""Cold start inside a process (issue #18): import, build an extractor, describe one image, after the first run.

For each feature, fresh Python processes (the caches of earlier runs kept: one untimed warm-up
process first) time, with ``time.perf_counter``: importing ``didymosnet.extractors`` (and numpy),
``make_extractor(NAME)``, the first extraction of a bundled 400² TAG frame and a second one (2000
features). Median of ``--runs`` processes. The issue's target: build + first image ≤ 0.5 s.

    python benchmarks/extractor_start.py [--runs 3] [--out benchmarks/results/extractor_start.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FEATURES = ("sift", "orb", "fast+didymosnet_pm", "fast+didymosnet_pmp", "dog+didymosnet")
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from didymosnet.extractors import make_extractor
from didymosnet.data import tag_frames
from didymosnet.features.io import read_gray
t1 = time.perf_counter()
img = read_gray(tag_frames()[0])
ex = make_extractor(sys.argv[1], n_features=2000)
t2 = time.perf_counter()
ex(img)
t3 = time.perf_counter()
ex(img)
t4 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "build_s": t2 - t1, "first_image_s": t3 - t2, "second_image_s": t4 - t3}))
"""


def one(feature: str) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, feature], capture_output=True, text=True, timeout=900)
    if r.returncode:
        raise SystemExit(f"{feature}: {r.stderr[-800:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--features", default=",".join(FEATURES))
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/extractor_start.json")
    a = ap.parse_args()
    from didymosnet.machine import machine_description

    rows = []
    for feat in a.features.split(","):
        one(feat)  # warm-up: numba and engine caches
        runs = [one(feat) for _ in range(a.runs)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        med["build_plus_first_s"] = statistics.median(r["build_s"] + r["first_image_s"] for r in runs)
        rows.append({"feature": feat, **med, "runs": runs})
        print(
            f"{feat:22s} import {med['import_s']:.3f} s  build {med['build_s']:.3f} s  first image {med['first_image_s']:.3f} s"
            f"  second {med['second_image_s']:.3f} s  build + first {med['build_plus_first_s']:.3f} s",
            flush=True,
        )
    write_json(a.out, {"machine": machine_description(), "rows": rows, "target_build_plus_first_s": 0.5})


if __name__ == "__main__":
    main()
