"""Keypoint detection: SIFT (DoG) and FAST-on-a-pyramid (as ORB detects them).

Conventions (all :class:`Keypoints` fields)
-------------------------------------------
* ``xy``: pixel coordinates, OpenCV convention: the centre of the top-left pixel is
  (0, 0), x to the right, y down.
* ``scale`` η in pixels of the input image. OpenCV's ``KeyPoint.size`` is the
  *diameter* of the keypoint neighbourhood: for SIFT ``size = 2σ`` so η = size/2 is
  Lowe's scale σ; for ORB/FAST ``size = 31·s_octave`` so η = size/31 is the scale
  factor of the pyramid level. Patches are cut with side ``PATCH_FACTOR[detector]·η``
  (16η for SIFT, 31η for FAST; paper, "Stereo Matching").
* ``angle`` in radians, mathematical convention: counter-clockwise as seen on the
  screen (i.e. with the y axis pointing *up*), in (−π, π]. OpenCV's ``KeyPoint.angle``
  is in degrees, [0, 360), measured in image coordinates with y down, i.e. clockwise
  on screen; hence ``angle = −radians(cv_angle)``. In pixel coordinates the keypoint
  direction is the vector (cos angle, −sin angle).
* ``score``: detector response; ``octave``: the pyramid octave (SIFT: Lowe's octave,
  −1 for the upsampled one; FAST: ORB level index).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..defaults import N_FEATURES

SIZE_PER_SCALE = {"sift": 2.0, "fast": 31.0}
PATCH_FACTOR = {"sift": 16.0, "fast": 31.0}


def _empty(n: int = 0):
    return np.zeros(n, np.float32)


@dataclass
class Keypoints:
    """N keypoints: ``xy`` (N,2) float32, ``scale``/``angle``/``score`` (N,) float32,
    ``octave`` (N,) int32, ``detector`` ("sift" or "fast"). See the module docstring."""

    xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    scale: np.ndarray = field(default_factory=_empty)
    angle: np.ndarray = field(default_factory=_empty)
    score: np.ndarray = field(default_factory=_empty)
    octave: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    detector: str = "sift"

    def __post_init__(self):
        self.xy = np.asarray(self.xy, np.float32).reshape(-1, 2)
        n = len(self.xy)
        self.scale = np.asarray(self.scale, np.float32).reshape(n)
        self.angle = np.asarray(self.angle, np.float32).reshape(n)
        self.score = np.asarray(self.score, np.float32).reshape(n)
        self.octave = np.asarray(self.octave, np.int32).reshape(n)
        if self.detector not in SIZE_PER_SCALE:
            raise ValueError(f"unknown detector {self.detector!r}; choose from {list(SIZE_PER_SCALE)}")

    def __len__(self) -> int:
        return len(self.xy)

    def select(self, idx) -> "Keypoints":
        """Subset by integer indices or boolean mask."""
        return Keypoints(self.xy[idx], self.scale[idx], self.angle[idx], self.score[idx], self.octave[idx], self.detector)

    @property
    def patch_side(self) -> np.ndarray:
        """Side in pixels of the square patch to cut (16η SIFT, 31η FAST), (N,)."""
        return self.scale * np.float32(PATCH_FACTOR[self.detector])

    def to_cv(self) -> list:
        """OpenCV ``KeyPoint`` list (size = diameter, angle in degrees, clockwise)."""
        import cv2

        k = SIZE_PER_SCALE[self.detector]
        deg = np.mod(-np.degrees(self.angle.astype(np.float64)), 360.0)
        octv = self.octave.astype(np.int64)
        if self.detector == "sift":  # re-pack OpenCV's octave | layer << 8 | xi << 16 for SIFT.compute
            size = self.scale.astype(np.float64) * k
            t = 3.0 * np.log2(np.maximum(size, 1e-6) / (2.0 * 1.6 * np.exp2(octv)))  # layer + xi, 3 layers
            layer = np.clip(np.rint(t), 1, 3)
            xi = np.clip(t - layer, -0.5, 0.5)
            octv = (octv & 255) | (layer.astype(np.int64) << 8) | (np.rint((xi + 0.5) * 255).astype(np.int64) << 16)
        return [
            cv2.KeyPoint(float(x), float(y), float(s * k), float(a), float(r), int(o))
            for (x, y), s, a, r, o in zip(self.xy, self.scale, deg, self.score, octv)
        ]

    @classmethod
    def from_cv(cls, kps, detector: str = "sift") -> "Keypoints":
        """From OpenCV keypoints of the given detector (decodes SIFT's packed octave)."""
        n = len(kps)
        if n == 0:
            return cls(detector=detector)
        xy = np.array([k.pt for k in kps], np.float32)
        size = np.array([k.size for k in kps], np.float32)
        cv_angle = np.array([k.angle for k in kps], np.float64)
        score = np.array([k.response for k in kps], np.float32)
        octv = np.array([k.octave for k in kps], np.int64)
        if detector == "sift":
            octv = ((octv & 255) ^ 128) - 128  # low byte, as signed int8
        angle = _wrap(-np.radians(np.where(cv_angle < 0, 0.0, cv_angle)))
        return cls(xy, size / SIZE_PER_SCALE[detector], angle, score, octv, detector)


def _wrap(a: np.ndarray) -> np.ndarray:
    """Wrap radians to (−π, π]."""
    a = np.mod(a + np.pi, 2 * np.pi) - np.pi
    return np.where(a <= -np.pi, a + 2 * np.pi, a)


def _sorted(kp: Keypoints) -> Keypoints:
    """Deterministic order: score descending, then y, x, angle."""
    if len(kp) == 0:
        return kp
    order = np.lexsort((kp.angle, kp.xy[:, 0], kp.xy[:, 1], -kp.score))
    return kp.select(order)


def _check(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.ndim != 2:
        raise ValueError(f"expected an H×W gray image, got shape {img.shape}")
    if img.dtype != np.uint8:
        from .io import to_uint8

        img = to_uint8(img)
    return np.ascontiguousarray(img)


def detect_sift(
    img: np.ndarray,
    n_features: int = N_FEATURES,
    mask: np.ndarray | None = None,
    first_octave: int | str = -1,
    fill_contrast: float | None = None,
    in_mask: bool = False,
    **sift_params,
) -> Keypoints:
    """SIFT (difference-of-Gaussians) keypoints of an H×W gray image.

    ``n_features`` keeps the strongest responses (0 = all). As in OpenCV, a location with
    several dominant orientations yields several keypoints (same xy/scale, different
    angle). ``mask``: optional H×W bool/uint8, detect only where nonzero. Extra keyword
    arguments go to ``cv2.SIFT_create`` (e.g. ``contrastThreshold``). We default to
    ``enable_precise_upscale=True``: with OpenCV's default (False) the upsampled first
    octave shifts every keypoint by +0.25 px in x and y (measured: a 90° image rotation
    moved keypoints by 0.5 px instead of 0). Output sorted by score (descending).

    ``first_octave``: −1 (OpenCV, the paper) builds the pyramid from the image upsampled 2×;
    0 starts at the image's own resolution (the scales of octaves ≥ 0 only, about 4× less
    work: OpenCV has no such option, so the image is halved (INTER_AREA), OpenCV upsamples it
    back, and keypoints, scales and octaves are mapped to the input's pixels). ``"auto"``: octave 0
    when it alone finds ``n_features`` keypoints (large frames), else the full pyramid (exactly −1's
    keypoints); with ``n_features`` 0 always −1.

    ``fill_contrast``: where the detection above finds fewer than ``n_features`` keypoints (small or
    faint frames), detect again on the full pyramid with OpenCV's ``contrastThreshold`` lowered to this
    value (OpenCV's default is 0.04), so that weaker extrema fill the count. Where the first
    detection fills the count its keypoints are returned unchanged. None: never.

    ``in_mask``: keep the ``n_features`` strongest keypoints *inside* ``mask``. OpenCV's SIFT keeps the
    ``nfeatures`` strongest of the whole image and masks them afterwards, so a mask over a textured
    region (the TAGSAM arm) leaves fewer keypoints than asked for (1,593 of 2,000 on a masked TAG frame
    that has 1,611 inside the mask). False (default): OpenCV's count, as the patch builders use it.
    """
    import cv2

    if fill_contrast is not None:
        kp = detect_sift(img, n_features, mask, first_octave, in_mask=in_mask, **sift_params)
        if n_features <= 0 or len(kp) >= n_features:
            return kp
        low = {**sift_params, "contrastThreshold": float(fill_contrast)}
        return detect_sift(img, n_features, mask, -1, in_mask=in_mask, **low)
    if first_octave == "auto":
        if n_features > 0:
            kp = detect_sift(img, n_features, mask, 0, in_mask=in_mask, **sift_params)
            if len(kp) >= n_features:
                return kp
        return detect_sift(img, n_features, mask, -1, in_mask=in_mask, **sift_params)
    img = _check(img)
    sift_params.setdefault("enable_precise_upscale", True)
    count_all = in_mask and mask is not None and n_features > 0  # detect every keypoint, mask, then keep n
    sift = cv2.SIFT_create(nfeatures=0 if count_all else int(n_features), **sift_params)
    m = None if mask is None else (np.asarray(mask) != 0).astype(np.uint8)
    if first_octave == -1:
        kp = Keypoints.from_cv(sift.detect(img, m), "sift")
    elif first_octave == 0:
        kp = _octave0(sift, img, m)
    else:
        raise ValueError(f'first_octave must be -1, 0 or "auto", got {first_octave!r}')
    kp = _sorted(kp)
    return kp.select(np.arange(min(len(kp), n_features))) if count_all else kp  # (else OpenCV kept n)


def _octave0(sift, img: np.ndarray, m: np.ndarray | None) -> Keypoints:
    """``sift``'s keypoints of the octaves ≥ 0 of ``img`` (mask ``m``): detected on the image halved,
    which OpenCV upsamples back, and mapped to the input's pixels, scales and octaves."""
    import cv2

    h, w = img.shape
    hh, wh = max(1, (h + 1) // 2), max(1, (w + 1) // 2)
    small = cv2.resize(img, (wh, hh), interpolation=cv2.INTER_AREA)
    ms = None if m is None else cv2.resize(m, (wh, hh), interpolation=cv2.INTER_NEAREST)
    kp = Keypoints.from_cv(sift.detect(small, ms), "sift")
    if len(kp):
        f = np.array([w / wh, h / hh], np.float32)
        kp = Keypoints(
            ((kp.xy + 0.5) * f - 0.5).astype(np.float32),
            (kp.scale * f.mean()).astype(np.float32),
            kp.angle,
            kp.score,
            kp.octave + 1,
            "sift",
        )
    return kp


def detect_fast(
    img: np.ndarray,
    n_features: int = N_FEATURES,
    mask: np.ndarray | None = None,
    scale_factor: float = 1.2,
    n_levels: int = 8,
    fast_threshold: int = 20,
    edge_threshold: int = 31,
    fill_threshold: int | None = None,
) -> Keypoints:
    """FAST keypoints on an image pyramid, exactly as ORB detects them (``cv2.ORB``
    ``detect`` only: Harris-ranked FAST-9 corners, intensity-centroid orientation).

    η = ``scale_factor**level`` (OpenCV reports ``size = 31·η``), so the patch side is
    31η. ``edge_threshold``: the border in pixels, at every pyramid level, where no keypoint is
    detected (ORB's 31 leaves room for its own descriptor; our patches are cut with a replicated
    border). ``fill_threshold``: where ``fast_threshold`` leaves fewer than ``n_features`` keypoints,
    detect again with this lower FAST threshold (where it fills the count, its keypoints are
    returned unchanged). Output sorted by score (descending).
    """
    import cv2

    if fill_threshold is not None:
        kp = detect_fast(img, n_features, mask, scale_factor, n_levels, fast_threshold, edge_threshold)
        if n_features <= 0 or len(kp) >= n_features:
            return kp
        return detect_fast(img, n_features, mask, scale_factor, n_levels, fill_threshold, edge_threshold)
    img = _check(img)
    orb = cv2.ORB_create(
        nfeatures=int(n_features),
        scaleFactor=float(scale_factor),
        nlevels=int(n_levels),
        edgeThreshold=int(edge_threshold),
        fastThreshold=int(fast_threshold),
        patchSize=31,
    )
    m = None if mask is None else (np.asarray(mask) != 0).astype(np.uint8)
    kps = orb.detect(img, m)
    return _sorted(Keypoints.from_cv(kps, "fast"))


DETECTORS = {"sift": detect_sift, "fast": detect_fast}


def detect(img: np.ndarray, detector: str = "sift", n_features: int = N_FEATURES, **kw) -> Keypoints:
    """Dispatch to :func:`detect_sift` or :func:`detect_fast` by name."""
    try:
        fn = DETECTORS[detector]
    except KeyError:
        raise ValueError(f"unknown detector {detector!r}; choose from {list(DETECTORS)}") from None
    return fn(img, n_features, **kw)
