"""The engine on forced numba targets (issue #18, portability): bits and speed, side by side.

For each target (the host CPU, ``haswell``: AVX2 + POPCNT, ``x86-64``: the generic baseline,
SSE2 only, no POPCNT) a fresh process with ``NUMBA_CPU_NAME`` and ``NUMBA_CPU_FEATURES=""`` set (the
name alone keeps the host's features in numba) and its own numba cache runs
the shipped DidymosNet, DidymosNet± and ±′ engines on the same 2,000 patches cut from the bundled
NEAR MSI frame, 1 thread, and reports ms per descriptor (median of 5) and the SHA-256 of every
model's descriptors. Equal hashes across targets = the same bits. The bit-exactness tests
(``tests/test_engine_kernels.py``) run per target with ``--tests``. ``--rounds N`` runs the targets N
times, interleaved, each round starting one target later (host, haswell, x86-64, then haswell, x86-64,
host, ...; each target keeps its numba cache between rounds),
and reports each model's median over the rounds, so that one slow moment of a noisy machine does not
land on one target (session 20: a single run timed the host 1.4x slower than forced Haswell, which
compiles the same kernel on that CPU).

    python benchmarks/engine_targets.py [--tests] [--rounds 3] [--out benchmarks/results/engine_targets.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ("host", "haswell", "x86-64")
MODELS = ("didymosnet", "didymosnet_pm", "didymosnet_pmp")

CHILD = r"""
import hashlib, json, statistics, time
import numpy as np
from didymosnet.engine._kernels import kernel_target
from didymosnet.extractors import load_describer
from didymosnet.eval.runtime import load_image
from didymosnet.features.cut import cut_keypoints
from didymosnet.features.detect import detect_fast
img, _ = load_image()
patches = cut_keypoints(img, detect_fast(img, 2000))[:2000]
out = {"target": kernel_target(), "n_patches": int(len(patches)), "models": {}}
for m in %(models)r:
    d = load_describer(m, threads=1, cache=False)
    t0 = time.perf_counter(); desc = d.describe(patches); first = time.perf_counter() - t0
    ts = []
    for _ in range(5):
        t0 = time.perf_counter(); d.describe(patches); ts.append(time.perf_counter() - t0)
    out["models"][m] = {"ms_per_desc": 1e3 * statistics.median(ts) / len(patches),
                        "first_call_s": first, "sha256": hashlib.sha256(np.ascontiguousarray(desc).tobytes()).hexdigest()}
print("RESULT " + json.dumps(out))
"""


def run_target(target: str, tests: bool, cache: str) -> dict:
    """One fresh process on ``target`` with the numba cache folder ``cache`` (kept by the caller)."""
    env = dict(os.environ)
    env.pop("NUMBA_CPU_NAME", None)
    env.pop("NUMBA_CPU_FEATURES", None)
    if target != "host":  # both: with the name alone numba keeps the host's features (AVX-512 here)
        env["NUMBA_CPU_NAME"] = target
        env["NUMBA_CPU_FEATURES"] = ""
    env["NUMBA_CACHE_DIR"] = cache
    r = subprocess.run([sys.executable, "-c", CHILD % {"models": MODELS}], env=env, capture_output=True, text=True, timeout=1800)
    line = [x for x in r.stdout.splitlines() if x.startswith("RESULT ")]
    if r.returncode or not line:
        return {"target": target, "error": (r.stderr or r.stdout)[-800:]}
    res = json.loads(line[0][7:])
    res["requested"] = target
    if tests:
        t = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(ROOT / "tests/test_engine_kernels.py")],
            env=env,
            capture_output=True,
            text=True,
            timeout=3600,
            cwd=ROOT,
        )
        res["kernel_tests"] = t.stdout.strip().splitlines()[-1] if t.stdout.strip() else t.stderr[-300:]
        res["kernel_tests_rc"] = t.returncode
    return res


def _median_row(rs: list[dict]) -> dict:
    """The first round's row of one target with each model's ms per descriptor the median over the rounds
    (``ms_per_desc_rounds``: every round's value); a failed round makes the row that failure."""
    bad = [r for r in rs if "models" not in r]
    if bad:  # the failure, with round 0's kernel tests if they ran
        return {**{k: v for k, v in rs[0].items() if k.startswith("kernel_tests")}, **bad[0]}
    row = dict(rs[0], rounds=len(rs))
    row["models"] = {
        m: dict(
            v,
            ms_per_desc=statistics.median(r["models"][m]["ms_per_desc"] for r in rs),
            ms_per_desc_rounds=[r["models"][m]["ms_per_desc"] for r in rs],
        )
        for m, v in rs[0]["models"].items()
    }
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", nargs="+", default=list(TARGETS))
    ap.add_argument("--tests", action="store_true", help="also run tests/test_engine_kernels.py per target")
    ap.add_argument("--rounds", type=int, default=1, help="interleaved runs of every target (median reported)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/engine_targets.json")
    a = ap.parse_args()
    if a.rounds < 1:
        raise SystemExit("engine_targets: --rounds must be >= 1")
    from didymosnet.machine import machine_description

    targets = list(dict.fromkeys(a.targets))
    with tempfile.TemporaryDirectory() as tmp:
        caches = {t: str(Path(tmp) / t) for t in targets}
        runs = {t: [] for t in targets}
        for k in range(a.rounds):
            for t in targets[k % len(targets) :] + targets[: k % len(targets)]:  # each round starts one later
                runs[t].append(run_target(t, a.tests and k == 0, caches[t]))
    rows = [_median_row(rs) for rs in runs.values()]
    ok = [r for rs in runs.values() for r in rs if "models" in r]
    same = {m: len({r["models"][m]["sha256"] for r in ok}) == 1 for m in MODELS} if ok else {}
    out = {"machine": machine_description(), "rows": rows, "same_bits_across_targets": same}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=2) + "\n")
    for r in rows:
        if "models" not in r:
            print(f"{r['target']}: FAILED {r['error'][-200:]}")
            continue
        cells = ", ".join(f"{m} {v['ms_per_desc']:.3f} ms" for m, v in r["models"].items())
        print(
            f"{r['requested']:>8} ({r['target']['cpu_name']}, {r['target']['popcount']}): {cells}"
            + (f"; kernel tests: {r.get('kernel_tests')}" if a.tests else "")
        )
    print(f"same bits on every target: {same}")


if __name__ == "__main__":
    main()
