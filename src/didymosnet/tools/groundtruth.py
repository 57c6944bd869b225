"""Correctness of matches from ground truth (posed images with range maps, e.g. rendered scenes)."""

from __future__ import annotations

import numpy as np


def match_correct(
    kp0: np.ndarray, kp1: np.ndarray, matches: np.ndarray, view0, view1, max_px: float = 3.0, occlusion_tol: float = 0.01
) -> np.ndarray:
    """(M,) bool: match (i, j) is correct when keypoint i of image 0, back-projected through its
    range map and projected into image 1, is visible there (in front, inside the frame, with a
    finite range (the mask is not used, as before: ``visible(use_mask=False)``), not occluded within
    ``occlusion_tol`` relative range) and lands within ``max_px`` pixels of
    keypoint j. ``view0/1``: :class:`didymosnet.scenes.views.View`; keypoints (N, 2) in
    OpenCV pixels (top-left pixel centre (0, 0)), the convention of the scene geometry."""
    from ..scenes.geometry import backproject, sample_depth
    from ..scenes.views import visible

    m = np.asarray(matches, np.int64).reshape(-1, 2)
    if len(m) == 0:
        return np.zeros(0, bool)
    a = np.asarray(kp0, np.float64)[m[:, 0]]
    b = np.asarray(kp1, np.float64)[m[:, 1]]
    rng = sample_depth(view0.depth, a)
    X = backproject(view0.cam, view0.R, view0.t, a, np.where(np.isfinite(rng), rng, 1.0))
    X[~np.isfinite(rng)] = np.nan
    uv, code = visible(X, view1, occlusion_tol, use_mask=False)
    return (code < 0) & (np.linalg.norm(uv - b, axis=1) <= max_px)
