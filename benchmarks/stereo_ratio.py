"""Precision of each feature against a reference feature (default ORB), per scene and feature count, from
``didymosnet eval stereo --json`` files (the reference may be in any of them).

    python benchmarks/stereo_ratio.py RESULTS.json [MORE.json ...] [--ref orb] [--goal 1.5] [--out OUT.json]

Prints one line per (file, feature, scene, n): precision %, the reference's, their ratio and pose AUC@20°,
then per feature the cells at or above ``--goal`` (issue #15: FAST+± at least 1.5× ORB's precision on every
scene, at 500 and 1000 features).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", type=Path)
    ap.add_argument("--ref", default="orb")
    ap.add_argument("--goal", type=float, default=1.5)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    files = {}
    for f in a.results:
        try:
            files[f] = json.loads(f.read_text())["results"]
            ok = all({"scene", "feature", "n_features", "precision", "auc20"} <= set(r) for r in files[f])
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise SystemExit(f"stereo_ratio: {f}: not a `didymosnet eval stereo --json` file ({type(e).__name__}: {e})")
        if not ok:
            raise SystemExit(f"stereo_ratio: {f}: rows without scene/feature/n_features/precision/auc20")
    ref = {(r["scene"], r["n_features"]): r for rs in files.values() for r in rs if r["feature"] == a.ref}
    rows = []
    for f, rs in files.items():
        for r in rs:
            o = ref.get((r["scene"], r["n_features"]))
            if r["feature"] == a.ref or o is None or not r.get("available", True):
                continue
            ratio = r["precision"] / o["precision"] if o["precision"] > 0 else float("inf")
            rows.append(
                {
                    "file": f.name,
                    "feature": r["feature"],
                    "scene": r["scene"],
                    "n_features": r["n_features"],
                    "precision": r["precision"],
                    "ref_precision": o["precision"],
                    "ratio": ratio,
                    "auc20": r["auc20"],
                    "ref_auc20": o["auc20"],
                }
            )
            print(
                f"{f.name} {r['feature']} {r['scene']} n={r['n_features']}: P {r['precision']:.3f} % vs "
                f"{a.ref} {o['precision']:.3f} % = {ratio:.2f}x; AUC@20 {r['auc20']:.1f} vs {o['auc20']:.1f}"
            )
    summary = {}
    for row in rows:
        k = f"{row['file']}:{row['feature']}"
        s = summary.setdefault(k, {"cells": 0, "at_goal": 0, "min_ratio": float("inf")})
        s["cells"] += 1
        s["at_goal"] += row["ratio"] >= a.goal
        s["min_ratio"] = min(s["min_ratio"], row["ratio"])
    for k, s in summary.items():
        print(f"{k}: {s['at_goal']}/{s['cells']} cells >= {a.goal}x {a.ref}, lowest {s['min_ratio']:.2f}x")
    if a.out:
        write_json(a.out, {"ref": a.ref, "goal": a.goal, "rows": rows, "summary": summary})
    return 0


if __name__ == "__main__":
    sys.exit(main())
