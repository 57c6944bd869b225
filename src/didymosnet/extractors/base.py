"""The extractor contract: ``Extractor(**conf)(image, mask) -> Features``.

Every extractor returns :class:`Features`: keypoints in original pixels with the OpenCV
convention (top-left pixel centre at (0, 0)); descriptors (N, D) float32 (unit L2) or
(N, D/8) uint8 bit-packed (OpenCV ``NORM_HAMMING``). Options are ``default_conf`` merged with
keyword overrides; an unknown option is one UserError line naming the valid ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..defaults import N_FEATURES  # the one default number of keypoints (re-exported)
from ..errors import UserError
from ..features.detect import Keypoints


@dataclass
class Features:
    """Keypoints and descriptors of one image."""

    keypoints: Keypoints
    descriptors: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.keypoints)

    @property
    def binary(self) -> bool:
        return self.descriptors.dtype == np.uint8


MIN_IMAGE_SIDE = 16  # px; smaller images yield no features


class Extractor:
    """Base class: ``default_conf`` merged with keyword overrides (unknown keys rejected)."""

    name = "base"
    binary = False
    dim = 128
    default_conf: dict = {"n_features": N_FEATURES}

    def __init__(self, name: str | None = None, **conf) -> None:
        self.name = name or self.name
        bad = set(conf) - set(self.default_conf)
        if bad:
            raise UserError(
                f"unknown option(s) {sorted(bad)} for feature {self.name!r}; valid: {', '.join(sorted(self.default_conf))}"
            )
        self.conf = {**self.default_conf, **conf}

    @property
    def version(self) -> str:
        """Identifies the model/weights (stored with features so files of other models are refused)."""
        return self.name

    def extract(self, img: np.ndarray, mask: np.ndarray | None = None) -> Features:
        raise NotImplementedError

    def __call__(self, img: np.ndarray, mask: np.ndarray | None = None) -> Features:
        img = check_image(img)
        # too small for any detector (OpenCV's pyramids fail below this): no features
        f = self.empty() if min(img.shape) < MIN_IMAGE_SIDE else self.extract(img, mask)
        f.meta.setdefault("feature", self.name)
        f.meta.setdefault("version", self.version)
        return f

    def empty(self) -> Features:
        d = np.zeros((0, self.dim // 8), np.uint8) if self.binary else np.zeros((0, self.dim), np.float32)
        return Features(Keypoints(detector=getattr(self, "detector", "sift")), d)


def check_image(img) -> np.ndarray:
    """H×W uint8 gray as it is; colour (H×W×3 RGB, H×W×4 RGBA) → gray (ITU-R 601 luma, as PIL's "L");
    any other dtype (float, 16-bit) → uint8 by the percentile stretch of :func:`features.io.to_uint8`."""
    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.ndim == 3 and img.shape[2] in (3, 4):
        luma = img[..., :3].astype(np.float64) @ np.array([0.299, 0.587, 0.114])
        img = np.clip(luma + 0.5, 0, 255).astype(np.uint8) if img.dtype == np.uint8 else luma
    if img.ndim != 2:
        raise ValueError(f"expected an H×W gray or H×W×3 colour image, got {img.dtype} {img.shape}")
    if img.dtype != np.uint8:
        from ..features.io import to_uint8

        img = to_uint8(img)
    return np.ascontiguousarray(img)


def limit(kp: Keypoints, n: int) -> Keypoints:
    return kp.select(np.arange(min(n, len(kp)))) if n and len(kp) > n else kp


class Unavailable(UserError):
    """An extractor that cannot be built on this install: its weights are missing or an optional
    package is not installed. Evaluations record it as n/a; user commands print the one line."""
