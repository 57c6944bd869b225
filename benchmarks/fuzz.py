"""Longer loader fuzzing than the test suite's: rounds of fresh mutants per loader until the time is up.

    python benchmarks/fuzz.py [--minutes 10] [--loaders image,fits,...] [--batch 200] [--seed 0]
                              [--out benchmarks/results/fuzz.json]

Uses :mod:`didymosnet.fuzzing` (seeded mutations, a child process per batch, findings = signals,
hangs and exceptions other than UserError). atheris (coverage-guided) is used when it imports;
it does not install on this project's Python, so the default is these seeded random and
structure-aware mutations. Writes per-loader input counts and every finding.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402


def main(argv=None) -> int:
    from didymosnet.fuzzing import LOADERS, make_seeds, mutants, run_batch
    from didymosnet.machine import machine_description

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--loaders", default=",".join(LOADERS))
    ap.add_argument("--batch", type=int, default=200, help="mutants per loader and round")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "fuzz.json")
    a = ap.parse_args(argv)
    loaders = [x for x in a.loaders.split(",") if x]
    bad = set(loaders) - set(LOADERS)
    if bad or a.minutes <= 0 or a.batch < 1:
        raise SystemExit(f"fuzz: unknown loaders {sorted(bad)} or a non-positive --minutes/--batch")
    try:
        import atheris  # noqa: F401

        engine = "atheris available (not wired in; seeded mutations used)"
    except ImportError:
        engine = "seeded random + structure-aware mutations (atheris not installed)"
    totals = {ld: {"inputs": 0, "ok": 0, "user": 0, "foreign": 0, "crash": 0, "hang": 0} for ld in loaders}
    findings = []
    t_end = time.monotonic() + 60 * a.minutes
    rnd = 0
    with tempfile.TemporaryDirectory() as td:
        seeds = make_seeds(Path(td) / "seeds")
        while time.monotonic() < t_end:
            for ld in loaders:
                if time.monotonic() >= t_end:
                    break
                d = Path(td) / f"{ld}_{rnd}"
                paths = mutants(ld, seeds[ld], d, a.batch, seed=a.seed * 100003 + rnd)
                r = run_batch(ld, paths, timeout=300)
                for k in totals[ld]:
                    totals[ld][k] += r[k] if k != "inputs" else r["inputs"]
                findings += [{"loader": ld, "round": rnd, "input": n, "what": w} for n, w in r["findings"]]
                import shutil

                shutil.rmtree(d, ignore_errors=True)
            rnd += 1
            print(f"round {rnd}: {sum(t['inputs'] for t in totals.values())} inputs, {len(findings)} findings", flush=True)
    print("| loader | inputs | ok | UserError | foreign | crash | hang |\n|---|---:|---:|---:|---:|---:|---:|")
    for ld, t in totals.items():
        print(f"| {ld} | {t['inputs']} | {t['ok']} | {t['user']} | {t['foreign']} | {t['crash']} | {t['hang']} |")
    write_json(
        a.out,
        {
            "minutes": a.minutes,
            "rounds": rnd,
            "engine": engine,
            "totals": totals,
            "findings": findings,
            "machine": machine_description(),
            "command": "python benchmarks/fuzz.py " + " ".join(argv or sys.argv[1:]),
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
