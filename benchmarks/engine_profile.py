"""Per-layer profile of the deploy engine (1 thread) for the shipped binary-layer nets.

    python benchmarks/engine_profile.py [--models didymosnet,didymosnet_pmp] [--repeats 200]
        [--json benchmarks/results/engine_profile.json]

For each model: :func:`didymosnet.eval.runtime.profile_engine` (CPU µs per patch of the first
layer and of each binary layer, with its popcount GEMM alone and the GEMM's binary MAC rate),
plus the wall time per descriptor of ``Engine.describe`` on 1000 random patches (median of 5,
which includes the float tail that the per-layer profile leaves out).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from didymosnet.eval.runtime import profile_engine
from didymosnet.engine.export import to_engine
from _common import write_json
from didymosnet.machine import machine_description
from didymosnet.models.zoo import load_model


def profile(name: str, repeats: int) -> dict:
    eng = to_engine(load_model(name, pretrained=True), threads=1)
    layers = profile_engine(eng, repeats=repeats)
    patches = np.random.default_rng(0).integers(0, 256, (1000, 32, 32), dtype=np.uint8)
    eng.describe(patches)
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        eng.describe(patches)
        ts.append((time.perf_counter() - t0) / len(patches) * 1e3)
    total = sum(r["us"] for r in layers)
    gemm = sum(r.get("gemm_us", 0.0) for r in layers)
    macs = sum(r.get("binary_macs", 0) for r in layers)
    return {
        "model": name,
        "layers": layers,
        "trunk_us": round(total, 1),
        "gemm_us": round(gemm, 1),
        "gemm_gmacs": round(macs / gemm / 1e3, 1),
        "describe_ms_per_desc": round(statistics.median(ts), 4),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", default="didymosnet,didymosnet_pmp")
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", type=Path, default=Path("benchmarks/results/engine_profile.json"))
    a = ap.parse_args()
    res = {"models": [profile(m, a.repeats) for m in a.models.split(",")], "threads": 1, "machine": machine_description()}
    for m in res["models"]:
        print(
            f"{m['model']}: trunk {m['trunk_us']} us (GEMM {m['gemm_us']} us, {m['gemm_gmacs']} G MAC/s), "
            f"describe {m['describe_ms_per_desc']} ms/desc"
        )
        for r in m["layers"]:
            print(
                f"  {r['layer']:42s} {r['us']:8.2f} us"
                + (f"  GEMM {r['gemm_us']:7.2f} us {r['gemm_gmacs']:6.1f} G/s" if "gemm_us" in r else "")
            )
    write_json(a.json, res)


if __name__ == "__main__":
    main()
