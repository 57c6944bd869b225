"""Patch-file reading speed for training: batches/s of 1024 patches (512 matching pairs).

    python benchmarks/patch_io.py                       # synthetic 200k-patch file in /tmp
    python benchmarks/patch_io.py --file bennu_sift.h5  # and a real dataset

Measures: building the pair index (PairSampler), loading all patches into RAM, then
batches/s for (a) in-RAM gather of uint8 patches, (b) the same plus conversion to
normalised float32 (what a training step consumes), (c) reading each batch from the HDF5
file without loading it (in_memory=False). Writes benchmarks/results/patch_io.json. A CPU
training step of the paper's network consumes roughly 600–2000 patches/s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from didymosnet.patches.storage import FORMAT, FORMAT_VERSION, PairSampler, PatchDataset, PatchWriter  # noqa: E402


def synthetic_file(path: Path, n: int, seed: int = 0) -> None:
    """A file with the real layout: random patches, tracks of 2–6 patches, random poses."""
    import h5py

    rng = np.random.default_rng(seed)
    sizes = rng.integers(2, 7, n // 2)
    sizes = sizes[np.cumsum(sizes) <= n]
    track = np.repeat(np.arange(len(sizes)), sizes)
    m = len(track)
    n_img = 200
    ang = rng.normal(size=(n_img, 3)) * 0.3
    R = np.stack([_rotvec(a) for a in ang])
    with h5py.File(path, "w") as f:
        w = PatchWriter(f, create=True)
        w.add_images(0, np.arange(n_img), R, np.zeros((n_img, 3)), [f"{i}.png" for i in range(n_img)])
        for i0 in range(0, m, 50000):
            sl = slice(i0, min(m, i0 + 50000))
            k = sl.stop - sl.start
            w.add_patches(
                rng.integers(0, 256, (k, 32, 32), dtype=np.uint8),
                track=track[sl],
                image_index=rng.integers(0, n_img, k),
                scene=np.zeros(k),
                image_id=np.zeros(k),
                xy=np.zeros((k, 2)),
                scale=np.ones(k),
                angle=np.zeros(k),
                gsd=np.ones(k),
            )
        w.add_edges(a=np.zeros(0), b=np.zeros(0), residual=np.zeros(0), perspective=np.zeros(0))
        f.attrs.update(format=FORMAT, version=FORMAT_VERSION, complete=True, config="{}", stats="{}")


def _rotvec(v):
    th = np.linalg.norm(v)
    k = v / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def _rate(fn, seconds=3.0):
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def measure(path: Path, batch_pairs: int, label: str) -> dict:
    res = {"file": label, "file_mb": round(os.path.getsize(path) / 2**20, 1), "batch_patches": 2 * batch_pairs}
    t = time.perf_counter()
    ds = PatchDataset(path)
    res["load_seconds"] = round(time.perf_counter() - t, 3)
    res["patches"] = len(ds)
    t = time.perf_counter()
    smp = PairSampler(ds, batch_pairs=batch_pairs, seed=0)
    res["sampler_index_seconds"] = round(time.perf_counter() - t, 3)
    res["tracks_with_pairs"] = int(len(smp.tracks))
    it = [iter(smp)]

    def next_ids():
        try:
            return next(it[0])
        except StopIteration:
            it[0] = iter(smp)
            return next(it[0])

    res["ram_uint8_batches_per_s"] = round(_rate(lambda: smp.get(*next_ids())), 1)

    def as_float():
        x = smp.get(*next_ids()).astype(np.float32)
        x -= x.mean(axis=(1, 2), keepdims=True)
        x /= x.std(axis=(1, 2), keepdims=True) + 1e-6
        return x

    res["ram_float32_normalised_batches_per_s"] = round(_rate(as_float), 1)
    ds.close()
    disk = PatchDataset(path, in_memory=False)
    smp_d = PairSampler(disk, batch_pairs=batch_pairs, seed=0)
    itd = [iter(smp_d)]

    def next_disk():
        try:
            return next(itd[0])
        except StopIteration:
            itd[0] = iter(smp_d)
            return next(itd[0])

    res["disk_uint8_batches_per_s"] = round(_rate(lambda: smp_d.get(*next_disk())), 2)
    disk.close()
    for k in list(res):
        if k.endswith("batches_per_s"):
            res[k.replace("batches_per_s", "patches_per_s")] = round(res[k] * res["batch_patches"])
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", type=Path, action="append", default=[], help="also measure this patch file")
    ap.add_argument("--patches", type=int, default=200_000, help="size of the synthetic file")
    ap.add_argument("--batch-pairs", type=int, default=512)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "patch_io.json")
    args = ap.parse_args(argv)
    out = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus",
        "python": platform.python_version(),
        "command": "python benchmarks/patch_io.py " + " ".join(f"--file {f}" for f in args.file),
        "training_step_consumes_patches_per_s": "600-2000 (CPU)",
        "results": [],
    }
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "synthetic.h5"
        synthetic_file(path, args.patches)
        out["results"].append(measure(path, args.batch_pairs, f"synthetic ({args.patches} patches)"))
    for f in args.file:
        out["results"].append(measure(f, args.batch_pairs, str(f)))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
