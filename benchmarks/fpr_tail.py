"""Where FPR95 comes from: FPR at several recalls, and what the hardest matching pairs look like.

    python benchmarks/fpr_tail.py                                  # held-out bodies of $DATA
    python benchmarks/fpr_tail.py --data /work/data/dn_v2 --n-pairs 20000 --weights-dir DIR

FPR95 (paper, "Patch Matching") is set by the 5 % of matching pairs that are hardest for a
descriptor. This script draws the Table 1 pairs of each held-out body (the same
``eval.patches.eval_pairs`` and seed as ``didymosnet eval patches``), describes them with each
model and reports, per (body, model):

- ``fpr_at``: FPR (%) of the non-matching pairs at 50 … 99 % recall of the matching ones;
- ``dark_share_hard`` / ``dark_share_all``: the share of matching pairs with a patch that is
  more than 10 % near-black (≤ 4 of 255: cast shadow or space) among the model's hardest 5 %
  and among all matching pairs;
- ``fpr95_without_dark``: FPR95 (%) with every pair (matching or not) that has such a patch left out;
- ``hard_overlap_sift``: the share of the model's hardest 5 % that are also in SIFT's hardest 10 %.

Writes ``benchmarks/results/fpr_tail.json``, ``docs/figures/fpr_tail.png`` (FPR vs recall per
body, log scale) and ``docs/figures/fpr_tail_hardest.png`` (the hardest matching pairs of the
``didymosnet`` (else the second model) on the first body, each pair side by side).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _common import write_json  # noqa: E402

from didymosnet.eval.patches import eval_pairs, load_patch_model, machine, pair_distances_of  # noqa: E402
from didymosnet.metrics import fpr95  # noqa: E402
from didymosnet.patches import PatchDataset  # noqa: E402

RECALLS = (0.5, 0.7, 0.8, 0.9, 0.95, 0.99)
DARK_LEVEL = 4  # grey level counted as near-black (shadow or space)
DARK_FRACTION = 0.10  # a patch is "dark" above this share of near-black pixels
CURVE_RECALLS = np.linspace(0.3, 0.995, 60)  # the x axis of fpr_tail.png


def dark_fraction(patches: np.ndarray) -> np.ndarray:
    """Share of near-black pixels per patch, (N,) float in [0, 1]."""
    return (np.asarray(patches) <= DARK_LEVEL).reshape(len(patches), -1).mean(1)


def hardness(d: np.ndarray, lab: np.ndarray) -> np.ndarray:
    """Per matching pair: the fraction of non-matching pairs that are closer (0 easy … 1 hardest)."""
    neg = np.sort(d[lab == 0])
    return np.searchsorted(neg, d[lab == 1]) / len(neg)


def body_report(ds, models, n_pairs: int, seed: int) -> tuple[dict, dict]:
    """Results of every model on one dataset, and the arrays the figures need."""
    i, j, lab, lim = eval_pairs(ds, n_pairs, seed)
    pi, pj = i[lab == 1], j[lab == 1]
    dark_pair = np.maximum(dark_fraction(ds[i]), dark_fraction(ds[j])) > DARK_FRACTION
    dark = dark_pair[lab == 1]
    rows, hard = {}, {}
    for m in models:
        d = pair_distances_of(ds, m, i, j)
        h = hardness(d, lab)
        hard[m.name] = h
        top5 = h >= np.quantile(h, 0.95)
        rows[m.name] = {
            "fpr_at": {f"{r:.2f}": round(100 * fpr95(d, lab, recall=r), 2) for r in RECALLS},
            "dark_share_hard": round(float(dark[top5].mean()), 3),
            "dark_share_all": round(float(dark.mean()), 3),
            "fpr95_without_dark": round(100 * fpr95(d[~dark_pair], lab[~dark_pair]), 2),
            "weights_sha": m.weights_sha,
        }
        rows[m.name]["curve"] = [round(100 * fpr95(d, lab, recall=r), 3) for r in CURVE_RECALLS]
    if "sift" in hard:
        s10 = hard["sift"] >= np.quantile(hard["sift"], 0.90)
        for name, h in hard.items():
            top5 = h >= np.quantile(h, 0.95)
            rows[name]["hard_overlap_sift"] = round(float(s10[top5].mean()), 3)
    info = {"n_pos": int(lab.sum()), "n_neg": int(len(lab) - lab.sum()), "max_perspective": lim}
    return {"rows": rows, **info}, {"pi": pi, "pj": pj, "hard": hard, "dark": dark}


def plot_curves(path: Path, res: dict) -> None:
    from didymosnet.tools.plots import _plt, _save

    plt = _plt()
    bodies = list(res["bodies"])
    fig, axes = plt.subplots(1, len(bodies), figsize=(3.6 * len(bodies), 3.4), squeeze=False)
    r = CURVE_RECALLS * 100
    for ax, b in zip(axes[0], bodies):
        for name, row in res["bodies"][b]["rows"].items():
            ax.semilogy(r, np.maximum(row["curve"], 1e-2), label=f"{name} ({row['fpr_at']['0.95']:.1f})")
        ax.axvline(95, color="0.6", lw=0.8, ls="--")
        ax.set_title(b, fontsize=10)
        ax.set_xlabel("recall of matching pairs (%)")
        ax.set_ylim(0.05, 100)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, title="FPR95 %", title_fontsize=7)
    axes[0][0].set_ylabel("FPR of non-matching pairs (%)")
    _save(plt, fig, path, "FPR vs recall on held-out bodies (Table 1 pairs); FPR95 is the dashed line")


def plot_hardest(path: Path, ds, arrays: dict, name: str, body: str, n: int = 24) -> None:
    from didymosnet.tools.plots import _plt, _save

    plt = _plt()
    h = arrays["hard"][name]
    order = np.argsort(-h)[:n]
    cols = 4
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, 2 * cols, figsize=(2 * cols * 1.1, rows * 1.25))
    for k, idx in enumerate(order):
        r, c = divmod(k, cols)
        for s, p in enumerate((arrays["pi"][idx], arrays["pj"][idx])):
            ax = axes[r, 2 * c + s]
            ax.imshow(ds[np.array([p])][0], cmap="gray", vmin=0, vmax=255)
        axes[r, 2 * c].set_title(f"{100 * h[idx]:.0f}%{' dark' if arrays['dark'][idx] else ''}", fontsize=7, loc="left")
    for ax in axes.ravel():
        ax.axis("off")
    _save(
        plt,
        fig,
        path,
        f"{body}: the {n} hardest matching pairs for {name}\n"
        "% = share of non-matching pairs closer; dark = a patch > 10 % near-black",
    )


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data",
        default=os.environ.get("DATA", "/work/data/didymosnet"),
        help="folder with <body>_sift.h5 (default $DATA or /work/data/didymosnet)",
    )
    ap.add_argument("--bodies", default="67p,eros,itokawa,phobos", help="held-out bodies (comma list)")
    ap.add_argument("--models", default="sift,hynet,didymosnet", help="comma list; sift first")
    ap.add_argument("--weights-dir", default=None, help="DIR/<model>.pt (default: the shipped weights)")
    ap.add_argument("--n-pairs", type=int, default=20_000, help="matching (and non-matching) pairs per body")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/fpr_tail.json")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs/figures", help="folder for the two PNGs")
    a = ap.parse_args(argv)
    files = [Path(a.data) / f"{b}_sift.h5" for b in a.bodies.split(",")]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        ap.error(f"patch file(s) not found: {', '.join(missing)} (build them: scripts/build_standard_datasets.sh)")
    models = [load_patch_model(m, weights_dir=a.weights_dir) for m in a.models.split(",")]
    own = [f"{m.name} on {m.train_body}" for m in models if m.train_body in a.bodies.split(",")]
    if own:
        ap.error(f"not a held-out body: {', '.join(own)} (its training body)")
    res = {
        "config": {
            "data": str(a.data),
            "models": a.models,
            "n_pairs": a.n_pairs,
            "seed": a.seed,
            "recalls": RECALLS,
            "dark_level": DARK_LEVEL,
            "dark_fraction": DARK_FRACTION,
        },
        "machine": machine(),
        "bodies": {},
    }
    t0 = time.perf_counter()
    mosaic_done = False
    for f in files:
        with PatchDataset(f) as ds:
            body = f.name.split("_")[0]
            res["bodies"][body], arrays = body_report(ds, models, a.n_pairs, a.seed)
            for name, row in res["bodies"][body]["rows"].items():
                print(
                    f"{body:8s} {name:12s} "
                    + "  ".join(f"@{k}: {v:6.2f}" for k, v in row["fpr_at"].items())
                    + f"  dark hard/all {row['dark_share_hard']:.2f}/{row['dark_share_all']:.2f}"
                    f"  FPR95 without dark {row['fpr95_without_dark']:.2f}",
                    flush=True,
                )
            if not mosaic_done and len(models) > 1:
                name = "didymosnet" if "didymosnet" in arrays["hard"] else models[1].name
                plot_hardest(a.figures / "fpr_tail_hardest.png", ds, arrays, name, body)
                mosaic_done = True
    res["seconds"] = round(time.perf_counter() - t0, 1)
    write_json(a.out, res)
    plot_curves(a.figures / "fpr_tail.png", res)
    print(f"wrote {a.figures / 'fpr_tail.png'} and {a.figures / 'fpr_tail_hardest.png'}")
    return res


if __name__ == "__main__":
    from didymosnet.errors import UserError

    try:
        main()
    except UserError as e:  # bad patch file, unknown model, missing weights: one line
        sys.exit(f"fpr_tail.py: error: {e}")
