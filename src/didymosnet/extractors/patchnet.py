"""``dog+MODEL`` / ``fast+MODEL``: detect, cut 32×32 patches, describe with a zoo net."""

from __future__ import annotations

import numpy as np

from ..errors import UserError
from ..features.cut import cut_keypoints
from ..features.detect import detect_fast, detect_sift
from .base import N_FEATURES, Extractor, Features, limit
from .describer import load_describer

#: name prefix → (features.detect detector, its options). The patches are cut with a replicated
#: border (features.cut), so our detectors need not leave ORB's 31 px margin or stop at OpenCV's
#: contrast thresholds; since session 19 (docs/features.md, "Detectors"):
#:
#: * ``dog``: DoG from octave 0 where that alone finds the requested count (large frames), else the
#:   full pyramid of OpenCV and the paper (``first_octave="auto"``, session 16); where OpenCV's
#:   contrast threshold 0.04 leaves fewer keypoints than requested (the 400 px TAG frames with the
#:   arm masked: 917–1,597 of 2,000), the full pyramid again at threshold 0.02 (``fill_contrast``);
#:   the count is taken inside the mask (``in_mask``; OpenCV counts masked-out keypoints too).
#:   Without a mask, where the count is filled, the keypoints are those of session 16's ``dog``.
#: * ``dogf``: always OpenCV's full pyramid at its own threshold (the paper's DoG; ``dog`` until
#:   session 15). ``dog0``: always octave 0 (about 4× faster, other keypoints). ``doga``: the
#:   session 11–15 name of ``dog``'s octave rule, without the contrast fill.
#: * ``fast``: ORB's FAST pyramid with a 16 px border (ORB: 31); where ORB's FAST threshold 20 leaves
#:   fewer keypoints than requested (~1,620 of 2,000 on the masked TAG frames), again at threshold 10.
#: * ``fasto``: exactly ORB's detection (the paper's FAST+± protocol; Table 2).
DETECTORS = {
    "dog": ("sift", {"first_octave": "auto", "fill_contrast": 0.02, "in_mask": True}),
    "dogf": ("sift", {}),
    "dog0": ("sift", {"first_octave": 0}),
    "doga": ("sift", {"first_octave": "auto"}),
    "fast": ("fast", {"edge_threshold": 16, "fill_threshold": 10}),
    "fasto": ("fast", {}),
}


class PatchNet(Extractor):
    """Detect-then-describe with a zoo model: DoG (16η) or FAST (31η) patches → 32×32 → network
    (:func:`~didymosnet.extractors.describer.load_describer`).

    Options: ``weights`` (a weights file; None = the shipped pretrained weights),
    ``backend`` ("engine": the bit-packed runtime, "torch": PyTorch FP32; default engine for
    models with binary layers), ``threads`` (engine threads), ``batch`` (torch batch),
    ``allow_random`` (random weights when none are shipped: benchmarks only).
    """

    default_conf = {
        "n_features": N_FEATURES,
        "weights": None,
        "backend": None,
        "threads": None,
        "batch": 4096,
        "allow_random": False,
    }

    def __init__(self, name: str, **conf) -> None:
        super().__init__(name, **conf)
        det, _, model = name.partition("+")
        if det not in DETECTORS:
            valid = ", ".join(f"{d}+MODEL" for d in DETECTORS)
            raise UserError(f"unknown detector {det!r} in {name!r}; use one of {valid}")
        self.detector, self._det_kw = DETECTORS[det]
        self.model_name = model
        c = self.conf
        self.describer = load_describer(model, c["weights"], c["backend"], c["threads"], c["allow_random"], batch=int(c["batch"]))
        self.binary, self.dim = self.describer.binary, self.describer.dim
        self.backend, self.weights, self.net = self.describer.backend, self.describer.weights, self.describer.net

    @property
    def version(self) -> str:
        return self.describer.version

    def describe(self, patches: np.ndarray) -> np.ndarray:
        """(N, 32, 32) uint8 patches → descriptors (N, D) float32 or (N, D/8) uint8."""
        return self.describer.describe(patches)

    def extract(self, img, mask=None):
        n = self.conf["n_features"]
        kp = (detect_sift if self.detector == "sift" else detect_fast)(img, n, mask, **self._det_kw)
        kp = limit(kp, n)
        if len(kp) == 0:
            return self.empty()
        return Features(kp, self.describe(cut_keypoints(img, kp)))
