"""Two-view geometry from matched pixels: RANSAC verification and relative pose (OpenCV).

* :func:`verify` (``match`` / ``match-images`` / ``track``): ``fundamental``:
  ``cv2.findFundamentalMat(..., FM_RANSAC, ransac_px, 0.999)``; ``essential``:
  ``cv2.findEssentialMat`` on normalised coordinates with threshold ``ransac_px / mean(fx, fy)``.
* :func:`estimate_pose` (the stereo benchmark): essential matrix by RANSAC (confidence
  0.99999, at most 1000 iterations by default), ``cv2.recoverPose`` on each returned solution,
  the one with most cheirality inliers kept; :func:`pose_error` compares it with ground truth.

Poses: body→camera x_C = R x_body + t; relative pose of B w.r.t. A: x_B = R x_A + t.
"""

from __future__ import annotations

import numpy as np

from ..defaults import RANSAC_PX  # verify(): threshold of the user tools, px
from ..errors import UserError

CONFIDENCE = 0.999  # verify(): RANSAC confidence
FAIL_DEG = 180.0  # pose error of a failed estimate
MIN_POSE_MATCHES = 5


def verify(
    p0: np.ndarray, p1: np.ndarray, method: str = "fundamental", ransac_px: float = RANSAC_PX, K0=None, K1=None, seed: int = 0
) -> tuple[np.ndarray, np.ndarray | None]:
    """RANSAC on putative correspondences p0, p1 (M, 2) px → (inlier mask (M,) bool, model 3×3 or None)."""
    import cv2

    m = len(p0)
    none = np.zeros(m, bool), None
    p0 = np.asarray(p0, np.float64).reshape(-1, 2)
    p1 = np.asarray(p1, np.float64).reshape(-1, 2)
    cv2.setRNGSeed(seed)
    if method == "fundamental":
        if m < 8:
            return none
        F, inl = cv2.findFundamentalMat(p0, p1, cv2.FM_RANSAC, ransac_px, CONFIDENCE)
        if F is None or inl is None:
            return none
        return inl.ravel().astype(bool), F[:3]
    if method == "essential":
        if K0 is None or K1 is None:
            raise UserError("--verify essential needs intrinsics: --camera COLMAP_DIR or --fx --fy --cx --cy")
        if m < 5:
            return none
        n0, n1 = normalise(p0, K0), normalise(p1, K1)
        f = 0.25 * (K0[0][0] + K0[1][1] + K1[0][0] + K1[1][1])
        E, inl = cv2.findEssentialMat(n0, n1, np.eye(3), cv2.RANSAC, CONFIDENCE, ransac_px / f)
        if E is None or inl is None:
            return none
        return inl.ravel().astype(bool), E[:3]
    raise UserError(f"unknown --verify {method!r}; valid: fundamental, essential")


def relative_pose(Ra, ta, Rb, tb) -> tuple[np.ndarray, np.ndarray]:
    """Pose of camera B relative to A (x_B = R x_A + t) from body→camera poses x_C = R x_body + t."""
    R = np.asarray(Rb, np.float64) @ np.asarray(Ra, np.float64).T
    return R, np.asarray(tb, np.float64).ravel() - R @ np.asarray(ta, np.float64).ravel()


def rotation_angle_deg(R) -> float:
    """Rotation angle of a 3×3 rotation matrix, degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def pose_error(R_est, t_est, R_gt, t_gt) -> float:
    """max(rotation error, sign-free translation-direction error), degrees (module docstring).

    A zero ground-truth or estimated translation has no direction: its error counts as 180°.
    """
    e_r = rotation_angle_deg(np.asarray(R_est).T @ np.asarray(R_gt))
    a, b = np.asarray(t_est, np.float64).ravel(), np.asarray(t_gt, np.float64).ravel()
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return FAIL_DEG
    e_t = float(np.degrees(np.arccos(np.clip(abs(a @ b) / (na * nb), 0.0, 1.0))))
    return max(e_r, e_t)


def normalise(xy, K) -> np.ndarray:
    """Pixels (M, 2) → normalised image coordinates K⁻¹ [x, y, 1] (M, 2) (no distortion)."""
    K = np.asarray(K, np.float64)
    p = np.column_stack([np.asarray(xy, np.float64), np.ones(len(xy))]) @ np.linalg.inv(K).T
    return p[:, :2] / p[:, 2:]


def estimate_pose(xa, xb, Ka, Kb, ransac_px: float = 1.0, conf: float = 0.99999, max_iters: int = 1000):
    """Relative pose (R, t unit, inlier mask) of B w.r.t. A from matched pixels (M, 2) each,
    or None when M < 5 or RANSAC / recoverPose fail."""
    import cv2

    if len(xa) < MIN_POSE_MATCHES or len(xa) != len(xb):
        return None
    na, nb = normalise(xa, Ka), normalise(xb, Kb)
    f = np.mean([Ka[0][0], Ka[1][1], Kb[0][0], Kb[1][1]])
    try:
        E, inl = cv2.findEssentialMat(
            na, nb, np.eye(3), method=cv2.RANSAC, prob=conf, threshold=ransac_px / f, maxIters=int(max_iters)
        )
    except cv2.error:
        return None
    if E is None or E.size == 0 or E.shape[0] % 3:
        return None
    if inl is None:
        inl = np.ones((len(na), 1), np.uint8)
    best = None
    for Ei in np.split(E, E.shape[0] // 3):
        try:
            n, R, t, m = cv2.recoverPose(Ei, na, nb, np.eye(3), mask=inl.copy())
        except cv2.error:
            continue
        if best is None or n > best[0]:
            best = (n, R, t.ravel(), m.ravel() > 0)
    if best is None or best[0] == 0:
        return None
    return best[1], best[2], best[3]


def relative_pose_error(
    xa, xb, Ka, Kb, R_gt, t_gt, ransac_px: float = 1.0, conf: float = 0.99999, max_iters: int = 1000
) -> float:
    """Pose error (degrees) of the pose estimated from matched pixels; 180° when < 5 matches or
    the estimation fails (never raises)."""
    est = estimate_pose(xa, xb, Ka, Kb, ransac_px, conf, max_iters)
    return FAIL_DEG if est is None else pose_error(est[0], est[1], R_gt, t_gt)
