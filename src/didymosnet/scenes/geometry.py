"""Pinhole geometry for posed scenes (pure numpy, vectorised over points).

PIXEL CONVENTION -- READ THIS: every public function here uses the **OpenCV** convention: the centre of
the top-left pixel is ``(0, 0)``, ``u`` grows to the right (column), ``v`` down (row). COLMAP (and
``Camera.cx, cy``, and the 2D points in ``images.bin``) use the centre-at-``(0.5, 0.5)`` convention:
``u_cv = u_colmap - 0.5``. The conversion is done here, once; callers never add 0.5 themselves.

Frames: ``R, t`` map body-fixed points into the camera frame, ``x_C = R @ x_B + t`` (COLMAP); the camera
looks along +z_C, x_C right, y_C down. The camera centre in the body frame is ``C = -R.T @ t``.

Range, not z-depth: depth maps hold the distance ``||X - C||`` along each pixel's ray (AstroVision),
so ``X = C + range * ray_B`` with ``ray_B`` the unit ray in the body frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pixel_rays", "backproject", "project", "sample_depth", "relative_rotation_deg", "camera_center", "pixel_grid"]


def _cam(cam):
    return float(cam.fx), float(cam.fy), float(cam.cx) - 0.5, float(cam.cy) - 0.5


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(H*W, 2) float64 OpenCV pixel centres ``(u, v)`` in row-major order (row v, then column u)."""
    v, u = np.mgrid[0:height, 0:width]
    return np.stack([u.ravel(), v.ravel()], 1).astype(np.float64)


def pixel_rays(cam, uv) -> np.ndarray:
    """Unit rays in the camera frame through OpenCV pixels ``uv`` (N, 2) -> (N, 3) float64."""
    fx, fy, cx, cy = _cam(cam)
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    d = np.stack([(uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy, np.ones(len(uv))], 1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def camera_center(R, t) -> np.ndarray:
    """Camera centre in the body frame, ``C = -R.T @ t`` (3,)."""
    return -np.asarray(R, np.float64).T @ np.asarray(t, np.float64)


def backproject(cam, R, t, uv, rng) -> np.ndarray:
    """Body-frame points (N, 3) at range ``rng`` (N,) along OpenCV pixels ``uv`` (N, 2).

    ``X = C + rng * R.T @ ray_C``; NaN ranges give NaN points.
    """
    R = np.asarray(R, np.float64)
    rays_b = pixel_rays(cam, uv) @ R  # == (R.T @ ray.T).T
    return camera_center(R, t)[None] + np.asarray(rng, np.float64).reshape(-1, 1) * rays_b


def project(cam, R, t, X):
    """Project body-frame points ``X`` (N, 3).

    Returns ``uv`` (N, 2) OpenCV pixels, ``z`` (N,) depth along the optical axis (<= 0: behind the
    camera, uv then meaningless) and ``dist`` (N,) = ``||X - C||``, comparable with range maps.
    """
    fx, fy, cx, cy = _cam(cam)
    Xc = np.asarray(X, np.float64).reshape(-1, 3) @ np.asarray(R, np.float64).T + np.asarray(t, np.float64)
    z = Xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([fx * Xc[:, 0] / z + cx, fy * Xc[:, 1] / z + cy], 1)
    return uv, z, np.linalg.norm(Xc, axis=1)


def sample_depth(depth, uv) -> np.ndarray:
    """Bilinear lookup of an H x W map at OpenCV pixels ``uv`` (N, 2) -> (N,) float64.

    Returns NaN where any of the 4 neighbours is NaN or ``uv`` lies outside ``[0, W-1] x [0, H-1]``
    (so values are never interpolated across a depth edge into the void).
    """
    depth = np.asarray(depth)
    H, W = depth.shape
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    u, v = uv[:, 0], uv[:, 1]
    out = np.full(len(uv), np.nan)
    ok = (u >= 0) & (v >= 0) & (u <= W - 1) & (v <= H - 1)
    u, v = u[ok], v[ok]
    u0 = np.minimum(np.floor(u).astype(np.int64), W - 2 if W > 1 else 0)
    v0 = np.minimum(np.floor(v).astype(np.int64), H - 2 if H > 1 else 0)
    u1, v1 = np.minimum(u0 + 1, W - 1), np.minimum(v0 + 1, H - 1)
    a, b = u - u0, v - v0
    d = depth.astype(np.float64)
    out[ok] = (1 - a) * (1 - b) * d[v0, u0] + a * (1 - b) * d[v0, u1] + (1 - a) * b * d[v1, u0] + a * b * d[v1, u1]
    return out


def relative_rotation_deg(R1, R2) -> np.ndarray | float:
    """Angle in degrees of the relative rotation ``R2 @ R1.T`` (the paper's perspective change).

    Accepts (3, 3) or stacked (..., 3, 3) arrays.
    """
    R1, R2 = np.asarray(R1, np.float64), np.asarray(R2, np.float64)
    Rrel = R2 @ np.swapaxes(R1, -1, -2)
    c = (np.trace(Rrel, axis1=-2, axis2=-1) - 1.0) / 2.0
    ang = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
    return float(ang) if np.ndim(ang) == 0 else ang
