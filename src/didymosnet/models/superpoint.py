"""SuperPoint (DeTone, Malisiewicz & Rabinovich, CVPRW 2018), the dense detect-and-describe baseline
of the paper's Table 3.

Architecture (as the authors' released ``superpoint_v1.pth``, whose key names
``conv1a…convDb`` this module uses, so that file loads with ``strict=True``):

* shared VGG-style encoder: 3×3 convs 64-64 | pool | 64-64 | pool | 128-128 | pool | 128-128,
  ReLU after each, three 2×2 max-pools → an H/8 × W/8 × 128 map;
* detector head: 3×3 conv 128→256, ReLU, 1×1 conv 256→65; softmax over the 65 channels,
  drop the "no keypoint" dustbin, depth-to-space (8×8 cells) → H×W score map;
  NMS by max-pooling (radius ``nms_radius``), score threshold, border removal, top-k;
* descriptor head: 3×3 conv 128→256, ReLU, 1×1 conv 256→256, L2-normalised per cell;
  sampled at the keypoints by bilinear interpolation (``grid_sample``, align_corners=False,
  as in the reference implementation) and L2-normalised again.

No weights ship or are downloaded: :func:`load_weights` reads a user-supplied file. The
run time does not depend on the weights, so the benchmark uses a random initialisation.

Input: (B, 1, H, W) float in [0, 1], H and W multiples of 8. Keypoints are (x, y) pixels,
the centre of the top-left pixel at (0, 0).
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from ..errors import UserError

ENCODER = (
    ("conv1a", 1, 64),
    ("conv1b", 64, 64),
    ("conv2a", 64, 64),
    ("conv2b", 64, 64),
    ("conv3a", 64, 128),
    ("conv3b", 128, 128),
    ("conv4a", 128, 128),
    ("conv4b", 128, 128),
)
CELL = 8


def simple_nms(scores: torch.Tensor, radius: int) -> torch.Tensor:
    """Non-maximum suppression of a (B, H, W) score map within a (2r+1)² window (max-pool based,
    with the reference implementation's two suppression refinements)."""

    def pool(x):
        return F.max_pool2d(x, kernel_size=2 * radius + 1, stride=1, padding=radius)

    zeros = torch.zeros_like(scores)
    max_mask = scores == pool(scores)
    for _ in range(2):
        supp = pool(max_mask.float()) > 0
        supp_scores = torch.where(supp, zeros, scores)
        new_max = supp_scores == pool(supp_scores)
        max_mask = max_mask | (new_max & ~supp)
    return torch.where(max_mask, scores, zeros)


class SuperPoint(nn.Module):
    """SuperPoint; ``conf`` keys override :attr:`default_conf` (unknown keys are an error)."""

    default_conf = {"nms_radius": 4, "keypoint_threshold": 0.005, "max_keypoints": -1, "remove_borders": 4}

    def __init__(self, **conf) -> None:
        super().__init__()
        bad = set(conf) - set(self.default_conf)
        if bad:
            raise ValueError(f"unknown SuperPoint option(s) {sorted(bad)}; valid: {sorted(self.default_conf)}")
        self.conf = {**self.default_conf, **conf}
        for name, cin, cout in ENCODER:
            setattr(self, name, nn.Conv2d(cin, cout, 3, padding=1))
        self.convPa = nn.Conv2d(128, 256, 3, padding=1)
        self.convPb = nn.Conv2d(256, CELL * CELL + 1, 1)
        self.convDa = nn.Conv2d(128, 256, 3, padding=1)
        self.convDb = nn.Conv2d(256, 256, 1)

    def dense(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, 1, H, W) → score map (B, H, W) after softmax/depth-to-space, and the
        L2-normalised coarse descriptor map (B, 256, H/8, W/8)."""
        if image.ndim != 4 or image.shape[1] != 1 or image.shape[2] % CELL or image.shape[3] % CELL:
            raise ValueError(f"expected a (B, 1, H, W) image with H, W multiples of {CELL}, got {tuple(image.shape)}")
        x = image
        for i, (name, _, _) in enumerate(ENCODER):
            x = F.relu(getattr(self, name)(x))
            if i in (1, 3, 5):
                x = F.max_pool2d(x, 2, 2)
        logits = self.convPb(F.relu(self.convPa(x)))
        prob = F.softmax(logits, dim=1)[:, :-1]
        scores = F.pixel_shuffle(prob, CELL)[:, 0]  # (B, H, W)
        desc = self.convDb(F.relu(self.convDa(x)))
        return scores, F.normalize(desc, p=2, dim=1)

    def forward(self, image: torch.Tensor) -> list[dict[str, torch.Tensor]]:
        """Per image a dict: ``keypoints`` (N, 2) xy, ``scores`` (N,), ``descriptors`` (N, 256)."""
        scores, desc = self.dense(image)
        scores = simple_nms(scores, self.conf["nms_radius"])
        b, h, w = scores.shape
        out = []
        r = self.conf["remove_borders"]
        for i in range(b):
            s = scores[i]
            if r:
                s = s.clone()
                s[:r] = 0
                s[-r:] = 0
                s[:, :r] = 0
                s[:, -r:] = 0
            yx = torch.nonzero(s > self.conf["keypoint_threshold"])
            sc = s[yx[:, 0], yx[:, 1]]
            k = self.conf["max_keypoints"]
            if k is not None and k >= 0 and len(sc) > k:
                sc, idx = torch.topk(sc, k)
                yx = yx[idx]
            kp = yx.flip(1).float()
            out.append({"keypoints": kp, "scores": sc, "descriptors": sample_descriptors(kp, desc[i : i + 1])})
        return out


def sample_descriptors(keypoints: torch.Tensor, desc: torch.Tensor, cell: int = CELL) -> torch.Tensor:
    """Bilinearly sample a (1, D, H/8, W/8) map at (N, 2) pixel keypoints → (N, D) unit vectors.

    Pixel x maps to the normalised coordinate of the reference implementation:
    (x − cell/2 + 0.5) / (W·cell − cell/2 − 0.5) · 2 − 1 (align_corners=False)."""
    _, d, hc, wc = desc.shape
    if len(keypoints) == 0:
        return desc.new_zeros((0, d))
    kp = keypoints - cell / 2 + 0.5
    kp = kp / kp.new_tensor([wc * cell - cell / 2 - 0.5, hc * cell - cell / 2 - 0.5])
    grid = (kp * 2 - 1).view(1, 1, -1, 2)
    s = F.grid_sample(desc, grid, mode="bilinear", align_corners=False)
    return F.normalize(s.view(d, -1).t(), p=2, dim=1)


def load_weights(model: SuperPoint, path) -> SuperPoint:
    """Load ``superpoint_v1.pth``-style weights (a state dict with keys conv1a.weight … convDb.bias)
    strictly; UserError for a missing/unreadable file or mismatched keys/shapes."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"SuperPoint weights not found: {path}")
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise UserError(f"cannot read SuperPoint weights {path}: {type(e).__name__}") from None
    if isinstance(sd, dict) and "state_dict" in sd and isinstance(sd["state_dict"], dict):
        sd = sd["state_dict"]
    if not isinstance(sd, dict):
        raise UserError(f"{path}: expected a state dict")
    sd = {k[7:] if k.startswith("module.") else k: v for k, v in sd.items()}
    try:
        model.load_state_dict(sd, strict=True)
    except RuntimeError as e:
        raise UserError(f"{path}: not SuperPoint weights: {str(e).splitlines()[0][:160]}") from None
    return model.eval()
