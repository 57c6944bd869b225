"""Sanity numbers for a patch file: NCC of matching vs. random pairs, residuals, counts.

python -m didymosnet.patches.sanity bennu_sift.h5 [more.h5 ...]   # one JSON line each
"""

from __future__ import annotations

import json
import sys

import numpy as np


def ncc(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Normalised cross-correlation of patch stacks (N, h, w) → (N,) in [−1, 1]."""
    p = p.reshape(len(p), -1).astype(np.float64)
    q = q.reshape(len(q), -1).astype(np.float64)
    p = (p - p.mean(1, keepdims=True)) / (p.std(1, keepdims=True) + 1e-6)
    q = (q - q.mean(1, keepdims=True)) / (q.std(1, keepdims=True) + 1e-6)
    return (p * q).mean(1)


def pair_ncc(ds, n: int = 20000, seed: int = 0):
    """(NCC of up to ``n`` stored correspondences, NCC of ``n`` random different-track pairs)."""
    rng = np.random.default_rng(seed)
    a, b = ds.edges["a"], ds.edges["b"]
    if len(a) > n:
        sel = rng.choice(len(a), n, replace=False)
        a, b = a[sel], b[sel]
    i, j = rng.integers(0, len(ds), (2, n))
    keep = ds.track[i] != ds.track[j]
    return ncc(ds[np.sort(a)], ds[b[np.argsort(a)]]), ncc(ds[i[keep]], ds[j[keep]])


def summary(path) -> dict:
    from .storage import PatchDataset

    with PatchDataset(path) as ds:
        pos, neg = pair_ncc(ds)
        _, cnt = np.unique(ds.track, return_counts=True)
        res = ds.edges["residual"]
        st = ds.stats
        return {
            "file": str(path),
            "bodies": json.loads(ds.attrs.get("bodies", "[]")),
            "patches": len(ds),
            "tracks": int(len(cnt)),
            "mean_track_length": round(float(cnt.mean()), 2),
            "images": int(len(ds.image_R)),
            "correspondences": int(len(res)),
            "residual_px_median": round(float(np.median(res)), 3) if len(res) else None,
            "residual_px_p90": round(float(np.percentile(res, 90)), 3) if len(res) else None,
            "ncc_match_median": round(float(np.median(pos)), 3),
            "ncc_random_median": round(float(np.median(neg)), 3),
            "reasons": st.get("reasons"),
            "pairs": st.get("pairs"),
            "pairs_skipped": st.get("pairs_skipped"),
            "build_seconds": st.get("seconds"),
            "patches_per_second": st.get("patches_per_second"),
        }


def main(argv=None) -> int:
    """``python -m didymosnet.patches.sanity FILE...``: one JSON line per file; exit 2 with a
    one-line message on a missing or bad file."""
    import argparse

    from ..errors import UserError

    ap = argparse.ArgumentParser(description="NCC, residual and count summary of patch files (one JSON line each)")
    ap.add_argument("files", nargs="+", metavar="FILE.h5")
    a = ap.parse_args(argv)
    try:
        for p in a.files:
            print(json.dumps(summary(p)))
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
