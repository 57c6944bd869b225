"""Select a run's epoch on a validation set of other renders: FPR95 of every kept epoch and of other candidates.

    python benchmarks/epoch_selection.py RUN_DIR --model didymosnet_pmp --files V3/*.h5 \
        [--also NAME=WEIGHTS ...] [--incumbent NAME=WEIGHTS] [--check NAME=WEIGHTS ...] [--sift] \
        [--n-pairs 10000] --out OUT.json [--plot OUT.png]

``RUN_DIR`` is a ``didymosnet train`` run with ``train.keep_epochs`` (its ``epoch_NNN.pt`` files). Each epoch,
and each ``--also`` file (other candidates, the incumbent), is scored with the Table 1 protocol
(:func:`didymosnet.eval.patches.main`: seed-0 pairs, ``--n-pairs`` matching + as many non-matching per file) on
every ``--files`` patch file; its score is the mean FPR95 over the files. ``--incumbent`` (the shipped file) and
``--check`` files (e.g. one already seen on the test files) are scored and reported but never selected, and
``--sift`` adds SIFT's row. The selected entry is the candidate (epochs and ``--also``) with the lowest mean; a
collapsed epoch is never a candidate; ``beats_incumbent`` says whether its mean is below the incumbent's. Writes the JSON and a
Markdown table (.md), and with ``--plot`` a figure of the run's own validation and this score per epoch.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _common import write_results


def _named(s: str) -> tuple[str, Path]:
    name, sep, path = s.partition("=")
    if not sep or not name or not path:
        raise argparse.ArgumentTypeError(f"expected NAME=WEIGHTS, got {s!r}")
    return name, Path(path)


def score(weights: Path | None, model: str, files: list[Path], n_pairs: int) -> dict:
    """{file stem: FPR95 %} and their mean for one weights file (None: ``model`` needs none, e.g. sift)."""
    from didymosnet.eval.patches import main as eval_patches

    w = None if weights is None else str(weights)
    r = eval_patches([str(f) for f in files], [model], weights=w, n_pairs=n_pairs, seed=0, cross_body=False)
    fpr = {Path(x["dataset"]).stem: x["fpr95"] for x in r["results"]}
    return {"fpr95": fpr, "mean": sum(fpr.values()) / len(fpr), "weights_sha": r["results"][0].get("weights_sha")}


def main() -> None:
    from didymosnet.models.zoo import read_weights

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--model", required=True)
    ap.add_argument("--files", type=Path, nargs="+", required=True)
    ap.add_argument("--also", type=_named, action="append", default=[], metavar="NAME=WEIGHTS")
    ap.add_argument("--incumbent", type=_named, metavar="NAME=WEIGHTS")
    ap.add_argument("--check", type=_named, action="append", default=[], metavar="NAME=WEIGHTS")
    ap.add_argument("--sift", action="store_true", help="add SIFT's row (no weights)")
    ap.add_argument("--n-pairs", type=int, default=10_000)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--plot", type=Path)
    a = ap.parse_args()
    epochs = sorted(a.run.glob("epoch_*.pt"))
    if not epochs:
        raise SystemExit(f"epoch_selection.py: {a.run} holds no epoch_NNN.pt (train with train.keep_epochs: true)")
    for f in a.files:
        if not f.is_file():
            raise SystemExit(f"epoch_selection.py: {f}: no such patch file")
    rows = []
    for f in epochs:
        meta = read_weights(f)["meta"]
        val, e = json.loads(meta.get("epoch_val") or "{}"), int(meta["epochs_done"])
        rows.append(
            {
                "name": f"epoch {e}",
                "epoch": e,
                "file": str(f),
                "role": "candidate",
                "run_val_fpr95": val.get("val_fpr95"),
                "collapsed": bool(val.get("collapsed")),
                **score(f, a.model, a.files, a.n_pairs),
            }
        )
        print(f"{f.name}: run val {val.get('val_fpr95', float('nan')):.2f}, mean {rows[-1]['mean']:.2f}", flush=True)
    for role, items in (("candidate", a.also), ("incumbent", [a.incumbent] if a.incumbent else []), ("check", a.check)):
        for name, w in items:
            rows.append({"name": name, "file": str(w), "role": role, **score(w, a.model, a.files, a.n_pairs)})
            print(f"{name}: mean {rows[-1]['mean']:.2f}", flush=True)
    if a.sift:
        rows.append({"name": "SIFT", "file": None, "role": "reference", **score(None, "sift", a.files, a.n_pairs)})
    cands = [r for r in rows if r["role"] == "candidate" and not r.get("collapsed")]
    best = min(cands, key=lambda r: r["mean"]) if cands else None
    inc = next((r for r in rows if r["role"] == "incumbent"), None)
    stems = list(rows[0]["fpr95"])
    md = [
        f"Mean FPR95 (%) of `{a.model}` on {len(stems)} validation files ({a.n_pairs} + {a.n_pairs} pairs each, seed 0)",
        "",
        "| entry | role | run's own val | " + " | ".join(stems) + " | mean |",
        "|---|---|---:|" + "---:|" * (len(stems) + 1),
    ]
    for r in rows:
        own = "" if r.get("run_val_fpr95") is None else f"{r['run_val_fpr95']:.2f}"
        mark = " **(selected)**" if r is best else (" (collapsed)" if r.get("collapsed") else "")
        md.append(
            f"| {r['name']}{mark} | {r['role']} | {own} | "
            + " | ".join(f"{r['fpr95'][s]:.2f}" for s in stems)
            + f" | {r['mean']:.2f} |"
        )
    res = {
        "run": str(a.run),
        "model": a.model,
        "files": [str(f) for f in a.files],
        "n_pairs": a.n_pairs,
        "seed": 0,
        "entries": rows,
        "selected": None if best is None else best["name"],
        "beats_incumbent": None if best is None or inc is None else best["mean"] < inc["mean"],
    }
    from didymosnet.machine import machine_description

    res["machine"] = machine_description()
    write_results(a.out, res, md)
    if a.plot:
        _plot(rows, best, a.plot, a.model)


def _plot(rows: list[dict], best: dict | None, path: Path, model: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ep = [r for r in rows if "epoch" in r]
    fig, ax = plt.subplots(figsize=(8.8, 3.8), dpi=120)
    x = [r["epoch"] for r in ep]
    ax.plot(x, [r["run_val_fpr95"] for r in ep], "o--", color="0.5", label="run's own validation (training renders)")
    ax.plot(x, [r["mean"] for r in ep], "o-", color="C0", label="mean over the validation files (other renders)")
    for k, r in enumerate(r for r in rows if "epoch" not in r):
        ax.axhline(
            r["mean"],
            color=f"C{k + 1}",
            ls={"check": ":", "reference": "-."}.get(r["role"], "-"),
            lw=1,
            label=f"{r['name']} ({r['role']}{', selected' if r is best else ''}): {r['mean']:.2f}",
        )
    if best is not None and "epoch" in best:
        ax.plot([best["epoch"]], [best["mean"]], "*", ms=14, color="C3", label=f"selected: {best['name']}")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel("epoch")
    ax.set_ylabel("FPR95 (%)")
    ax.set_title(f"{model}: epoch selection")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
