"""Regenerate the runtime table (paper Table 3) for 1 and 2 threads.

    python benchmarks/runtime_table.py [--repeats 5] [--out benchmarks/results]

Writes ``runtime.json`` ({"results": [...both thread settings...], "machine", "ratios":
{"1": ..., "2": ...}, ...}) and ``runtime.md`` (one table per thread setting plus the
speed-up ratios). The results of 1 thread are written as soon as they are done.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from didymosnet.eval.runtime import format_markdown, ratios, run_benchmark


def write(out: Path, runs: dict) -> None:
    first = next(iter(runs.values()))
    res = {
        "results": [r for v in runs.values() for r in v["results"]],
        "machine": first["machine"],
        "image": first["image"],
        "repeats": first["repeats"],
        "versions": {k: first[k] for k in ("torch", "numba", "numpy", "opencv")},
        "ratios": {t: v["ratios"] for t, v in runs.items()},
        "seconds": {t: v["seconds"] for t, v in runs.items()},
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "runtime.json").write_text(json.dumps(res, indent=2))
    md = [
        f"Machine: {res['machine']}  ",
        f"Image: {res['image']}  ",
        f"Median of {res['repeats']} runs after a warm-up; rows interleaved in one process per thread setting. "
        "Extract = detect/cut/describe in ms; match = mutual NN of one pair.",
        "",
    ]
    for t, v in runs.items():
        md += (
            [f"### {t} thread{'s' if t != '1' else ''}", "", format_markdown(v), "", "| ratio | value |", "|---|---|"]
            + [f"| {k} | {x} |" for k, x in v["ratios"].items()]
            + [""]
        )
    (out / "runtime.md").write_text("\n".join(md))


def _load(out: Path) -> dict:
    """Per-thread-setting runs from an existing runtime.json (for --merge)."""
    p = out / "runtime.json"
    if not p.is_file():
        return {}
    old = json.loads(p.read_text())
    for r in old["results"]:
        if r["feature"] == "superpoint":  # dense network: no per-descriptor cost (older files had one)
            r["ms_per_desc"] = None
    runs = {}
    for t, rat in old["ratios"].items():
        runs[t] = {
            "results": [r for r in old["results"] if str(r["threads"]) == t],
            "machine": old["machine"],
            "image": old["image"],
            "repeats": old["repeats"],
            "ratios": rat,
            "seconds": old.get("seconds", {}).get(t),
            **old["versions"],
        }
    return runs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    ap.add_argument("--rows", nargs="+", default=None, help="only these rows (default: all)")
    ap.add_argument(
        "--merge", action="store_true", help="keep the other thread settings already in OUT/runtime.json (re-runs replace theirs)"
    )
    args = ap.parse_args(argv)
    runs = _load(Path(args.out)) if args.merge else {}
    for t in args.threads:
        t0 = time.time()
        res = run_benchmark(
            threads=t, repeats=args.repeats, rows=args.rows, log=lambda m: print(f"[{t} thr] {m}", file=sys.stderr)
        )
        res["ratios"] = ratios(res)
        res["seconds"] = round(time.time() - t0, 1)
        runs[str(t)] = res
        write(Path(args.out), runs)
        print(format_markdown(res), "\n", json.dumps(res["ratios"], indent=1), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
