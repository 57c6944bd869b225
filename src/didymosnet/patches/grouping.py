"""Grouping pairwise correspondences into tracks and the per-track scale check.

A track is one surface point seen in ≥ 2 images: the connected components of the
graph whose nodes are keypoints (all images of a scene) and whose edges are the kept
pairwise correspondences (union–find). A component holding two keypoints of the same
image at different locations is inconsistent (chained 3 px tolerances drifted onto
another keypoint) and is dropped whole; copies at the same location (SIFT's extra
orientations) are reduced to the best-connected one.

Scale check (paper, "Dataset Generation"): one patch per track is drawn at random as the
reference r; the ground-truth relative scale of patch i is GSD_r / GSD_i and patches whose
SIFT scale ratio η_i/η_r differs from it by more than 25 % are rejected.
"""

from __future__ import annotations

import numpy as np


def union_find(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Component label (the root node id) of each of ``n`` nodes for edges (a[k], b[k])."""
    parent = np.arange(n, dtype=np.int64)

    def find(x):
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    for u, v in zip(np.asarray(a, np.int64).tolist(), np.asarray(b, np.int64).tolist()):
        ru, rv = find(u), find(v)
        if ru != rv:
            if ru < rv:
                parent[rv] = ru
            else:
                parent[ru] = rv
    # full compression, vectorised
    while True:
        nxt = parent[parent]
        if np.array_equal(nxt, parent):
            return parent
        parent = nxt


def build_tracks(node_image: np.ndarray, a: np.ndarray, b: np.ndarray, node_xy: np.ndarray | None = None, same_px: float = 0.01):
    """Tracks from correspondence edges between keypoint nodes.

    Args:
        node_image: (n,) image index of every keypoint node.
        a, b: (E,) node ids of the kept correspondences.
        node_xy: optional (n, 2) keypoint positions. When a component holds several
            keypoints of one image that sit at the same location (within ``same_px``:
            SIFT's extra orientations), the one with most correspondences is kept instead
            of dropping the track.

    Returns:
        (nodes (K,) node ids in tracks, track (K,) track id 0..T-1, stats dict with
        ``tracks``, ``conflict_tracks``, ``conflict_patches`` (dropped), ``duplicates``
        (same-location copies removed)).
    """
    n = len(node_image)
    stats = dict(tracks=0, conflict_tracks=0, conflict_patches=0, duplicates=0)
    if len(a) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), stats
    lab = union_find(n, a, b)
    deg = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    nodes = np.flatnonzero(deg > 0)
    _, tid = np.unique(lab[nodes], return_inverse=True)
    # group members by (track, image)
    key = tid.astype(np.int64) * (int(node_image.max()) + 1) + node_image[nodes]
    order = np.lexsort((-deg[nodes], key))  # by group, highest degree first
    k_sorted = key[order]
    start = np.r_[True, k_sorted[1:] != k_sorted[:-1]]
    gid = np.cumsum(start) - 1
    gsize = np.bincount(gid)
    multi = gsize[gid] > 1
    drop = np.zeros(len(nodes), bool)
    if multi.any():
        same = np.zeros(len(gsize), bool)
        if node_xy is not None:
            xy = np.asarray(node_xy, np.float64)[nodes[order]]
            spread = np.zeros(len(gsize))
            for c in range(2):
                hi = np.full(len(gsize), -np.inf)
                lo = np.full(len(gsize), np.inf)
                np.maximum.at(hi, gid, xy[:, c])
                np.minimum.at(lo, gid, xy[:, c])
                spread = np.maximum(spread, hi - lo)
            same = spread <= same_px
        dup = multi & same[gid] & ~start  # same-location copies: keep the first (max degree)
        stats["duplicates"] = int(dup.sum())
        drop[order[dup]] = True
        bad_groups = (gsize > 1) & ~same
        bad_t = np.unique(tid[order[bad_groups[gid]]])
        bad = np.isin(tid, bad_t)
        stats["conflict_tracks"] = int(len(bad_t))
        stats["conflict_patches"] = int((bad & ~drop).sum())
        drop |= bad
    nodes, tid = nodes[~drop], tid[~drop]
    # a track needs >= 2 images
    _, tid, cnt = np.unique(tid, return_inverse=True, return_counts=True)
    ok = cnt[tid] >= 2
    nodes, tid = nodes[ok], tid[ok]
    _, tid = np.unique(tid, return_inverse=True)
    stats["tracks"] = int(tid.max() + 1) if len(tid) else 0
    return nodes, tid.astype(np.int64), stats


def scale_check_tracks(
    track: np.ndarray, scale: np.ndarray, gsd: np.ndarray, tol: float = 0.25, rng: np.random.Generator | None = None
):
    """Reject patches whose scale disagrees with a random reference patch of their track.

    ``track`` (K,) ids, ``scale`` (K,) η, ``gsd`` (K,). Returns (keep mask (K,), reference
    index per track). Tracks left with < 2 patches are dropped entirely by the mask.
    """
    rng = rng or np.random.default_rng(0)
    K = len(track)
    if K == 0:
        return np.zeros(0, bool), np.zeros(0, np.int64)
    order = np.argsort(track, kind="stable")
    t_sorted = track[order]
    starts = np.flatnonzero(np.r_[True, t_sorted[1:] != t_sorted[:-1]])
    counts = np.diff(np.r_[starts, K])
    ref = order[starts + (rng.random(len(starts)) * counts).astype(np.int64)]
    ref_of = np.empty(K, np.int64)
    ref_of[order] = np.repeat(ref, counts)
    gt = gsd[ref_of] / gsd  # expected eta_i / eta_ref
    est = scale / scale[ref_of]
    keep = np.abs(est / gt - 1.0) <= tol
    # tracks with fewer than two survivors are dropped
    n_keep = np.bincount(track[keep], minlength=int(track.max()) + 1)
    keep &= n_keep[track] >= 2
    return keep, ref
