"""Patch mosaics like the paper's Figure 2: one row per track, its patches side by side."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def track_mosaic(ds, n_tracks: int = 8, per_track: int = 8, seed: int = 0, pad: int = 2, zoom: int = 2) -> np.ndarray:
    """H×W uint8 mosaic of ``n_tracks`` random tracks (rows) × up to ``per_track`` patches.

    ``ds``: a :class:`~didymosnet.patches.storage.PatchDataset`. Tracks with the most
    patches are preferred (random among those with ≥ ``per_track``, else the longest).
    Gaps between patches are white; ``zoom`` enlarges by pixel repetition.
    """
    rng = np.random.default_rng(seed)
    tids, counts = np.unique(ds.track, return_counts=True)
    full = tids[counts >= per_track]
    if len(full) >= n_tracks:
        pick = rng.choice(full, n_tracks, replace=False)
    else:
        pick = tids[np.argsort(-counts, kind="stable")[:n_tracks]]
    s = ds.patches.shape[1]
    H = len(pick) * (s + pad) + pad
    W = per_track * (s + pad) + pad
    out = np.full((H, W), 255, np.uint8)
    for r, t in enumerate(pick):
        rows = np.flatnonzero(ds.track == t)
        rows = np.sort(rng.permutation(rows)[:per_track])
        patches = ds[rows]
        for c, p in enumerate(patches):
            y, x = pad + r * (s + pad), pad + c * (s + pad)
            out[y : y + s, x : x + s] = p
    if zoom > 1:
        out = np.repeat(np.repeat(out, zoom, 0), zoom, 1)
    return out


def save_mosaic(ds, path, **kw) -> Path:
    """Write :func:`track_mosaic` as a PNG; returns the path."""
    import cv2

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), track_mosaic(ds, **kw), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return path


if __name__ == "__main__":  # pragma: no cover
    import argparse

    from ..errors import UserError
    from .storage import PatchDataset

    ap = argparse.ArgumentParser(description="write a track mosaic PNG of a patch file")
    ap.add_argument("file")
    ap.add_argument("out")
    ap.add_argument("--tracks", type=int, default=8)
    ap.add_argument("--per-track", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    try:
        with PatchDataset(a.file) as ds:
            print(save_mosaic(ds, a.out, n_tracks=a.tracks, per_track=a.per_track, seed=a.seed))
    except UserError as e:
        raise SystemExit(f"error: {e}") from None
