"""Image masks: a mask file (nonzero = use), the built-in TAGSAM arm mask of the bundled TAG
sequence, and the one default-mask rule of the commands. Masks are (H, W) uint8, 255 = use."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserError
from .io import read_gray


# OSIRIS-REx SamCam TAG sequence (400×400): the TAGSAM head and arm, lower left of the view.
# Polygon (x, y) in pixels of a 400×400 frame, drawn with a ~10 px margin around the arm.
TAG_ARM_POLYGON = np.array(
    [(112, 140), (252, 138), (318, 196), (318, 312), (262, 372), (250, 400), (148, 400), (148, 262), (112, 232)], np.int32
)


def tag_mask(shape=(400, 400)) -> np.ndarray:
    """Default mask of the bundled TAG sequence: 255 = use, 0 = TAGSAM arm (scaled to ``shape``)."""
    import cv2

    h, w = shape
    m = np.full((h, w), 255, np.uint8)
    poly = (TAG_ARM_POLYGON * np.array([w / 400.0, h / 400.0])).round().astype(np.int32)
    cv2.fillPoly(m, [poly], 0)
    return m


def default_mask_for(inputs) -> str | None:
    """The mask rule of every command (``extract``, ``match-images``, ``track``): "tag" (the
    built-in TAGSAM arm mask) for the bundled TAG data (an ``orex_tag*`` folder or
    ``ocams_tag.gif``), else None. ``--mask none`` turns it off."""
    s = [str(x) for x in ([inputs] if isinstance(inputs, (str, Path)) else inputs)]
    if any("ocams_tag" in x or "orex_tag" in x for x in s):
        return "tag"
    return None


def check_mask(spec) -> None:
    """Before the work: a mask file ``spec`` (not None / "none" / "tag") exists and reads as an image
    (one UserError line; else every image would fail on it separately)."""
    if spec is None or spec in ("none", "tag"):
        return
    if not Path(spec).is_file():
        raise UserError(f"mask {spec}: no such file (give an image file, 'tag' or 'none')")
    read_gray(spec)


def load_mask(spec: str | None, shape) -> np.ndarray | None:
    """``None`` / "none" → no mask; "tag" → :func:`tag_mask`; else an image file (nonzero = use)."""
    if spec is None or spec == "none":
        return None
    if spec == "tag":
        return tag_mask(shape)
    m = read_gray(spec)
    if m.shape != tuple(shape):
        raise UserError(f"mask {spec} is {m.shape[1]}×{m.shape[0]} px but the images are {shape[1]}×{shape[0]}")
    return np.where(m > 0, 255, 0).astype(np.uint8)
