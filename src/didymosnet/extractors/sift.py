"""``sift``: OpenCV SIFT keypoints (DoG) and 128-D descriptors."""

from __future__ import annotations

import numpy as np

from ..errors import UserError
from ..features.detect import Keypoints
from .base import N_FEATURES, Extractor, Features, limit


class SIFT(Extractor):
    """OpenCV SIFT keypoints and descriptors (RootSIFT off; L2-normalised like the nets).

    With a mask, ``n_features`` counts the keypoints inside it (``in_mask``, as ``dog+``: OpenCV keeps
    the strongest of the whole image and masks them afterwards, which leaves fewer; since session 19).
    ``detector``: a DoG prefix of :data:`~didymosnet.extractors.patchnet.DETECTORS` (``"dog"`` for the
    ``dog+sift`` preset): SIFT descriptors of that detector's keypoints, the control that tells a
    detector's gain from a descriptor's.
    """

    name = "sift"
    default_conf = {"n_features": N_FEATURES, "contrast_threshold": 0.04, "in_mask": True, "detector": None}

    def extract(self, img, mask=None):
        import cv2

        n = int(self.conf["n_features"])
        if self.conf["detector"] is not None:
            return self._on_keypoints(img, mask, n)
        all_then_mask = mask is not None and bool(self.conf["in_mask"])
        sift = cv2.SIFT_create(
            nfeatures=0 if all_then_mask else n, contrastThreshold=self.conf["contrast_threshold"], enable_precise_upscale=True
        )
        m = None if mask is None else (np.asarray(mask) != 0).astype(np.uint8)
        cvk, desc = sift.detectAndCompute(img, m)  # one pyramid (detect() then compute() builds it twice)
        if len(cvk) == 0 or desc is None:
            return self.empty()
        order = sorted(range(len(cvk)), key=lambda i: -cvk[i].response)[: n or None]  # stable, as before
        kp = Keypoints.from_cv([cvk[i] for i in order], "sift")
        desc = np.asarray(desc, np.float32)[order]
        desc /= np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
        return Features(kp, desc)

    def _on_keypoints(self, img, mask, n: int) -> Features:
        """SIFT descriptors (``cv2.SIFT.compute``) of the keypoints of a patch-net detector."""
        import cv2

        from ..features.detect import detect_sift
        from .patchnet import DETECTORS

        det, kw = DETECTORS[self.conf["detector"]]
        if det != "sift":
            raise UserError(f"the sift descriptor takes DoG keypoints; {self.conf['detector']!r} is a {det} detector")
        kp = limit(detect_sift(img, n, mask, **kw), n)
        if len(kp) == 0:
            return self.empty()
        sift = cv2.SIFT_create(contrastThreshold=self.conf["contrast_threshold"], enable_precise_upscale=True)
        cvk, desc = sift.compute(img, kp.to_cv())
        if desc is None or len(cvk) != len(kp):
            raise RuntimeError(f"cv2.SIFT.compute returned {0 if desc is None else len(cvk)} of {len(kp)} keypoints")
        desc = np.asarray(desc, np.float32)
        desc /= np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
        return Features(kp, desc)
