"""Binary-net recipe ablation: FPR95 of DidymosNet± / ±′ trained from scratch, warm-started, and
warm-started + distilled (equal steps), against SIFT, SimHash of the float DidymosNet, and the shipped nets.

    python benchmarks/binary_ablation.py --runs /work/runs --data FILE.h5 [FILE.h5 ...]
        [--variants scratch,warm,warm_distill] [--prefix bennu_fast_] [--n-pairs 10000]
        [--simhash-seeds 5] [--extra MODEL:LABEL=RUN_DIR ...] [--out benchmarks/results/binary_ablation.json]

Run directories are ``RUNS/<prefix><pm|pmp>_<variant>/model.pt`` (``scripts/train_binary_ablation.sh``);
``--extra didymosnet_pmp:from_pm=/work/runs/bennu_fast_pmp_from_pm`` adds any other run as a row.
Every model is scored on the same pairs of every file (``eval.patches.eval_pairs``, seed 0). The
``simhash`` row is the mean over ``--simhash-seeds`` random projections (256 bits) of the shipped
float DidymosNet's descriptors. Writes JSON and a Markdown table next to it, with the issue's ratios
(± / SIFT, ±′ / SIFT, each net / SimHash).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results  # noqa: E402


def main(argv=None) -> int:
    from didymosnet.errors import UserError
    from didymosnet.eval import patches as ep
    from didymosnet.machine import machine_description
    from didymosnet.metrics import fpr95
    from didymosnet.patches import PatchDataset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True)
    ap.add_argument("--data", type=Path, nargs="+", required=True)
    ap.add_argument("--variants", default="scratch,warm,warm_distill")
    ap.add_argument("--prefix", default="bennu_fast_")
    ap.add_argument("--n-pairs", type=int, default=10000)
    ap.add_argument("--simhash-seeds", type=int, default=5)
    ap.add_argument("--extra", nargs="*", default=[], metavar="MODEL:LABEL=RUN_DIR", help="more runs, one row each")
    ap.add_argument(
        "--only-extra",
        action="store_true",
        help="score only the --extra rows (compare with an earlier run's JSON on the same files: same pairs)",
    )
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "binary_ablation.json")
    a = ap.parse_args(argv)
    try:
        models = {}
        if not a.only_extra:
            models = {"sift": ep.load_patch_model("sift"), "didymosnet (float)": ep.load_patch_model("didymosnet")}
            models["didymosnet_pm (shipped)"] = ep.load_patch_model("didymosnet_pm")
            models["didymosnet_pmp (shipped)"] = ep.load_patch_model("didymosnet_pmp")
        for v in [x for x in a.variants.split(",") if x]:
            for m in ("pm", "pmp"):
                w = a.runs / f"{a.prefix}{m}_{v}" / "model.pt"
                if w.is_file():
                    models[f"didymosnet_{m} ({v})"] = ep.load_patch_model(f"didymosnet_{m}", weights=w)
                else:
                    print(f"no {w}: row left out", file=sys.stderr)
        for spec in a.extra:
            head, run = spec.split("=", 1)
            m, label = head.split(":", 1)
            w = Path(run) / "model.pt"
            if w.is_file():
                models[f"{m} ({label})"] = ep.load_patch_model(m, weights=w)
            else:
                print(f"no {w}: row left out", file=sys.stderr)
    except UserError as e:
        raise SystemExit(f"binary_ablation: {e}") from None
    if not models:
        raise SystemExit("binary_ablation: nothing to score (no --extra run has a model.pt)")
    rows = []
    for path in a.data:
        with PatchDataset(path) as ds:
            body = ep.dataset_body(ds)
            det = str(ds.attrs.get("detector", "?"))
            i, j, lab, _ = ep.eval_pairs(ds, a.n_pairs, 0)
            uniq, inv = np.unique(np.concatenate([i, j]), return_inverse=True)
            patches = ds[uniq]
            ia, ib = inv[: len(i)], inv[len(i) :]
            cache = {}
            for name, m in models.items():
                d = np.asarray(m.describe(patches), np.float32)
                cache[name] = d
                f = 100 * fpr95(np.linalg.norm(d[ia] - d[ib], axis=1), lab)
                rows.append({"file": str(path), "body": body, "detector": det, "model": name, "fpr95": f})
                print(f"{body} {det} {name}: {f:.2f}", flush=True)
            sh = []
            for s in range(a.simhash_seeds if "didymosnet (float)" in cache else 0):
                b = ep.simhash(cache["didymosnet (float)"], seed=s)
                sh.append(100 * fpr95(np.linalg.norm(b[ia] - b[ib], axis=1), lab))
            if not sh:
                continue
            rows.append(
                {
                    "file": str(path),
                    "body": body,
                    "detector": det,
                    "model": "simhash (float didymosnet)",
                    "fpr95": float(np.mean(sh)),
                    "seeds": sh,
                }
            )
            print(f"{body} {det} simhash: {np.mean(sh):.2f} ({min(sh):.2f}-{max(sh):.2f})", flush=True)
    cols = sorted({(r["detector"], r["body"]) for r in rows})
    names = list(dict.fromkeys(r["model"] for r in rows))
    get = {(r["model"], r["detector"], r["body"]): r["fpr95"] for r in rows}
    md = [
        f"FPR95 (%), {a.n_pairs} + {a.n_pairs} pairs per file; training body Bennu (held out: the rest).",
        "",
        "| model | " + " | ".join(f"{b} ({d})" for d, b in cols) + " |",
        "|---|" + "---:|" * len(cols),
    ]
    for n in names:
        md.append(f"| {n} | " + " | ".join(f"{get.get((n, d, b), float('nan')):.2f}" for d, b in cols) + " |")
    md += [
        "",
        "Ratios (lower is better; goals: ± ≤ 0.5 × SIFT, ±′ ≤ 1.0 × SIFT, both ≤ 0.75 × SimHash):",
        "",
        "| model | vs | " + " | ".join(f"{b} ({d})" for d, b in cols) + " |",
        "|---|---|" + "---:|" * len(cols),
    ]
    for n in names:
        if not n.startswith("didymosnet_p"):
            continue
        for ref in ("sift", "simhash (float didymosnet)"):
            if not all((ref, d, b) in get for d, b in cols):
                continue
            md.append(
                f"| {n} | {ref.split(' ')[0]} | " + " | ".join(f"{get[(n, d, b)] / get[(ref, d, b)]:.2f}" for d, b in cols) + " |"
            )
    res = {
        "rows": rows,
        "n_pairs": a.n_pairs,
        "machine": machine_description(),
        "command": "python benchmarks/binary_ablation.py " + " ".join(argv or sys.argv[1:]),
    }
    write_results(a.out, res, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
