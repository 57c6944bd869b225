"""Metric functions shared by training (validation) and evaluation; numpy only.

* :func:`fpr95` — false positive rate at 95 % true-positive recall (patch matching,
  paper "Patch Matching"; Brown et al. 2010 protocol).
* :func:`pose_auc` — area under the cumulative pose-error curve up to a threshold.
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
