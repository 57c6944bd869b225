"""Metric functions shared by training (validation) and evaluation; numpy only.

* :func:`fpr95` — false positive rate at 95 % true-positive recall (patch matching,
  paper "Patch Matching"; Brown et al. 2010 protocol).
* :func:`pose_auc` — area under the cumulative pose-error curve up to a threshold.
* :func:`sample_eval_pairs`, :func:`pair_distances` — the patch-matching protocol's pairs and
  their descriptor distances (training validation and the Table 1 benchmark both use them).
"""

from __future__ import annotations

import numpy as np


def fpr95(distances, labels, recall: float = 0.95) -> float:
    """FPR at ``recall`` TPR, in [0, 1], for pair ``distances`` (smaller = more similar).

    ``labels`` is 1 for matching pairs, 0 for non-matching. The threshold is the
    smallest distance τ such that at least ``recall`` of the positives have
    distance ≤ τ, i.e. the ⌈recall·P⌉-th smallest positive distance; the FPR is
    the fraction of negatives with distance ≤ τ (ties count as accepted).
    """
    d = np.asarray(distances, dtype=np.float64).ravel()
    y = np.asarray(labels).ravel().astype(bool)
    if d.shape != y.shape:
        raise ValueError(f"distances {d.shape} and labels {y.shape} differ in shape")
    pos, neg = np.sort(d[y]), d[~y]
    if len(pos) == 0 or len(neg) == 0:
        raise ValueError("fpr95 needs at least one positive and one negative pair")
    k = int(np.ceil(recall * len(pos) - 1e-9))
    thr = pos[max(k, 1) - 1]
    return float(np.mean(neg <= thr))


def pose_auc(errors_deg, thresholds=(5.0, 10.0, 20.0)) -> list[float]:
    """AUC (in [0, 1]) of the cumulative error curve integrated up to each threshold.

    The standard definition (SuperGlue / LightGlue / AstroVision): sort the
    errors, the recall curve steps to i/N at the i-th error, start at (0, 0),
    integrate with the trapezoid rule up to the threshold and divide by it.
    Failures should be passed as a large error (e.g. 180°).
    """
    e = np.sort(np.asarray(errors_deg, dtype=np.float64).ravel())
    if len(e) == 0:
        return [0.0 for _ in thresholds]
    recall = (np.arange(len(e)) + 1) / len(e)
    e = np.concatenate([[0.0], e])
    recall = np.concatenate([[0.0], recall])
    aucs = []
    for t in thresholds:
        last = np.searchsorted(e, t)
        r = np.concatenate([recall[:last], [recall[last - 1]]])
        x = np.concatenate([e[:last], [t]])
        aucs.append(float(np.trapezoid(r, x) / t))
    return aucs


def sample_eval_pairs(
    track: np.ndarray, n_pairs: int, seed: int = 0, perspective_fn=None, max_perspective: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n_pairs`` matching and ``n_pairs`` non-matching patch index pairs, fixed by ``seed``.

    Positives: two distinct patches of one track (within ``max_perspective`` if
    given); negatives: two patches of different tracks. Returns (i, j, label)
    arrays of length ≤ 2·n_pairs (fewer positives if the data has fewer).
    """
    rng = np.random.default_rng(seed)
    track = np.asarray(track)
    order = np.argsort(track, kind="stable")
    t = track[order]
    starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]]) if len(t) else np.zeros(0, np.int64)
    sizes = np.diff(np.r_[starts, len(t)])
    multi = np.flatnonzero(sizes >= 2)
    if len(multi) == 0:
        from .errors import UserError  # a ValueError: one line at the CLI

        raise UserError("no track has two patches: cannot form positive pairs (too few patches for validation or evaluation)")
    pi, pj = [], []
    for _ in range(8):  # redraw those rejected by the perspective limit
        need = n_pairs - sum(len(x) for x in pi)
        if need <= 0:
            break
        k = rng.choice(multi, size=need)
        a = rng.integers(0, sizes[k])
        b = (a + rng.integers(1, sizes[k])) % sizes[k]
        i, j = order[starts[k] + a], order[starts[k] + b]
        if perspective_fn is not None and max_perspective is not None:
            ok = perspective_fn(i, j) <= max_perspective
            i, j = i[ok], j[ok]
        pi.append(i)
        pj.append(j)
    pi, pj = np.concatenate(pi)[:n_pairs], np.concatenate(pj)[:n_pairs]
    ni = rng.integers(0, len(track), size=2 * n_pairs)
    nj = rng.integers(0, len(track), size=2 * n_pairs)
    keep = track[ni] != track[nj]
    ni, nj = ni[keep][:n_pairs], nj[keep][:n_pairs]
    i = np.concatenate([pi, ni])
    j = np.concatenate([pj, nj])
    lab = np.concatenate([np.ones(len(pi), np.int8), np.zeros(len(ni), np.int8)])
    return i, j, lab


def pair_distances(desc: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """‖desc_i − desc_j‖ (for {−1, +1} descriptors this is monotonic in Hamming)."""
    return np.linalg.norm(desc[i] - desc[j], axis=1)
