"""``dog+MODEL`` / ``fast+MODEL``: detect, cut 32×32 patches, describe with a zoo net."""

from __future__ import annotations

import numpy as np

from ..errors import UserError
from ..features.cut import cut_keypoints
from ..features.detect import detect_fast, detect_sift
from .base import N_FEATURES, Extractor, Features, limit
from .describer import load_describer

#: name prefix → (features.detect detector, its options). ``dog`` (since session 16): DoG from
#: octave 0 where that alone finds the requested count (large frames), else exactly the full
#: pyramid of OpenCV and the paper, from the image upsampled 2× (``first_octave="auto"``; on the
#: 384 px stereo renders and the 400 px TAG frames it is the full pyramid; docs/engine.md,
#: "Session 16"). ``dogf``: always the full pyramid (``dog`` until session 15). ``dog0``: always
#: octave 0 (about 4× faster detection, other keypoints). ``doga``: the same as ``dog`` (its name
#: from session 11 to 15, kept for old commands).
DETECTORS = {
    "dog": ("sift", {"first_octave": "auto"}),
    "dogf": ("sift", {}),
    "dog0": ("sift", {"first_octave": 0}),
    "doga": ("sift", {"first_octave": "auto"}),
    "fast": ("fast", {}),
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
            raise UserError(f"unknown detector {det!r} in {name!r}; use dog+MODEL, dogf+MODEL, dog0+MODEL or fast+MODEL")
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
