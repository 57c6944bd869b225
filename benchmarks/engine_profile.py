"""Per-layer profile of the deploy engine (1 thread) for the shipped binary-layer nets.

    python benchmarks/engine_profile.py [--models didymosnet,didymosnet_pmp] [--repeats 200]
        [--ref OLD_KERNELS.py] [--rounds 3] [--json benchmarks/results/engine_profile.json]

For each model: :func:`didymosnet.eval.runtime.profile_engine` (CPU µs per patch of the first
layer and of each binary layer, with its popcount GEMM alone and the GEMM's binary MAC rate),
plus the wall time per descriptor of ``Engine.describe`` on 1000 random patches (median of 5,
which includes the float tail that the per-layer profile leaves out).

``--ref``: an earlier ``engine/_kernels.py`` (e.g. ``git show main:src/didymosnet/engine/_kernels.py
> /tmp/k_old.py``; same layer table and scratch layout) profiled side by side, the two versions
alternating ``--rounds`` times in one process (medians per layer), for before/after ratios on a
noisy machine; the JSON then holds both and their ratios.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from didymosnet.eval.runtime import profile_engine
from didymosnet.engine import runtime as engine_runtime
from didymosnet.engine.export import to_engine
from _common import write_json
from didymosnet.machine import machine_description
from didymosnet.models.zoo import load_model


def _describe_ms(eng, patches) -> float:
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        eng.describe(patches)
        ts.append((time.perf_counter() - t0) / len(patches) * 1e3)
    return statistics.median(ts)


def _summary(name: str, layers: list[dict], describe_ms: float) -> dict:
    gemm = sum(r.get("gemm_us", 0.0) for r in layers)
    macs = sum(r.get("binary_macs", 0) for r in layers)
    return {
        "model": name,
        "layers": layers,
        "trunk_us": round(sum(r["us"] for r in layers), 1),
        "gemm_us": round(gemm, 1),
        "gemm_gmacs": round(macs / gemm / 1e3, 1),
        "describe_ms_per_desc": round(describe_ms, 4),
    }


def _median_layers(runs: list[list[dict]]) -> list[dict]:
    out = []
    for rows in zip(*runs):
        r = dict(rows[0])
        for k in ("us", "gemm_us"):
            if k in r:
                r[k] = round(statistics.median(x[k] for x in rows), 2)
        if "gemm_us" in r:
            r["gemm_gmacs"] = round(r["binary_macs"] / r["gemm_us"] / 1e3, 1)
        out.append(r)
    return out


def profile(name: str, repeats: int, ref=None, rounds: int = 1) -> dict:
    eng = to_engine(load_model(name, pretrained=True), threads=1)
    patches = np.random.default_rng(0).integers(0, 256, (1000, 32, 32), dtype=np.uint8)
    versions = {"new": engine_runtime.K} | ({"ref": ref} if ref is not None else {})
    layers = {v: [] for v in versions}
    desc = {v: [] for v in versions}
    for v, k in versions.items():  # compile / warm up
        engine_runtime.K = k
        eng.describe(patches[:32])
    try:
        for _ in range(rounds):
            for v, k in versions.items():
                engine_runtime.K = k
                layers[v].append(profile_engine(eng, repeats=repeats, kernels=k))
                eng.describe(patches)
                desc[v].append(_describe_ms(eng, patches))
    finally:
        engine_runtime.K = versions["new"]
    res = _summary(name, _median_layers(layers["new"]), statistics.median(desc["new"]))
    if ref is not None:
        old = _summary(name, _median_layers(layers["ref"]), statistics.median(desc["ref"]))
        res["ref"] = {k: old[k] for k in ("layers", "trunk_us", "gemm_us", "gemm_gmacs", "describe_ms_per_desc")}
        res["speedup_ref_over_new"] = {
            "layers": [round(o["us"] / n["us"], 3) for o, n in zip(old["layers"], res["layers"])],
            "trunk": round(old["trunk_us"] / res["trunk_us"], 3),
            "describe": round(old["describe_ms_per_desc"] / res["describe_ms_per_desc"], 3),
        }
    return res


def _load_kernels(path: Path):
    # a submodule of didymosnet.engine, so that its relative imports (..jitcache) resolve
    spec = importlib.util.spec_from_file_location("didymosnet.engine._kernels_ref", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # numba's on-disk cache records the module by name
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", default="didymosnet,didymosnet_pmp")
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--ref", type=Path, default=None, help="an earlier _kernels.py to profile side by side")
    ap.add_argument("--rounds", type=int, default=None, help="alternations of the two versions (default 3 with --ref, else 1)")
    ap.add_argument("--json", type=Path, default=Path("benchmarks/results/engine_profile.json"))
    a = ap.parse_args()
    ref = _load_kernels(a.ref) if a.ref else None
    rounds = a.rounds or (3 if ref is not None else 1)
    res = {
        "models": [profile(m, a.repeats, ref, rounds) for m in a.models.split(",")],
        "threads": 1,
        "machine": machine_description(),
    }
    if ref is not None:
        res["ref"] = str(a.ref)
        res["rounds"] = rounds
    for m in res["models"]:
        print(
            f"{m['model']}: trunk {m['trunk_us']} us (GEMM {m['gemm_us']} us, {m['gemm_gmacs']} G MAC/s), "
            f"describe {m['describe_ms_per_desc']} ms/desc"
            + (f"; ref trunk {m['ref']['trunk_us']} us, describe {m['ref']['describe_ms_per_desc']} ms/desc" if ref else "")
        )
        for i, r in enumerate(m["layers"]):
            line = f"  {r['layer']:42s} {r['us']:8.2f} us" + (
                f"  GEMM {r['gemm_us']:7.2f} us {r['gemm_gmacs']:6.1f} G/s" if "gemm_us" in r else ""
            )
            if ref is not None:
                line += f"   ref {m['ref']['layers'][i]['us']:8.2f} us  ×{m['speedup_ref_over_new']['layers'][i]:.2f}"
            print(line)
    write_json(a.json, res)


if __name__ == "__main__":
    main()
