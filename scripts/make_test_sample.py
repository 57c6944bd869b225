"""Cut a small held-out patch file (whole tracks) out of a standard dataset, for tests and docs.

    python scripts/make_test_sample.py /work/data/didymosnet/eros_sift.h5 \
        tests/data/eros_sample.h5 --patches 2000 --seed 0

Keeps a random set of whole tracks holding at most ``--patches`` patches, every image row,
and the correspondences (edges) between kept patches (re-indexed). Attributes are copied,
with ``subset_of`` added; the patches are gzip-compressed. The result is a regular patch file
(:class:`didymosnet.patches.storage.PatchDataset`, ``didymosnet eval patches``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np

PATCH_FIELDS = ("track", "image_index", "scene", "image_id", "xy", "scale", "angle", "gsd")


def subset(src: Path, dst: Path, max_patches: int, seed: int) -> int:
    with h5py.File(src, "r") as f:
        if not f.attrs.get("complete", False):
            raise SystemExit(f"{src} is not a complete patch file")
        track = f["track"][:]
        uniq, counts = np.unique(track, return_counts=True)
        perm = np.random.default_rng(seed).permutation(len(uniq))
        keep_t = uniq[perm][np.cumsum(counts[perm]) <= max_patches]
        rows = np.flatnonzero(np.isin(track, keep_t))
        new_index = np.full(len(track), -1, np.int64)
        new_index[rows] = np.arange(len(rows))
        a, b = f["edges/a"][:], f["edges/b"][:]
        ek = (new_index[a] >= 0) & (new_index[b] >= 0)
        tmp = dst.with_name(dst.name + ".tmp")
        dst.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(tmp, "w") as g:
            g.create_dataset(
                "patches",
                data=f["patches"][:][rows],
                compression="gzip",
                compression_opts=9,
                chunks=(min(512, max(1, len(rows))), 32, 32),
            )
            for k in PATCH_FIELDS:
                g.create_dataset(k, data=f[k][:][rows])
            gi = g.create_group("images")
            for k in f["images"]:
                gi.create_dataset(k, data=f["images"][k][:])
            ge = g.create_group("edges")
            ge.create_dataset("a", data=new_index[a[ek]])
            ge.create_dataset("b", data=new_index[b[ek]])
            for k in ("residual", "perspective"):
                ge.create_dataset(k, data=f["edges"][k][:][ek])
            for k, v in f.attrs.items():
                g.attrs[k] = v
            g.attrs["n_patches"] = len(rows)
            g.attrs["n_edges"] = int(ek.sum())
            g.attrs["subset_of"] = json.dumps(
                {"file": src.name, "max_patches": max_patches, "seed": seed, "tracks": int(len(keep_t))}
            )
        tmp.replace(dst)
    return len(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--patches", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    n = subset(Path(a.src), Path(a.dst), a.patches, a.seed)
    print(f"{a.dst}: {n} patches, {Path(a.dst).stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
