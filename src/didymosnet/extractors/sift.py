"""``sift``: OpenCV SIFT keypoints (DoG) and 128-D descriptors."""

from __future__ import annotations

import numpy as np

from ..features.detect import Keypoints
from .base import N_FEATURES, Extractor, Features


class SIFT(Extractor):
    """OpenCV SIFT keypoints and descriptors (RootSIFT off; L2-normalised like the nets)."""

    name = "sift"
    default_conf = {"n_features": N_FEATURES, "contrast_threshold": 0.04}

    def extract(self, img, mask=None):
        import cv2

        n = int(self.conf["n_features"])
        sift = cv2.SIFT_create(nfeatures=n, contrastThreshold=self.conf["contrast_threshold"], enable_precise_upscale=True)
        m = None if mask is None else (np.asarray(mask) != 0).astype(np.uint8)
        cvk = sorted(sift.detect(img, m), key=lambda k: -k.response)[: n or None]
        if len(cvk) == 0:
            return self.empty()
        cvk, desc = sift.compute(img, cvk)  # needs OpenCV's packed octave, so detect here
        kp = Keypoints.from_cv(cvk, "sift")
        desc = np.asarray(desc, np.float32)
        desc /= np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
        return Features(kp, desc)
