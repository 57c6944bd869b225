"""Copy trained runs' best weights into the package and write their budget record.

    python scripts/install_weights.py [--runs /work/runs] [--prefix bennu_] [--suffix _v2] [MODEL...]
    python scripts/install_weights.py --run /work/runs/bennu_fast_pm_warm_distill didymosnet_pm
    python scripts/install_weights.py --run RUN didymosnet_pmp --epoch 7 --name didymosnet_pmp_universal_v2 ...
    python scripts/install_weights.py --run /work/runs/s15_v4_lwf100 didymosnet --name didymosnet_universal \
        --body all --config-file configs/real/universal_didymosnet_v4_lwf100.yaml

For each model, ``RUNS/<prefix><model><suffix>/model.pt`` (the best-validation weights that
``didymosnet train`` writes) is re-saved as ``src/didymosnet/weights/<model>.pt`` with
``train_body`` and the config file added to its metadata (``--name``: another file name, for a
second set of weights of the same model, e.g. ``didymosnet_universal``; ``pretrained:NAME`` finds
it), and the training budget of every shipped file is (re)written to ``src/didymosnet/weights/BUDGET.md`` and ``budget.json``.
A file over 5 MB (MiB) in float32 (HyNet) is stored in float16; one still over is refused.
A run whose best epoch was flagged collapsed in its metrics (``collapsed``: too few distinct
validation descriptors, ``train.validation.descriptor_health``) is refused: it is never shipped.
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
UNSHIPPED = "## Runs not shipped"  # BUDGET.md keeps this section (and what follows) when rewritten


def _check_not_collapsed(run: Path, meta: dict) -> None:
    """SystemExit if the run's metrics flag the epoch of model.pt (or every epoch) as collapsed."""
    jl = run / "metrics.jsonl"
    if not jl.is_file():
        return
    rows = [json.loads(x) for x in jl.read_text().splitlines() if x.strip()]
    best = [r for r in rows if r.get("epoch") == meta.get("epochs_done")]
    if any(r.get("collapsed") for r in best) or (rows and all(r.get("collapsed") for r in rows)):
        raise SystemExit(f"install_weights: {run}: the run collapsed (too few distinct descriptors); not shipped")


def install(
    run: Path, model: str, body: str, config_file: str | None = None, name: str | None = None, epoch: int | None = None
) -> Path:
    """``epoch``: ship ``epoch_NNN.pt`` (a run with ``train.keep_epochs``, selected on another validation set)
    instead of ``model.pt``; its own validation FPR95 is recorded, not the run's best so far."""
    from didymosnet.models.zoo import build_model, load_weights, save_weights
    from didymosnet.train.trainer import EPOCH_FILE

    net = build_model(model)
    meta = load_weights(net, run / ("model.pt" if epoch is None else EPOCH_FILE.format(epoch)))
    _check_not_collapsed(run, meta)
    if epoch is not None:
        meta["best_val_fpr95"] = json.loads(meta["epoch_val"])["val_fpr95"]
        meta["selected_epoch"] = epoch
    meta.update(train_body=body, run_dir=str(run), config_file=config_file or f"configs/pretrained/{run.name}.yaml")
    out = save_weights(net.eval(), WDIR / f"{name or model}.pt", meta=meta)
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
        rows.append(
            {
                "file": p.name,
                "model": blob["model"],
                "bytes": p.stat().st_size,
                "sha256": hashlib.sha256(p.read_bytes()).hexdigest(),
                "train_body": m.get("train_body"),
                "train_file": m.get("train_file"),
                "train_patches": m.get("train_patches"),
                "epochs_done": m.get("epochs_done"),
                "epochs_planned": m.get("epochs"),
                "steps": m.get("steps"),
                "patches_seen": int(m.get("steps", 0)) * 2 * int(m.get("batch_pairs", 0)),
                "wall_s": m.get("wall_s"),
                "best_val_fpr95": m.get("best_val_fpr95"),
                "machine": m.get("machine"),
                "config_file": m.get("config_file"),
                "stored_dtype": m.get("stored_dtype", "float32"),
                "threads": json.loads(m.get("config") or "{}").get("train", {}).get("threads"),
                "init": _recipe(json.loads(m.get("config") or "{}")),
            }
        )
    return rows


def _recipe(conf: dict) -> str:
    """'scratch' or the warm start / distillation of a run's config, for the budget table."""
    init = (conf.get("init") or {}).get("weights")
    head = (conf.get("init") or {}).get("head", "fresh")
    dist = (conf.get("distill") or {}).get("weight") or 0
    parts = [f"warm from {init}" + (" (SimHash head)" if head == "simhash" else "") if init else "scratch"]
    if dist:
        parts.append(f"distill ×{dist:g} from {(conf.get('distill') or {}).get('weights')}")
    return ", ".join(parts)


def write_record(rows: list[dict]) -> None:
    (WDIR / "budget.json").write_text(json.dumps(rows, indent=1) + "\n")
    md = [
        "# Shipped weights: training budget",
        "",
        "Written by `scripts/install_weights.py` from each file's own metadata. Reproduce with",
        "`bash scripts/build_standard_datasets.sh` (the Bennu patch file) then",
        "`bash scripts/train_pretrained.sh` and `python scripts/install_weights.py`.",
        "The paper trains 200 epochs on ~570k patches; these are far smaller CPU budgets.",
        "",
        "| file | dtype | trained on | train patches | epochs (best of) | steps | patches seen | wall (h) | "
        "threads | val FPR95 % | init | config | sha256 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['file']} | {r['stored_dtype']} | {r['train_body']} | {r['train_patches']} | {r['epochs_done']} "
            f"({r['epochs_planned']}) | {r['steps']} | {r['patches_seen']} | "
            f"{(r['wall_s'] or 0) / 3600:.2f} | {r['threads'] or 'all'} | {r['best_val_fpr95']:.2f} | "
            f"{r['init']} | {r['config_file']} | "
            f"{r['sha256'][:16]} |"
        )
    machines = sorted({r["machine"] for r in rows if r["machine"]})
    md += [
        "",
        "Machine: " + "; ".join(machines),
        "",
        "`epochs (best of)`: the epoch whose validation FPR95 was best, out of the planned epochs.",
        "`wall`: training wall time up to that epoch. `threads`: torch threads of the run; the",
        "one-thread runs ran two side by side on the 2 cores, the two-thread run alone.",
        "`init`: a warm-started net also carries the budget of the net it started from (its row above);",
        "its `steps` and `patches seen` are its own, after the warm start.",
        "",
    ]
    old = (WDIR / "BUDGET.md").read_text() if (WDIR / "BUDGET.md").is_file() else ""
    keep = old[old.index(UNSHIPPED) :] if UNSHIPPED in old else ""  # the hand-kept record of other runs
    (WDIR / "BUDGET.md").write_text("\n".join(md) + ("\n" + keep if keep else ""))


def main(argv=None) -> int:
    from didymosnet.errors import UserError
    from didymosnet.train.trainer import EPOCH_FILE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", default=MODELS)
    ap.add_argument("--runs", default="/work/runs")
    ap.add_argument("--prefix", default="bennu_")
    ap.add_argument("--suffix", default="", help="run-directory suffix (e.g. _v2 for bennu_hynet_v2)")
    ap.add_argument("--body", default="bennu", help="training body recorded in the metadata")
    ap.add_argument("--run", type=Path, help="one run directory (then name exactly one MODEL)")
    ap.add_argument("--config-file", help="config recorded in the metadata (default configs/pretrained/<run>.yaml)")
    ap.add_argument("--name", help="file name stem in the package (default: MODEL; needs --run)")
    ap.add_argument("--epoch", type=int, help="ship the run's epoch_NNN.pt instead of model.pt (needs --run)")
    a = ap.parse_args(argv)
    if a.run is not None and len(a.models) != 1:
        raise SystemExit("install_weights: --run needs exactly one MODEL")
    if a.name is not None and (a.run is None or not a.name.isidentifier() or not a.name.startswith(a.models[0] + "_")):
        raise SystemExit("install_weights: --name needs --run and must be MODEL_<suffix> (e.g. didymosnet_universal)")
    if a.epoch is not None and a.run is None:
        raise SystemExit("install_weights: --epoch needs --run")
    for m in a.models:
        run = a.run or Path(a.runs) / f"{a.prefix}{m}{a.suffix}"
        src = run / ("model.pt" if a.epoch is None else EPOCH_FILE.format(a.epoch))
        if not src.is_file():
            print(f"{m}: no {src}, skipped", file=sys.stderr)
            continue
        try:
            print(f"{m}: {install(run, m, a.body, a.config_file, a.name, a.epoch)}")
        except UserError as e:  # a corrupt or foreign model.pt: one line, nothing installed
            raise SystemExit(f"install_weights: {e}") from None
    write_record(budget_record())
    print(f"wrote {WDIR / 'BUDGET.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
