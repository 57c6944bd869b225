"""``orb``: OpenCV ORB, FAST on an image pyramid with 256-bit rBRIEF descriptors."""

from __future__ import annotations

import numpy as np

from ..features.detect import Keypoints
from .base import N_FEATURES, Extractor, Features


class ORB(Extractor):
    """OpenCV ORB: FAST on an image pyramid with 256-bit rBRIEF descriptors (N, 32) uint8."""

    name = "orb"
    binary = True
    dim = 256
    default_conf = {"n_features": N_FEATURES, "fast_threshold": 20}

    def extract(self, img, mask=None):
        import cv2

        orb = cv2.ORB_create(nfeatures=int(self.conf["n_features"]), fastThreshold=self.conf["fast_threshold"])
        m = None if mask is None else (np.asarray(mask) != 0).astype(np.uint8)
        cvk, desc = orb.detectAndCompute(img, m)
        if desc is None or len(cvk) == 0:
            return self.empty()
        return Features(Keypoints.from_cv(cvk, "fast"), np.asarray(desc, np.uint8))
