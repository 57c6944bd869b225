"""Leave-one-body-out table (issue #16): FPR95 on each held-out body of the universal DidymosNet trained
with and without that body's renders, beside the Bennu-only shipped net.

    python benchmarks/lobo_table.py --heldout /work/data/heldout2 --all /work/runs/s10_universal_v2
        --without '/work/runs/s11_lobo_{body}' [--bodies 67p,eros,itokawa,phobos] [--wise 0.5]
        [--n-pairs 10000] [--out benchmarks/results/lobo_s11.json]

Test files: ``HELDOUT/<body>_fast.h5`` and ``<body>_sift.h5`` (the small held-out sets, render seed 0;
the universal runs train on other renders of the same bodies, seed 1). ``--all`` is the run (folder
with model.pt, or a weights file) that saw every body; ``--without`` the runs that left one out
(``{body}`` is replaced). ``--wise A`` adds, for each of the two, the weight-space interpolation with
the shipped net at share A (``models.interpolate_weights``, WiSE-FT). Every model is scored on the
same pairs (``eval.patches.eval_pairs``, seed 0), so rows compare with the other Table 1 files of
these sets. Writes JSON and a Markdown table next to it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results  # noqa: E402


def _weights(p: str | Path) -> Path:
    p = Path(p)
    return p / "model.pt" if p.is_dir() else p


def main(argv=None) -> int:
    from didymosnet.errors import UserError
    from didymosnet.eval import patches as ep
    from didymosnet.machine import machine_description
    from didymosnet.models import interpolate_weights
    from didymosnet.patches import PatchDataset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heldout", type=Path, required=True)
    ap.add_argument("--all", required=True, help="run folder or weights file trained on every body")
    ap.add_argument("--without", required=True, help="run folder / weights pattern with {body}")
    ap.add_argument("--bodies", default="67p,eros,itokawa,phobos")
    ap.add_argument("--model", default="didymosnet")
    ap.add_argument("--wise", type=float, help="also score the interpolation with the shipped net at this share")
    ap.add_argument("--n-pairs", type=int, default=10000)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "lobo.json")
    a = ap.parse_args(argv)
    if "{body}" not in a.without:
        raise SystemExit("lobo_table: --without must contain {body}")
    bodies = [b for b in a.bodies.split(",") if b]
    rows = []
    with tempfile.TemporaryDirectory() as td:
        try:
            shipped = ep.load_patch_model(a.model)
            variants = {"all": _weights(a.all)}
            for b in bodies:
                variants[f"without {b}"] = _weights(a.without.format(body=b))
            for k, w in list(variants.items()):
                if not w.is_file():
                    raise UserError(f"no weights file {w}")
                if a.wise is not None:
                    variants[f"{k}, wise {a.wise:g}"] = interpolate_weights(
                        f"pretrained:{a.model}", w, a.wise, Path(td) / f"{len(variants)}.pt"
                    )
            models = {k: ep.load_patch_model(a.model, weights=w) for k, w in variants.items()}
        except UserError as e:
            raise SystemExit(f"lobo_table: {e}") from None
        for b in bodies:
            for det in ("fast", "sift"):
                path = a.heldout / f"{b}_{det}.h5"
                if not path.is_file():
                    raise SystemExit(f"lobo_table: no held-out file {path}")
                use = {"shipped (Bennu only)": shipped} | {
                    k: m for k, m in models.items() if k.startswith("all") or k.startswith(f"without {b}")
                }
                with PatchDataset(path) as ds:
                    for name, m in use.items():
                        f = ep.evaluate_dataset(ds, m, a.n_pairs, 0)["fpr95"]
                        rows.append({"body": b, "detector": det, "model": name.replace(f"without {b}", "without X"), "fpr95": f})
                        print(f"{b} {det} {name}: {f:.2f}", flush=True)
    cols = [(b, d) for b in bodies for d in ("fast", "sift")]
    names = list(dict.fromkeys(r["model"] for r in rows))
    get = {(r["model"], r["body"], r["detector"]): r["fpr95"] for r in rows}
    md = [
        f"FPR95 (%), {a.n_pairs} + {a.n_pairs} pairs per held-out file; X = the column's body.",
        "",
        "| model | " + " | ".join(f"{b} {d.upper()}" for b, d in cols) + " |",
        "|---|" + "---:|" * len(cols),
    ]
    for n in names:
        md.append(f"| {n} | " + " | ".join(f"{get.get((n, b, d), float('nan')):.2f}" for b, d in cols) + " |")
    res = {
        "rows": rows,
        "n_pairs": a.n_pairs,
        "machine": machine_description(),
        "command": "python benchmarks/lobo_table.py " + " ".join(argv or sys.argv[1:]),
    }
    write_results(a.out, res, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
