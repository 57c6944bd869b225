"""Argument types shared by the commands: numbers checked at the boundary, one line on misuse.

Each returns an ``argparse`` type callable; argparse turns its ``ArgumentTypeError`` into the
usual usage line plus ``error: argument --x: ...`` with exit status 2.
"""

from __future__ import annotations

import argparse
import math


def _num(kind, lo=None, hi=None, lo_open=False, hi_open=False, what=""):
    def parse(s: str):
        try:
            v = kind(s)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, got {s!r}") from None
        if isinstance(v, float) and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {s!r}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '≥'} {lo}{what}, got {s!r}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise argparse.ArgumentTypeError(f"must be {'<' if hi_open else '≤'} {hi}{what}, got {s!r}")
        return v

    parse.__name__ = f"{kind.__name__}_checked"
    return parse


def positive_int(s: str) -> int:
    """An integer ≥ 1 (feature counts, sizes, counts of images)."""
    return _num(int, 1)(s)


def nonneg_int(s: str) -> int:
    """An integer ≥ 0 (0 = all, where the help says so)."""
    return _num(int, 0)(s)


def positive_float(s: str) -> float:
    """A finite number > 0 (pixels, focal lengths, thresholds)."""
    return _num(float, 0.0, lo_open=True)(s)


def ratio(s: str) -> float:
    """Lowe's ratio threshold in (0, 1]."""
    return _num(float, 0.0, 1.0, lo_open=True)(s)


def unit_interval(s: str) -> float:
    """A fraction in [0, 1] (overlaps, shares)."""
    return _num(float, 0.0, 1.0)(s)


def angle_deg(s: str) -> float:
    """An angle in degrees in (0, 180]."""
    return _num(float, 0.0, 180.0, lo_open=True)(s)


def max_side(s: str) -> int:
    """Detection size cap in pixels (≥ 64)."""
    return _num(int, 64, what=" px")(s)


def image_size(s: str) -> int:
    """A rendered image side in pixels, 16 … 8192."""
    return _num(int, 16, 8192, what=" px")(s)


def fov_deg(s: str) -> float:
    """A camera field of view in degrees, (0, 170]."""
    return _num(float, 0.0, 170.0, lo_open=True)(s)


def default_of(obj, name: str):
    """The library default of parameter or dataclass field ``name`` of ``obj``: every CLI default
    is read from the library, so the two cannot drift apart."""
    import dataclasses
    import inspect

    if dataclasses.is_dataclass(obj):
        return {f.name: f.default for f in dataclasses.fields(obj)}[name]
    return inspect.signature(obj).parameters[name].default


WEIGHTS_HELP = (
    "weights for dog+MODEL / fast+MODEL: a file or pretrained:NAME (default: the shipped file of the user tools, "
    "pretrained:didymosnet_universal_v6 for didymosnet, pretrained:didymosnet_pmp_universal for didymosnet_pmp, else "
    "MODEL.pt; pretrained:didymosnet = the Bennu-only net)"
)
MASK_HELP = (
    "mask image (nonzero = use), 'tag' (the built-in TAGSAM arm mask) or 'none'; default: 'tag' for "
    "the bundled TAG data, else none (the same rule in extract, match-images and track)"
)


def resolve_mask(spec, inputs):
    """``--mask`` as given, else the one default rule (:func:`didymosnet.features.masks.default_mask_for`)."""
    from ..features.masks import default_mask_for

    return spec if spec is not None else default_mask_for(inputs)
