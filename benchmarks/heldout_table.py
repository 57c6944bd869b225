"""Table 1 per held-out file, with the binary-net goals of issue #15, from `didymosnet eval patches` JSONs.

    python benchmarks/heldout_table.py SHIPPED.json UNIVERSAL.json [--out benchmarks/results/table1_heldout_s20.json]

Each input is the JSON of one ``didymosnet eval patches FILES --models ... --n-pairs N --json OUT`` run on
the same patch files and pairs (same seed and N): the first with the Bennu-only shipped weights, the
second with ``--weights-dir`` of the universal files. One row per (weights set, model), one column per
file (FPR95 %, lower is better), and for the binary nets the number of files where they meet each goal:
FPR95 ≤ ½ SIFT's (±), ≤ SIFT's (±′), and ≤ 0.75 × SimHash of the Bennu-only float DidymosNet (both).
Writes the JSON and a Markdown table next to it (.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _common import write_results

BINARY_GOAL = {"didymosnet_pm": ("≤ ½ SIFT", 0.5), "didymosnet_pmp": ("≤ SIFT", 1.0)}


def _table(path: Path) -> tuple[dict, list[str], dict]:
    try:
        d = json.loads(Path(path).read_text())
        results = d["results"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"heldout_table.py: {path}: not a readable `didymosnet eval patches --json` file ({e!r})") from None
    t: dict[str, dict[str, float]] = {}
    files: list[str] = []
    weights: dict[str, str] = {}
    for r in results:
        f = Path(r["dataset"]).stem
        if f not in files:
            files.append(f)
        t.setdefault(r["model"], {})[f] = r["fpr95"]
        if r.get("weights"):
            weights[r["model"]] = f"{Path(r['weights']).name} ({r.get('weights_sha', '')})"
    return t, files, weights


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("shipped", type=Path)
    ap.add_argument("universal", type=Path)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "table1_heldout_s20.json")
    a = ap.parse_args()
    ship, files, wa = _table(a.shipped)
    univ, files_u, wb = _table(a.universal)
    if files_u != files:
        raise SystemExit(f"the two runs scored different files: {files} vs {files_u}")
    if "sift" not in ship or "simhash" not in ship:
        raise SystemExit("the shipped run needs the sift and simhash rows")
    sift, sim = ship["sift"], ship["simhash"]
    rows = [("—", "sift", sift)] + [("Bennu-only", m, v) for m, v in ship.items() if m != "sift"]
    rows += [("universal", m, v) for m, v in univ.items()]
    res = {"files": files, "rows": [], "inputs": [str(a.shipped), str(a.universal)], "weights": {"shipped": wa, "universal": wb}}
    md = [
        "| weights | model | " + " | ".join(files) + " | mean | goal met (files) | ≤ 0.75 SimHash (files) |",
        "|---|---|" + "---:|" * (len(files) + 3),
    ]
    for ws, m, v in rows:
        vals = [v[f] for f in files]
        row = {"weights": ws, "model": m, "fpr95": dict(zip(files, vals)), "mean": round(sum(vals) / len(vals), 2)}
        goal = sim_goal = ""
        if m in BINARY_GOAL:
            label, k = BINARY_GOAL[m]
            n = sum(v[f] <= k * sift[f] for f in files)
            ns = sum(v[f] <= 0.75 * sim[f] for f in files)
            row.update(goal=label, goal_met=n, simhash_goal_met=ns)
            goal, sim_goal = f"{label}: {n}/{len(files)}", f"{ns}/{len(files)}"
        res["rows"].append(row)
        cells = " | ".join(f"{x:.2f}" for x in vals)
        md.append(f"| {ws} | {m} | {cells} | {row['mean']:.2f} | {goal} | {sim_goal} |")
    md.append("")
    md.append("SimHash: 256-bit sign of a random Gaussian projection of the float DidymosNet of the same weights set")
    src = {k: w.get("simhash", w.get("didymosnet", "?")) for k, w in (("shipped", wa), ("universal", wb))}
    md.append(f"(the float files, name and SHA-256 prefix: Bennu-only {src['shipped']}; universal {src['universal']});")
    md.append("the goal column uses the Bennu-only one.")
    write_results(a.out, res, md)


if __name__ == "__main__":
    main()
