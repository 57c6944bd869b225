"""features stage: image reading, keypoint detection and patch cutting (no torch).

Shared by patches, eval, the engine and the CLI. Conventions (pixel centres, keypoint
scale η and angle) are documented in :mod:`didymosnet.features.detect` and
:mod:`didymosnet.features.cut`.
"""

from .cut import Pyramid, cut_keypoints, cut_patches
from .detect import PATCH_FACTOR, Keypoints, detect, detect_fast, detect_sift
from .io import list_images, read_frames, read_gray, read_gray_16, to_uint8

__all__ = [
    "Keypoints",
    "detect",
    "detect_sift",
    "detect_fast",
    "PATCH_FACTOR",
    "cut_patches",
    "cut_keypoints",
    "Pyramid",
    "read_gray",
    "read_gray_16",
    "read_frames",
    "list_images",
    "to_uint8",
]
