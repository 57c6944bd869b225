"""Patch-matching validation: FPR95 on fixed positive/negative pairs of a patch dataset.

The protocol (pairs, distances, FPR95) lives in :mod:`didymosnet.metrics`, shared with ``eval``."""

from __future__ import annotations

import numpy as np
import torch

from ..metrics import fpr95, pair_distances
from ..models import prepare_patches


@torch.no_grad()
def describe(model, patches: np.ndarray, batch: int = 2048, device=None) -> np.ndarray:
    """Descriptors (N, D) float32 of uint8 patches (N, 32, 32) with ``model`` in eval mode."""
    was = model.training
    model.eval()
    device = device or next(model.parameters()).device
    out = []
    for s in range(0, len(patches), batch):
        x = prepare_patches(patches[s : s + batch]).to(device)
        out.append(model(x).float().cpu().numpy())
    model.train(was)
    if not out:
        return np.zeros((0, model.dim), np.float32)
    return np.concatenate(out)


# A run is "collapsed" when fewer than this share of its validation descriptors are distinct.
COLLAPSE_DISTINCT = 0.5


def descriptor_health(desc: np.ndarray, binary: bool) -> dict:
    """Collapse statistics of descriptors (N, D).

    ``distinct``: share of distinct rows (binary: distinct bit strings; float: distinct after
    rounding to 1e-3). ``bit_balance`` (binary only, else NaN): mean over bits of
    1 − |2p − 1|, p the share of +1; 1 = every bit splits the patches evenly, 0 = constant bits.
    ``collapsed``: distinct < :data:`COLLAPSE_DISTINCT`.
    """
    desc = np.asarray(desc)
    if len(desc) == 0:
        return {"distinct": float("nan"), "bit_balance": float("nan"), "collapsed": False}
    if binary:
        bits = desc >= 0
        distinct = len(np.unique(np.packbits(bits, axis=1), axis=0)) / len(desc)
        balance = float(np.mean(1.0 - np.abs(2.0 * bits.mean(0) - 1.0)))
    else:
        distinct = len(np.unique(np.round(desc, 3), axis=0)) / len(desc)
        balance = float("nan")
    return {"distinct": float(distinct), "bit_balance": balance, "collapsed": bool(distinct < COLLAPSE_DISTINCT)}


def validate(model, get_patches, i, j, labels, device=None) -> dict:
    """{"fpr95": percent, "distinct", "bit_balance", "collapsed"} of ``model`` on pairs (i, j, labels).

    ``get_patches(idx)`` returns uint8 patches (len(idx), 32, 32)."""
    uniq, inv = np.unique(np.concatenate([i, j]), return_inverse=True)
    desc = describe(model, get_patches(uniq), device=device)
    d = pair_distances(desc, inv[: len(i)], inv[len(i) :])
    out = {"fpr95": 100.0 * fpr95(d, labels)}
    out.update(descriptor_health(desc, bool(getattr(model, "binary_descriptor", False))))
    return out


def validate_fpr95(model, get_patches, i, j, labels, device=None) -> float:
    """FPR95 (percent) of ``model`` on pairs (i, j, labels); ``get_patches(idx)`` returns uint8 patches."""
    return validate(model, get_patches, i, j, labels, device=device)["fpr95"]
