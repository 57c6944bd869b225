"""Copy trained runs' best weights into the package and write their budget record.

    python scripts/install_weights.py [--runs /work/runs] [--prefix bennu_] [--suffix _v2] [MODEL...]

For each model, ``RUNS/<prefix><model><suffix>/model.pt`` (the best-validation weights that
``didymosnet train`` writes) is re-saved as ``src/didymosnet/weights/<model>.pt`` with
``train_body`` and the config file added to its metadata, and the training budget of every
shipped file is (re)written to ``src/didymosnet/weights/BUDGET.md`` and ``budget.json``.
A file over 5 MB (MiB) in float32 (HyNet) is stored in float16; one still over is refused.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WDIR = ROOT / "src" / "didymosnet" / "weights"
MODELS = ["hynet", "didymosnet", "didymosnet_pm", "didymosnet_pmp"]
MAX_BYTES = 5 * 1024 * 1024


def install(run: Path, model: str, body: str) -> Path:
    from didymosnet.models.zoo import build_model, load_weights, save_weights

    net = build_model(model)
    meta = load_weights(net, run / "model.pt")
    meta.update(train_body=body, run_dir=str(run),
                config_file=f"configs/pretrained/{run.name}.yaml")
    out = save_weights(net.eval(), WDIR / f"{model}.pt", meta=meta)
    if out.stat().st_size > MAX_BYTES:  # HyNet: 5.35 MB in float32
        out = save_weights(net.eval(), out, meta=meta, half=True)
    if out.stat().st_size > MAX_BYTES:
        size = out.stat().st_size
        out.unlink()
        raise SystemExit(f"{out.name}: {size} bytes is over the 5 MB limit even in float16")
    return out


def budget_record() -> list[dict]:
    import torch

    rows = []
    for p in sorted(WDIR.glob("*.pt")):
        blob = torch.load(p, map_location="cpu", weights_only=True)
        m = blob["meta"]
        rows.append({"file": p.name, "model": blob["model"], "bytes": p.stat().st_size,
                     "sha256": hashlib.sha256(p.read_bytes()).hexdigest(),
                     "train_body": m.get("train_body"), "train_file": m.get("train_file"),
                     "train_patches": m.get("train_patches"), "epochs_done": m.get("epochs_done"),
                     "epochs_planned": m.get("epochs"), "steps": m.get("steps"),
                     "patches_seen": int(m.get("steps", 0)) * 2 * int(m.get("batch_pairs", 0)),
                     "wall_s": m.get("wall_s"), "best_val_fpr95": m.get("best_val_fpr95"),
                     "machine": m.get("machine"), "config_file": m.get("config_file"),
                     "stored_dtype": m.get("stored_dtype", "float32"),
                     "threads": json.loads(m.get("config") or "{}").get("train", {}).get("threads")})
    return rows


def write_record(rows: list[dict]) -> None:
    (WDIR / "budget.json").write_text(json.dumps(rows, indent=1) + "\n")
    md = ["# Shipped weights: training budget", "",
          "Written by `scripts/install_weights.py` from each file's own metadata. Reproduce with",
          "`bash scripts/build_standard_datasets.sh` (the Bennu patch file) then",
          "`bash scripts/train_pretrained.sh` and `python scripts/install_weights.py`.",
          "The paper trains 200 epochs on ~570k patches; these are far smaller CPU budgets.", "",
          "| file | dtype | trained on | train patches | epochs (best of) | steps | patches seen | wall (h) | "
          "threads | val FPR95 % | config | sha256 |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['file']} | {r['stored_dtype']} | {r['train_body']} | {r['train_patches']} | {r['epochs_done']} "
                  f"({r['epochs_planned']}) | {r['steps']} | {r['patches_seen']} | "
                  f"{(r['wall_s'] or 0) / 3600:.2f} | {r['threads'] or 'all'} | {r['best_val_fpr95']:.2f} | {r['config_file']} | "
                  f"{r['sha256'][:16]} |")
    machines = sorted({r["machine"] for r in rows if r["machine"]})
    md += ["", "Machine: " + "; ".join(machines), "",
           "`epochs (best of)`: the epoch whose validation FPR95 was best, out of the planned epochs.",
           "`wall`: training wall time up to that epoch. `threads`: torch threads of the run; the",
           "one-thread runs ran two side by side on the 2 cores, the two-thread run alone.", ""]
    (WDIR / "BUDGET.md").write_text("\n".join(md))


def main(argv=None) -> int:
    from didymosnet.errors import UserError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", default=MODELS)
    ap.add_argument("--runs", default="/work/runs")
    ap.add_argument("--prefix", default="bennu_")
    ap.add_argument("--suffix", default="", help="run-directory suffix (e.g. _v2 for bennu_hynet_v2)")
    ap.add_argument("--body", default="bennu", help="training body recorded in the metadata")
    a = ap.parse_args(argv)
    for m in a.models:
        run = Path(a.runs) / f"{a.prefix}{m}{a.suffix}"
        if not (run / "model.pt").is_file():
            print(f"{m}: no {run / 'model.pt'}, skipped", file=sys.stderr)
            continue
        try:
            print(f"{m}: {install(run, m, a.body)}")
        except UserError as e:  # a corrupt or foreign model.pt: one line, nothing installed
            raise SystemExit(f"install_weights: {e}") from None
    write_record(budget_record())
    print(f"wrote {WDIR / 'BUDGET.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
