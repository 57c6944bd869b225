"""Ground-truth keypoint correspondences between two posed images (paper, "Dataset Generation").

Each keypoint of image A is back-projected through A's range map, projected into B with
both poses and classified by the first test it fails, in this order:

``no_depth``       A's range at the keypoint is NaN (sky, or a neighbour pixel misses) or
                   the keypoint is outside A's own mask (unlit / invalid);
``outside_image``  behind B's camera or outside B's frame;
``outside_mask``   B's mask is false (or B's range is NaN) at the projection;
``occluded``       B's range at the projection disagrees with the distance to the point
                   by more than ``occlusion_tol`` (relative): another surface is in front;
``not_found``      no keypoint of B within ``max_px`` (3 px) of the projection;
``not_bijective``  the nearest B keypoint, projected back into A, is not nearest to this
                   keypoint (Ebel et al. 2019; one-to-one matches only). SIFT returns
                   one keypoint per dominant orientation at the same location; such ties
                   are broken by the orientation closest to the ground-truth one
                   (:func:`predicted_angle`), so that matched patches are cut with
                   consistent orientations, and the other copies end up here;
``scale_mismatch`` the SIFT scale ratio η_B/η_A differs by more than ``scale_tol`` (25 %)
                   from the ground-truth ratio GSD_A/GSD_B (Brown et al. 2010);
``orientation_mismatch`` (only with ``angle_tol``, degrees) B's detected orientation differs
                   by more than ``angle_tol`` from A's orientation carried into B by the
                   ground truth (:func:`predicted_angle`). Not in the paper, which checks
                   scale only; see docs/patches.md ("Orientation check") for why our
                   standard datasets use it;
``kept``           a valid correspondence.

Ground sample distance: GSD = range / f (scene units per pixel, f = √(fx·fy)), the
footprint of one pixel perpendicular to the ray; we do not fold in the local incidence
(foreshortening is anisotropic, and SIFT's isotropic scale cannot follow it either).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..features.detect import Keypoints
from ..scenes.views import View, visible

REASONS = (
    "no_depth",
    "outside_image",
    "outside_mask",
    "occluded",
    "not_found",
    "not_bijective",
    "scale_mismatch",
    "orientation_mismatch",
    "kept",
)


@dataclass
class ImageKeypoints:
    """Keypoints of one image with their ground-truth geometry.

    ``kp``: :class:`Keypoints`; ``rng`` (N,) range along the ray (scene units, NaN = none);
    ``X`` (N, 3) body-frame points (NaN where invalid); ``valid`` (N,) bool (finite range and
    inside the own mask); ``gsd`` (N,) ground sample distance, scene units / pixel.
    """

    kp: Keypoints
    rng: np.ndarray
    X: np.ndarray
    valid: np.ndarray
    gsd: np.ndarray


def focal(cam) -> float:
    """Geometric-mean focal length √(fx·fy), pixels."""
    return float(np.sqrt(cam.fx * cam.fy))


def image_keypoints(kp: Keypoints, view: View) -> ImageKeypoints:
    """Attach range, body-frame point, validity and GSD to the keypoints of one view."""
    from ..scenes.geometry import backproject, sample_depth

    rng = sample_depth(view.depth, kp.xy) if len(kp) else np.zeros(0)
    valid = np.isfinite(rng)
    if len(kp):
        H, W = view.mask.shape
        c = np.clip(np.rint(kp.xy[:, 0]).astype(np.int64), 0, W - 1)
        r = np.clip(np.rint(kp.xy[:, 1]).astype(np.int64), 0, H - 1)
        valid &= view.mask[r, c]
    X = backproject(view.cam, view.R, view.t, kp.xy, rng) if len(kp) else np.zeros((0, 3))
    X[~valid] = np.nan
    gsd = rng / focal(view.cam)
    return ImageKeypoints(kp, rng, X, valid, gsd)


def predicted_angle(a: ImageKeypoints, va: View, vb: View, uv_ab: np.ndarray, step_px: float = 2.0) -> np.ndarray:
    """Ground-truth orientation (radians, math convention) of A's keypoints seen in B.

    A point ``step_px`` along each keypoint's direction is back-projected through A's range
    map and projected into B; the direction from ``uv_ab`` (the keypoint's projection) to it
    is the keypoint direction in B. NaN where undefined.
    """
    from ..scenes.geometry import backproject, project, sample_depth

    n = len(a.kp)
    if n == 0:
        return np.zeros(0)
    ang = a.kp.angle.astype(np.float64)
    xy2 = a.kp.xy + step_px * np.stack([np.cos(ang), -np.sin(ang)], 1)
    X2 = backproject(va.cam, va.R, va.t, xy2, sample_depth(va.depth, xy2))
    uv2 = project(vb.cam, vb.R, vb.t, np.nan_to_num(X2))[0]
    d = uv2 - uv_ab
    out = np.arctan2(-d[:, 1], d[:, 0])
    out[~np.all(np.isfinite(X2), 1)] = np.nan
    return out


def _nearest(
    tree: cKDTree, angles: np.ndarray, uv: np.ndarray, pred: np.ndarray, max_px: float, k: int = 4, tie_px: float = 1e-3
):
    """Nearest keypoint within ``max_px`` of each ``uv``; among keypoints at the same
    location (SIFT's extra orientations, within ``tie_px`` of the nearest) the one whose
    angle is closest to ``pred`` wins. Returns index (−1 = none)."""
    if len(uv) == 0:
        return np.zeros(0, np.int64)
    k = min(k, tree.n)
    d, j = tree.query(uv, k=k, distance_upper_bound=max_px)
    d, j = d.reshape(len(uv), k), j.reshape(len(uv), k)
    best = np.where(np.isfinite(d[:, 0]), j[:, 0], -1)
    if k > 1:
        tie = np.isfinite(d) & (d <= d[:, :1] + tie_px)
        rows = np.flatnonzero(tie[:, 1:].any(1) & np.isfinite(pred))
        if len(rows):
            jj = np.where(tie[rows], j[rows], 0)
            diff = np.abs(np.angle(np.exp(1j * (angles[jj] - pred[rows, None]))))
            diff[~tie[rows]] = np.inf
            best[rows] = jj[np.arange(len(rows)), np.argmin(diff, 1)]
    return best


def _assign_nearest(reason, cand, ib_of, xy_b, angle_b, uv, pred, max_px) -> None:
    """The ``not_found`` test for A's candidates ``cand`` (their positions ``uv`` in B): the nearest
    B keypoint (:func:`_nearest`) goes into ``ib_of``; none within ``max_px`` → reason 4. In place."""
    if len(xy_b) and len(cand):
        j = _nearest(cKDTree(xy_b), angle_b, uv[cand], pred[cand], max_px)
        reason[cand[j < 0]] = 4
        ib_of[cand[j >= 0]] = j[j >= 0]
    else:
        reason[cand] = 4


def _scale_and_angle(reason, ib_of, gt_ratio, scale_a, scale_b, angle_b, pred, scale_tol, angle_tol) -> np.ndarray:
    """The last tests, ``scale_mismatch`` (η_B/η_A against ``gt_ratio(cand)``, relative ``scale_tol``)
    and, with ``angle_tol`` (degrees), ``orientation_mismatch`` against the predicted angle ``pred``;
    marks the survivors ``kept`` and returns their indices into A. In place on ``reason``."""
    cand = np.flatnonzero(reason < 0)
    if len(cand):
        est = scale_b[ib_of[cand]] / scale_a[cand]
        reason[cand[np.abs(est / gt_ratio(cand) - 1.0) > scale_tol]] = 6
    cand = np.flatnonzero(reason < 0)
    if len(cand) and angle_tol is not None:
        diff = np.abs(np.angle(np.exp(1j * (angle_b[ib_of[cand]] - pred[cand]))))
        reason[cand[~(np.degrees(diff) <= angle_tol)]] = 7  # NaN prediction fails too
    keep = np.flatnonzero(reason < 0)
    reason[keep] = 8
    return keep


@dataclass
class Correspondences:
    """Kept correspondences of one pair: indices ``ia``/``ib`` into the two keypoint sets,
    ``residual`` (px) = distance of A's exact projection to the matched B keypoint, and
    ``counts`` {reason: number of A keypoints} (see module docstring)."""

    ia: np.ndarray
    ib: np.ndarray
    residual: np.ndarray
    counts: dict


def correspond_pair(
    a: ImageKeypoints,
    b: ImageKeypoints,
    va: View,
    vb: View,
    max_px: float = 3.0,
    occlusion_tol: float = 0.01,
    scale_tol: float = 0.25,
    angle_tol: float | None = None,
) -> Correspondences:
    """Ground-truth correspondences A↔B (see module docstring for the tests and their order).

    ``angle_tol``: degrees, or None (default, as the paper) for no orientation check."""
    na, nb = len(a.kp), len(b.kp)
    reason = np.full(na, -1, np.int64)
    reason[~a.valid] = 0
    counts = dict.fromkeys(REASONS, 0)
    empty = Correspondences(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32), counts)
    if na == 0:
        return empty
    uv_ab, code_ab = visible(a.X, vb, occlusion_tol)
    live = (reason < 0) & (code_ab >= 0)
    reason[live] = code_ab[live]
    cand = np.flatnonzero(reason < 0)
    ib_of = np.full(na, -1, np.int64)
    pred_ab = np.full(na, np.nan)
    if nb and len(cand):
        pred_ab = predicted_angle(a, va, vb, uv_ab)
    _assign_nearest(reason, cand, ib_of, b.kp.xy, b.kp.angle, uv_ab, pred_ab, max_px)
    cand = np.flatnonzero(reason < 0)
    if len(cand):
        # reverse: every B keypoint projected into A, nearest A keypoint within max_px
        uv_ba, code_ba = visible(b.X, va, occlusion_tol)
        back = np.full(nb, -1, np.int64)
        ok_b = np.flatnonzero(b.valid & (code_ba < 0))
        if len(ok_b):
            pred_ba = predicted_angle(b, vb, va, uv_ba)
            back[ok_b] = _nearest(cKDTree(a.kp.xy), a.kp.angle, uv_ba[ok_b], pred_ba[ok_b], max_px)
        mutual = back[ib_of[cand]] == cand
        reason[cand[~mutual]] = 5
    keep = _scale_and_angle(
        reason,
        ib_of,
        lambda c: a.gsd[c] / b.gsd[ib_of[c]],  # expected eta_B / eta_A
        a.kp.scale,
        b.kp.scale,
        b.kp.angle,
        pred_ab,
        scale_tol,
        angle_tol,
    )
    for k, name in enumerate(REASONS):
        counts[name] = int(np.sum(reason == k))
    jb = ib_of[keep]
    res = np.linalg.norm(uv_ab[keep] - b.kp.xy[jb], axis=1).astype(np.float32)
    return Correspondences(keep, jb, res, counts)
