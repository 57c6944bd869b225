"""Validation FPR95 and training loss against patches seen, for runs' ``metrics.csv`` files.

    python scripts/plot_training.py docs/results/training/*.csv --out docs/figures/training_curves.png

Each CSV is what ``didymosnet train`` writes to ``RUN/metrics.csv`` (one row per epoch); the
legend is the file name without ``.csv``. Patches seen = optimiser steps × 2 × batch pairs
(512 pairs unless ``--batch-pairs``).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from didymosnet.tools.plots import _plt, _save  # noqa: E402


def read_metrics(path: Path) -> dict[str, list[float]]:
    """Columns of a metrics.csv as float lists; a one-line error on anything else."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        cols = {k: [float(r[k]) for r in rows] for k in ("epoch", "step", "loss", "val_fpr95")}
    except (OSError, KeyError, ValueError, TypeError) as e:
        raise SystemExit(f"plot_training: {path}: not a didymosnet metrics.csv ({type(e).__name__}: {e})")
    if not rows:
        raise SystemExit(f"plot_training: {path}: no epochs")
    return cols


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/training_curves.png"))
    ap.add_argument("--batch-pairs", type=int, default=512)
    a = ap.parse_args(argv)
    runs = {p.stem: read_metrics(p) for p in a.csv}
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, c in runs.items():
        seen = [s * 2 * a.batch_pairs / 1e6 for s in c["step"]]
        best = min(c["val_fpr95"])
        ax0.plot(seen, c["val_fpr95"], marker=".", label=f"{name} (best {best:.1f})")
        ax1.plot(seen, c["loss"], marker=".", label=name)
    ax0.set_ylabel("validation FPR95 (%)")
    ax1.set_ylabel("training loss (± nets: no L2 term)")
    for ax in (ax0, ax1):
        ax.set_xlabel("patches seen (millions)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _save(plt, fig, a.out, "Training runs on Bennu (validation: 5 % of the tracks held out)")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
