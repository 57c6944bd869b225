"""Cold start (issue #18): wall time of whole commands in fresh processes, first and second run.

For each command, a fresh temporary ``NUMBA_CACHE_DIR`` and ``DIDYMOSNET_CACHE`` (no compiled
kernels, no cached engines): run 1 is what a new user sees right after installing, runs 2–3 reuse
the caches (the median of them is reported as "second"). Commands:

* ``match-images`` on two bundled TAG frames (400²), 2000 features, for ``sift`` and the binary
  ``fast+didymosnet_pm`` / ``fast+didymosnet_pmp``;
* ``didymosnet demo --fast --no-render`` (3 frames, every feature of the demo);
* ``match-images fast+didymosnet_pm`` once more with ``NUMBA_NUM_THREADS=1``: the engine at one thread,
  as before session 12 made its default every core (its caches are the pm row's, so only "second" counts).

    python benchmarks/cold_start.py [--out benchmarks/results/cold_start.json]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd, env) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    dt = time.perf_counter() - t0
    if r.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed: {r.stderr[-500:]}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/cold_start.json")
    ap.add_argument("--repeats", type=int, default=2, help="warm runs after the first (median reported)")
    a = ap.parse_args()
    from didymosnet.data import tag_frames
    from didymosnet.machine import machine_description

    f = [str(p) for p in tag_frames()[:2]]
    exe = [sys.executable, "-m", "didymosnet"]
    cases = {
        f"match-images {feat}": [*exe, "match-images", *f, "--features", feat]
        for feat in ("sift", "fast+didymosnet_pm", "fast+didymosnet_pmp", "dog+didymosnet")
    }
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cases["demo --fast --no-render"] = [*exe, "demo", "--fast", "--no-render", "--quiet", "--out", f"{tmp}/demo"]
        cases["match-images fast+didymosnet_pm, engine 1 thread"] = cases["match-images fast+didymosnet_pm"]
        caches = {}
        for name, cmd in cases.items():
            key = name.split(",")[0]  # the 1-thread row reuses its feature's caches
            k = caches.setdefault(key, len(caches))
            env = dict(os.environ, NUMBA_CACHE_DIR=f"{tmp}/numba-{k}", DIDYMOSNET_CACHE=f"{tmp}/dn-{k}")
            if name.endswith("engine 1 thread"):
                env["NUMBA_NUM_THREADS"] = "1"
            first = timed(cmd, env)
            warm = [timed(cmd, env) for _ in range(a.repeats)]
            rows.append({"command": name, "first_s": first, "second_s": statistics.median(warm), "warm_runs_s": warm})
            print(f"{name:38s} first {first:6.2f} s   second {statistics.median(warm):6.2f} s")
    by = {r["command"]: r for r in rows}
    ratio = {k: by[k]["second_s"] / by["match-images sift"]["second_s"] for k in by if k.startswith("match-images")}
    write_json(a.out, {"machine": machine_description(), "cpu_count": os.cpu_count(), "rows": rows, "second_run_vs_sift": ratio})


if __name__ == "__main__":
    main()
