"""Cutting oriented, scale-normalised square patches around keypoints.

Geometry (OpenCV pixel convention: top-left pixel centre (0, 0), y down)
------------------------------------------------------------------------
A patch of side ``side`` pixels around keypoint (x, y) with orientation ``angle``
(radians, counter-clockwise on screen, see :mod:`didymosnet.features.detect`) is the
square ``[-side/2, side/2]²`` in the keypoint frame whose +u axis is the keypoint
direction d = (cos a, −sin a) and whose +v axis (patch rows, downwards) is
n = (sin a, cos a). Output pixel (r, c) of an ``out``×``out`` patch samples

    p = (x, y) + u·d + v·n,  u = (c + ½ − out/2)·s,  v = (r + ½ − out/2)·s,  s = side/out.

So with ``side == out``, ``angle = 0`` and (x, y) = (x0 + out/2 − ½, y0 + out/2 − ½) the
patch *is* ``img[y0:y0+out, x0:x0+out]``. The keypoint direction always points along
the patch's +x axis: for ``angle = +π/2`` (pointing up on screen) the patch is the
upright patch turned clockwise, ``np.rot90(upright_patch, -1)``.

Anti-aliasing
-------------
A sampling step s > 1 needs a low-pass first. We keep a Gaussian pyramid with
half-octave levels: octave o is ``cv2.pyrDown`` applied o times (5-tap binomial,
σ = 1 px per halving; octave-o pixel i ↔ input coordinate 2ᵒ·i), and each octave also
has a copy blurred by σ = 0.7 px for steps in [√2, 2). Each keypoint reads the level
with 2ᵒ ≤ s (and the blurred copy when s/2ᵒ ≥ √2) by bilinear ``cv2.remap``; all
patches of a level are remapped in one call. Steps below 1 (upsampling) read octave 0.

Border: pixels outside the image are replicated from the edge (``border="replicate"``)
or read as 0 (``border="zero"``).
"""

from __future__ import annotations

import numpy as np

HALF_OCTAVE_SIGMA = 0.7
BORDERS = ("replicate", "zero")
_REMAP_MAX_ROWS = 16384


class Pyramid:
    """Lazily built half-octave Gaussian pyramid of one image (see module docstring)."""

    def __init__(self, img: np.ndarray):
        img = np.asarray(img)
        if img.ndim != 2:
            raise ValueError(f"expected an H×W gray image, got shape {img.shape}")
        if img.dtype not in (np.uint8, np.float32):
            img = img.astype(np.float32)
        self.octaves = [np.ascontiguousarray(img)]
        self._blurred: dict[int, np.ndarray] = {}

    def level(self, k: int) -> np.ndarray:
        """Half-octave level k: octave k//2, blurred copy when k is odd."""
        import cv2

        o = k // 2
        while len(self.octaves) <= o:
            prev = self.octaves[-1]
            if min(prev.shape) < 2:
                self.octaves.append(prev)
            else:
                self.octaves.append(cv2.pyrDown(prev))
        if k % 2 == 0:
            return self.octaves[o]
        if o not in self._blurred:
            self._blurred[o] = cv2.GaussianBlur(self.octaves[o], (0, 0), HALF_OCTAVE_SIGMA)
        return self._blurred[o]


def cut_patches(
    img, xy, side, angle=None, out: int = 32, upright: bool = False, border: str = "replicate", dtype=np.uint8
) -> np.ndarray:
    """Cut N oriented square patches, resampled to ``out``×``out``.

    Args:
        img: H×W gray image (uint8 or float), or a :class:`Pyramid` of it.
        xy: (N, 2) keypoint centres, pixels.
        side: patch side in input pixels, scalar or (N,) (SIFT: 16η, FAST: 31η).
        angle: (N,) radians (math convention) or None; ignored when ``upright``.
        out: output side in pixels.
        border: ``"replicate"`` or ``"zero"``.
        dtype: ``np.uint8`` (rounded, clipped) or ``np.float32``.

    Returns:
        (N, out, out) array of ``dtype``.
    """
    import cv2

    if border not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, got {border!r}")
    pyr = img if isinstance(img, Pyramid) else Pyramid(img)
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    n = len(xy)
    if n == 0:
        return np.zeros((0, out, out), dtype)
    res = np.empty((n, out, out), dtype)  # every keypoint is written by exactly one level below
    side = np.broadcast_to(np.asarray(side, np.float64), (n,))
    if np.any(~np.isfinite(side)) or np.any(side <= 0):
        raise ValueError("patch side must be positive and finite")
    s = side / out
    if angle is None or upright:
        cos, sin = np.ones(n), np.zeros(n)
    else:
        a = np.broadcast_to(np.asarray(angle, np.float64), (n,))
        cos, sin = np.cos(a), np.sin(a)
    # half-octave level per keypoint: 2^(k/2) <= s (small epsilon for exact powers)
    k = np.floor(2.0 * np.log2(np.maximum(s, 1.0)) + 1e-6).astype(np.int64)
    f = np.exp2(-(k // 2))  # input → octave coordinates
    # map = centre + A·u + B·v (x) and centre − B·u + A·v (y), float32 for speed
    A = (s * f * cos).astype(np.float32)
    B = (s * f * sin).astype(np.float32)
    cx = (xy[:, 0] * f).astype(np.float32)
    cy = (xy[:, 1] * f).astype(np.float32)
    g = (np.arange(out) + 0.5 - out / 2.0).astype(np.float32)
    u, v = g[None, None, :], g[None, :, None]
    bmode = cv2.BORDER_REPLICATE if border == "replicate" else cv2.BORDER_CONSTANT
    for lev in np.unique(k):
        src = pyr.level(int(lev))
        idx_all = np.flatnonzero(k == lev)
        for i0 in range(0, len(idx_all), _REMAP_MAX_ROWS):  # cv2.remap: dst rows < 32767
            idx = idx_all[i0 : i0 + _REMAP_MAX_ROWS]
            a, b = A[idx, None, None], B[idx, None, None]
            mx = cx[idx, None, None] + a * u  # (m, 1, out), then in place (same rounding order)
            mx = mx + b * v
            my = cy[idx, None, None] - b * u
            my = my + a * v
            m = len(idx)
            patch = cv2.remap(
                src, mx.reshape(m, out * out), my.reshape(m, out * out), cv2.INTER_LINEAR, borderMode=bmode, borderValue=0
            )
            patch = patch.reshape(m, out, out)
            if dtype == np.uint8 and patch.dtype != np.uint8:
                patch = np.clip(np.rint(patch), 0, 255)
            res[idx] = patch.astype(dtype, copy=False)
    return res


def cut_keypoints(img, kp, out: int = 32, upright: bool = False, border: str = "replicate", dtype=np.uint8) -> np.ndarray:
    """Patches of side ``kp.patch_side`` (16η SIFT / 31η FAST) for a
    :class:`~didymosnet.features.detect.Keypoints` set; (N, out, out)."""
    return cut_patches(
        img, kp.xy, kp.patch_side, None if upright else kp.angle, out=out, upright=upright, border=border, dtype=dtype
    )
