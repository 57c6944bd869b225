"""Why DidymosNet±′ collapsed at the paper's lr: latent-weight sign flips per Adam step, TLU thresholds
and descriptor collapse, at two learning rates side by side.

    python benchmarks/bnn_collapse.py --data PATCHES.h5 [--model didymosnet_pmp] [--lrs 0.01,0.001]
                                      [--steps 120] [--every 20] [--batch-pairs 512]
                                      [--out benchmarks/results/bnn_collapse.json]

For each lr the same model (same seed, same batches) trains ``--steps`` Adam steps with the
paper's loss (the trainer's own step, ``Trainer``). After every step: the share of binary
weights whose sign(ŵ) flipped in that step, per binary layer and overall; every ``--every``
steps: the share of TLU thresholds τ ≥ 0 in front of binary convs (such a channel is a
constant +1), the mean |w| of the latent weights, and the validation FPR95, share of distinct
descriptors and bit balance (``train.validation.validate``). Writes JSON and prints a table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402


def trace(data: str, model: str, lr: float, steps: int, every: int, seed: int, threads: int, batch_pairs: int = 512) -> dict:
    import torch

    from didymosnet.nn import BinaryConv2d
    from didymosnet.train.config import resolve_config
    from didymosnet.train.losses import total_loss
    from didymosnet.train.trainer import Trainer

    conf = resolve_config(
        {
            "model": model,
            "data": {"train": data, "val_pairs": 2000},
            "train": {
                "epochs": 1,
                "lr": lr,
                "seed": seed,
                "threads": threads,
                "compile": False,
                "max_steps_per_epoch": steps,
                "batch_pairs": batch_pairs,
            },
        }
    )
    tr = Trainer(conf, Path("/nonexistent-run-dir"), progress=False)
    m = tr.model
    bconvs = [(n, mod) for n, mod in m.named_modules() if isinstance(mod, BinaryConv2d)]
    convs = [b[0] for b in m.blocks] + [m.head]
    tlus = [b[2] for i, b in enumerate(m.blocks) if isinstance(convs[i + 1], BinaryConv2d)]

    def signs():
        with torch.no_grad():
            return [torch.sign(mod.standardized_weight()) for _, mod in bconvs]

    def snapshot(step):
        v = tr.validate()
        with torch.no_grad():
            tau_pos = float(torch.cat([t.tau.flatten() for t in tlus]).ge(0).float().mean()) if tlus else 0.0
            w_abs = float(np.mean([mod.weight.abs().mean().item() for _, mod in bconvs]))
        return {
            "step": step,
            "val_fpr95": v["fpr95"],
            "distinct": v["distinct"],
            "bit_balance": v["bit_balance"],
            "collapsed": v["collapsed"],
            "tau_ge0": tau_pos,
            "latent_abs_mean": w_abs,
        }

    lc, P = conf["loss"], conf["train"]["batch_pairs"]
    m.train()
    m.set_epoch(0, 1)
    torch.manual_seed(seed)
    flips, snaps = [], [snapshot(0)]
    prev = signs()
    t0 = time.perf_counter()
    for k, (ia, ib) in enumerate(tr.sampler.batches(0)):
        if k >= steps:
            break
        m.train()
        desc, raw = m.forward_with_raw(tr._batch(ia, ib))
        out = total_loss(
            desc[:P],
            desc[P:],
            raw[:P],
            raw[P:],
            binary=m.binary_descriptor,
            gamma=lc["gamma"],
            margin=lc["margin"],
            alpha=lc["alpha"],
            sos_k=lc["sos_k"],
        )
        tr.opt.zero_grad(set_to_none=True)
        out["loss"].backward()
        tr.opt.step()  # constant lr: the schedule is not what is measured here
        cur = signs()
        per = [float((a != b).float().mean()) for a, b in zip(prev, cur)]
        tot = float(sum(int((a != b).sum()) for a, b in zip(prev, cur)) / sum(a.numel() for a in cur))
        flips.append({"step": k + 1, "flip_share": tot, "per_layer": per, "loss": float(out["loss"].detach())})
        prev = cur
        if (k + 1) % every == 0:
            snaps.append(snapshot(k + 1))
    return {
        "model": model,
        "lr": lr,
        "steps": len(flips),
        "wall_s": round(time.perf_counter() - t0, 1),
        "layers": [n for n, _ in bconvs],
        "flips": flips,
        "snapshots": snaps,
    }


def main(argv=None) -> int:
    from didymosnet.errors import UserError
    from didymosnet.machine import machine_description

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="patch .h5 (didymosnet make-patches)")
    ap.add_argument("--model", default="didymosnet_pmp")
    ap.add_argument("--lrs", default="0.01,0.001")
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch-pairs", type=int, default=512, help="pairs per batch (the paper: 512)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "bnn_collapse.json")
    a = ap.parse_args(argv)
    if a.steps < 1 or a.every < 1:
        raise SystemExit("bnn_collapse: --steps and --every must be ≥ 1")
    try:
        lrs = [float(x) for x in a.lrs.split(",") if x]
        runs = [trace(a.data, a.model, lr, a.steps, a.every, a.seed, a.threads, a.batch_pairs) for lr in lrs]
    except (UserError, ValueError) as e:
        raise SystemExit(f"bnn_collapse: {e}") from None
    print("| lr | step | flips/step (mean of last 20) | τ ≥ 0 | mean |w| | distinct | bit balance | val FPR95 |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in runs:
        for s in r["snapshots"]:
            win = [f["flip_share"] for f in r["flips"] if s["step"] - 20 < f["step"] <= s["step"]]
            fl = f"{100 * np.mean(win):.2f} %" if win else "—"
            print(
                f"| {r['lr']:g} | {s['step']} | {fl} | {100 * s['tau_ge0']:.1f} % | {s['latent_abs_mean']:.4f} | "
                f"{s['distinct']:.3f} | {s['bit_balance']:.3f} | {s['val_fpr95']:.1f} |"
            )
    write_json(
        a.out,
        {
            "runs": runs,
            "machine": machine_description(),
            "data": a.data,
            "command": "python benchmarks/bnn_collapse.py " + " ".join(argv or sys.argv[1:]),
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
