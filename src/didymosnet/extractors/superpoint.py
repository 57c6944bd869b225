"""``superpoint``: SuperPoint (DeTone et al. 2018) with a user-supplied weights file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..features.detect import Keypoints
from ..outputs import file_sha16
from .base import N_FEATURES, Extractor, Features, Unavailable


class SuperPointExtractor(Extractor):
    """SuperPoint; needs ``weights`` (the authors' ``superpoint_v1.pth``, loaded by
    :func:`didymosnet.models.superpoint.load_weights`). Descriptors (N, 256) float32, unit L2."""

    name = "superpoint"
    dim = 256
    default_conf = {"n_features": N_FEATURES, "weights": None, "nms_radius": 4, "keypoint_threshold": 0.005}

    def __init__(self, name: str | None = None, **conf) -> None:
        super().__init__(name, **conf)
        if not self.conf["weights"]:
            raise Unavailable(
                "superpoint needs a weights file (--superpoint-weights); no genuine SuperPoint "
                "weights ship with didymosnet or can be downloaded here"
            )
        from ..models.superpoint import SuperPoint, load_weights

        net = SuperPoint(
            nms_radius=self.conf["nms_radius"],
            keypoint_threshold=self.conf["keypoint_threshold"],
            max_keypoints=self.conf["n_features"],
        )
        self.weights = Path(self.conf["weights"])
        if not self.weights.is_file():
            raise Unavailable(f"SuperPoint weights not found: {self.weights}")
        self.net = load_weights(net, self.weights)

    @property
    def version(self) -> str:
        return "superpoint:" + file_sha16(self.weights)

    def extract(self, img, mask=None):
        import torch

        h, w = img.shape
        H, W = -(-h // 8) * 8, -(-w // 8) * 8
        pad = np.zeros((H, W), np.uint8)
        pad[:h, :w] = img
        with torch.inference_mode():
            out = self.net(torch.from_numpy(pad).float()[None, None] / 255.0)[0]
        xy = out["keypoints"].numpy()
        keep = (xy[:, 0] < w) & (xy[:, 1] < h)
        if mask is not None:
            m = np.asarray(mask) != 0
            keep &= m[xy[:, 1].astype(int).clip(0, h - 1), xy[:, 0].astype(int).clip(0, w - 1)]
        xy, sc, d = xy[keep], out["scores"].numpy()[keep], out["descriptors"].numpy()[keep]
        n = len(xy)
        kp = Keypoints(xy, np.ones(n), np.zeros(n), sc, np.zeros(n), "sift")
        return Features(kp, d.astype(np.float32))
