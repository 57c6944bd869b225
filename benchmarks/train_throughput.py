"""Training-step throughput (patches/s) of the zoo models on this machine, side by side.

One training step = forward + loss (hybrid triplet + SOS + L2) + backward + Adam on a
batch of 1024 patches (512 pairs), as in the paper. Variants, interleaved in one process:

* ``eager``        fp32, channels_last
* ``bf16``         binary convs in bfloat16 (±1 operands exact; AMX/AVX-512-BF16)
* ``compile+bf16`` the same under ``torch.compile`` (inductor, fused elementwise ops)

    python benchmarks/train_throughput.py [--models didymosnet,didymosnet_pmp] [--repeats 5]
        [--threads 2] [--json benchmarks/results/train_throughput.json]

Each figure is the median over ``--repeats`` steps after warm-up (compile time reported apart).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import torch

from didymosnet.models import build_model
from didymosnet.nn.binary import set_binary_compute_dtype
from didymosnet.train.losses import total_loss
from didymosnet.machine import machine_description

VARIANTS = {"eager": (False, False), "bf16": (False, True), "compile+bf16": (True, True)}


def make_step(name: str, compiled: bool, bf16: bool, batch: int):
    torch.manual_seed(0)
    m = build_model(name).train().to(memory_format=torch.channels_last)
    if bf16:
        set_binary_compute_dtype(m, torch.bfloat16)
    opt = torch.optim.Adam(m.parameters(), 0.01)
    fwd = torch.compile(m.forward_with_raw) if compiled else m.forward_with_raw
    P = batch // 2

    def step(x):
        d, r = fwd(x)
        o = total_loss(d[:P], d[P:], r[:P], r[P:], binary=m.binary_descriptor)
        opt.zero_grad(set_to_none=True)
        o["loss"].backward()
        opt.step()

    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="hynet,didymosnet,didymosnet_pm,didymosnet_pmp")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--json", default="benchmarks/results/train_throughput.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    x = torch.rand(args.batch, 1, 32, 32).contiguous(memory_format=torch.channels_last)
    steps, warm = {}, {}
    for name in args.models.split(","):
        for v in args.variants.split(","):
            s = make_step(name, *VARIANTS[v], args.batch)
            t0 = time.perf_counter()
            s(x)
            s(x)
            warm[(name, v)] = time.perf_counter() - t0
            steps[(name, v)] = s
    times = {k: [] for k in steps}
    for _ in range(args.repeats):  # interleaved
        for k, s in steps.items():
            t0 = time.perf_counter()
            s(x)
            times[k].append(time.perf_counter() - t0)
    results = []
    for (name, v), ts in times.items():
        med = statistics.median(ts)
        results.append(
            {
                "model": name,
                "variant": v,
                "threads": args.threads,
                "batch": args.batch,
                "patches_per_s": round(args.batch / med, 1),
                "step_s_median": round(med, 4),
                "warmup_s": round(warm[(name, v)], 1),
            }
        )
        print(f"{name:16s} {v:13s} {args.batch / med:8.0f} patches/s  (warm-up {warm[(name, v)]:.0f} s)")
    out = {"results": results, "machine": machine_description(), "load_avg_1min": os.getloadavg()[0], "torch": torch.__version__}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
