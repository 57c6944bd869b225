"""Geometric checks of a scene: range-map consistency across views, landmark reprojection."""

from __future__ import annotations

import itertools

import numpy as np

from . import geometry


def pair_consistency(scene, a: int, b: int, rel_tol: float = 0.005, stride: int = 1):
    """Back-project A's masked pixels with A's range, project into B; for points landing inside B's
    mask, compare B's bilinear range with the distance from B's camera.

    Returns (n_tested, n_within ``rel_tol``, n_occluded) over pixels of A subsampled by ``stride``;
    n_occluded counts points B sees something in front of (B's range < distance by more than rel_tol):
    genuine occlusions, which this metric (as specified) counts as misses.
    """
    cam_a, cam_b = scene.camera(a), scene.camera(b)
    Ra, ta = scene.pose(a)
    Rb, tb = scene.pose(b)
    da, db = scene.load_depth(a), scene.load_depth(b)
    ma, mb = scene.load_mask(a), scene.load_mask(b)
    vv, uu = np.nonzero(ma & np.isfinite(da))
    vv, uu = vv[::stride], uu[::stride]
    if len(uu) == 0:
        return 0, 0, 0
    X = geometry.backproject(cam_a, Ra, ta, np.stack([uu, vv], 1), da[vv, uu])
    uv, z, dist = geometry.project(cam_b, Rb, tb, X)
    H, W = db.shape
    ui, vi = np.rint(uv[:, 0]), np.rint(uv[:, 1])
    inside = (z > 0) & (ui >= 0) & (vi >= 0) & (ui < W) & (vi < H)
    inside[inside] = mb[vi[inside].astype(int), ui[inside].astype(int)]
    rb = geometry.sample_depth(db, uv[inside])
    rel = (rb - dist[inside]) / dist[inside]
    return int(inside.sum()), int(np.sum(np.abs(rel) <= rel_tol)), int(np.sum(rel < -rel_tol))


def scene_consistency(scene, rel_tol: float = 0.005, stride: int = 1) -> dict:
    """:func:`pair_consistency` over all ordered pairs: totals, ``fraction`` within tolerance (the
    acceptance figure), ``occluded_fraction``, and ``fraction_unoccluded`` = within / (points - occluded)."""
    tested = ok = occ = pairs = 0
    for a, b in itertools.permutations(scene.image_ids, 2):
        n, k, o = pair_consistency(scene, a, b, rel_tol, stride)
        tested += n
        ok += k
        occ += o
        pairs += n > 0
    nan = float("nan")
    return dict(
        pairs_with_overlap=pairs,
        points=tested,
        within=ok,
        occluded=occ,
        fraction=ok / tested if tested else nan,
        occluded_fraction=occ / tested if tested else nan,
        fraction_unoccluded=ok / (tested - occ) if tested > occ else nan,
        rel_tol=rel_tol,
    )


def landmark_reprojection(scene) -> dict:
    """Max and mean pixel distance between projected points3D and their stored observations."""
    ids, xyz, obs = scene.points3D
    errs = []
    for k, pid in enumerate(ids):
        for iid, x, y in obs[int(pid)]:
            R, t = scene.pose(iid)
            uv = geometry.project(scene.camera(iid), R, t, xyz[k : k + 1])[0][0]
            errs.append(np.hypot(uv[0] - x, uv[1] - y))
    e = np.array(errs)
    return dict(
        observations=len(e), max_px=float(e.max()) if len(e) else 0.0, mean_px=float(e.mean()) if len(e) else 0.0, points=len(ids)
    )
