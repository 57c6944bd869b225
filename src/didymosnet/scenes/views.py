"""Posed views of a scene and the one visibility test every ground truth uses.

A :class:`View` is what projecting into an image needs; :func:`visible` classifies body points
seen from another view; :class:`SceneData` is a loaded scene with its views cached by image id.
Frames: body points X (scene units), camera x_C = R X + t, OpenCV pixels (top-left pixel centre
(0, 0)); ``depth`` is the range along the ray (scene units, NaN = no surface).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: :func:`visible` codes: −1 visible, else the first test failed.
NO_POINT, OUTSIDE_IMAGE, OUTSIDE_MASK, OCCLUDED = 0, 1, 2, 3


@dataclass
class View:
    """What the projection into an image needs: camera, pose (x_C = R x_B + t), range map (H, W), mask (H, W) bool."""

    cam: object
    R: np.ndarray
    t: np.ndarray
    depth: np.ndarray
    mask: np.ndarray


def visible(X: np.ndarray, view: View, occlusion_tol: float = 0.01, use_mask: bool = True):
    """Project body points X (N, 3) into ``view`` → (uv (N, 2) px, code (N,) int).

    code −1: visible; else the first failed test: :data:`NO_POINT` (X not finite),
    :data:`OUTSIDE_IMAGE` (behind the camera or outside the frame), :data:`OUTSIDE_MASK` (the
    view's mask is false there, skipped without ``use_mask``, or its range is NaN),
    :data:`OCCLUDED` (its range differs from the point's distance by more than
    ``occlusion_tol``, relative: another surface is in front)."""
    from .geometry import project, sample_depth

    X = np.asarray(X, np.float64).reshape(-1, 3)
    n = len(X)
    code = np.full(n, -1, np.int64)
    code[~np.all(np.isfinite(X), 1)] = NO_POINT
    if n == 0:
        return np.zeros((0, 2)), code
    uv, z, dist = project(view.cam, view.R, view.t, np.nan_to_num(X))
    H, W = view.depth.shape[:2]
    inside = (z > 0) & np.all(np.isfinite(uv), 1)
    inside &= (uv[:, 0] >= -0.5) & (uv[:, 0] <= W - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= H - 0.5)
    code[(code < 0) & ~inside] = OUTSIDE_IMAGE
    live = code < 0
    c = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, W - 1)
    r = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, H - 1)
    rb = np.full(n, np.nan)
    rb[live] = sample_depth(view.depth, uv[live])
    ok = np.isfinite(rb)
    if use_mask:
        ok[live] &= np.asarray(view.mask)[r[live], c[live]].astype(bool)
    code[live & ~ok] = OUTSIDE_MASK
    live = code < 0
    with np.errstate(invalid="ignore"):
        occl = np.abs(rb - dist) > occlusion_tol * dist
    code[live & occl] = OCCLUDED
    return uv, code


def _fingerprint(root: Path) -> str:
    """sha256[:12] of a scene's resolved path and of its model files (:func:`.scene.scene_model_files`)."""
    import hashlib

    from .scene import scene_model_files

    h = hashlib.sha256(str(root.resolve()).encode())
    for f in scene_model_files(root):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


class SceneData:
    """A loaded scene with cached views (depth, mask) by image id; checks depth up front.

    ``key``: the scene folder name (``<body>_c01`` for chunk folders ``c00``…), for tables and logs;
    ``cache_key``: ``key`` plus a fingerprint of the scene (its resolved path and its model files), so that
    two scenes of the same folder name never share cached features."""

    def __init__(self, path):
        from . import load_scene

        self.path = Path(path)
        self.scene = load_scene(self.path)
        self.ids = list(self.scene.image_ids)
        if self.ids:
            self.scene.load_depth(self.ids[0])  # UserError → `didymosnet render ... --depth-only`
        self._views = {}
        self.key = self.path.name if self.path.name not in ("c00", "c01", "c02") else f"{self.path.parent.name}_{self.path.name}"
        self.cache_key = f"{self.key}-{_fingerprint(self.path)}"

    def name(self, i) -> str:
        return self.scene.names[i] if isinstance(self.scene.names, dict) else str(self.scene.image_path(i).name)

    def view(self, i) -> View:
        if i not in self._views:
            R, t = self.scene.pose(i)
            self._views[i] = View(
                self.scene.camera(i), np.asarray(R), np.asarray(t), self.scene.load_depth(i), self.scene.load_mask(i).astype(bool)
            )
        return self._views[i]
