"""Training losses (paper, "Network Architecture"; HyNet, Tian et al. 2020; SOSNet, Tian et al. 2019).

Notation: a batch holds P matching pairs (d_k, d'_k), k = 1..P, unit descriptors
(P, D). For binary-descriptor models d = b/‖b‖ = b/√D with b = sign(x), so
‖d − d'‖ = 2·√Hamming(b, b')/√D (the normalised Hamming distance).

* :func:`hybrid_triplet_loss` — L_triplet with s_H(d, d') = (α(1 − dᵀd') + ‖d − d'‖)/Z,
  margin m = 1.2, α = 2, and the two-sided hardest in-batch negative.
* :func:`sos_regularizer` — R_SOS over the k = 8 nearest neighbours.
* :func:`l2_regularizer` — R_L2 on the pre-normalisation norms ‖x‖.
* :func:`total_loss` — L = L_triplet + R_SOS + γ·R_L2, γ = 0.1.
* :func:`distillation_loss` — (ours, docs/training.md) the student's pairwise distances on the
  batch follow those a float teacher implies.

Z: we read "Z ensures the gradient has a maximum magnitude of 1" as the
gradient of s_H with respect to the angle θ between the unit descriptors:
s_H·Z = α(1 − cos θ) + 2 sin(θ/2), so Z = max_θ (α sin θ + cos(θ/2)) (≈ 2.736
for α = 2), computed by :func:`hybrid_normaliser`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

MARGIN = 1.2
ALPHA = 2.0
SOS_K = 8
GAMMA_L2 = 0.1


def hybrid_normaliser(alpha: float = ALPHA) -> float:
    """Z = max over θ ∈ [0, π] of d/dθ [α(1 − cos θ) + 2 sin(θ/2)]."""
    theta = torch.linspace(0, math.pi, 200001, dtype=torch.float64)
    return float((alpha * torch.sin(theta) + torch.cos(theta / 2)).max())


_Z_CACHE: dict[float, float] = {}


def _z(alpha: float) -> float:
    if alpha not in _Z_CACHE:
        _Z_CACHE[alpha] = hybrid_normaliser(alpha)
    return _Z_CACHE[alpha]


def pairwise_l2(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """‖a_i − b_j‖ for unit-ish descriptors, (P, Q), via the dot product (stable sqrt)."""
    d2 = (a.pow(2).sum(1, keepdim=True) + b.pow(2).sum(1)[None] - 2.0 * a @ b.t()).clamp_min(0.0)
    return torch.sqrt(d2 + eps)


def hybrid_similarity(d0: torch.Tensor, d1: torch.Tensor, alpha: float = ALPHA) -> torch.Tensor:
    """s_H(d, d') row-wise for (P, D) unit descriptors; a *distance* (0 for identical)."""
    dot = (d0 * d1).sum(1)
    l2 = torch.sqrt((d0 - d1).pow(2).sum(1) + 1e-12)
    return (alpha * (1.0 - dot) + l2) / _z(alpha)


@dataclass
class HardNegatives:
    """Hardest negatives per pair: the negative pair is (neg0[k], neg1[k])."""

    neg0: torch.Tensor  # (P, D)
    neg1: torch.Tensor  # (P, D)
    anchor_side: torch.Tensor  # (P,) bool: True when the negative replaces d_k (d_k^∨, d'_k)
    index: torch.Tensor  # (P,) index into cat([d, d']) of the chosen negative descriptor


def hardest_negatives(d0: torch.Tensor, d1: torch.Tensor) -> HardNegatives:
    """Two-sided hardest in-batch negative (paper Eq. for d_k^−, d'_k^−).

    d_k^∨  = argmin over B∖{d'_k, d_k} of ‖· − d'_k‖ (nearest non-matching to d'_k),
    d'_k^∨ = argmin over B∖{d_k, d'_k} of ‖d_k − ·‖ (nearest non-matching to d_k),
    with B = {d_j} ∪ {d'_j}; the matching partner is excluded since it is not a
    negative. The pair keeps whichever side is closer.
    """
    p = d0.shape[0]
    allb = torch.cat([d0, d1], 0)  # (2P, D)
    dist_to_d1 = pairwise_l2(d1, allb)  # (P, 2P): ‖d'_k − b‖
    dist_to_d0 = pairwise_l2(d0, allb)  # (P, 2P): ‖d_k − b‖
    idx = torch.arange(p, device=d0.device)
    big = torch.finfo(dist_to_d0.dtype).max / 4
    mask = torch.zeros(p, 2 * p, dtype=torch.bool, device=d0.device)
    mask[idx, idx] = True
    mask[idx, idx + p] = True
    dist_to_d1 = dist_to_d1.masked_fill(mask, big)
    dist_to_d0 = dist_to_d0.masked_fill(mask, big)
    v1, i1 = dist_to_d1.min(1)  # d_k^∨ (nearest to d'_k)
    v0, i0 = dist_to_d0.min(1)  # d'_k^∨ (nearest to d_k)
    anchor_side = v1 < v0
    neg_idx = torch.where(anchor_side, i1, i0)
    neg = allb[neg_idx]
    neg0 = torch.where(anchor_side[:, None], neg, d0)
    neg1 = torch.where(anchor_side[:, None], d1, neg)
    return HardNegatives(neg0, neg1, anchor_side, neg_idx)


def hybrid_triplet_loss(d0: torch.Tensor, d1: torch.Tensor, margin: float = MARGIN, alpha: float = ALPHA) -> torch.Tensor:
    """L_triplet = mean_k max(0, m + s_H(d_k, d'_k) − s_H(d_k^−, d'_k^−))."""
    hn = hardest_negatives(d0, d1)
    pos = hybrid_similarity(d0, d1, alpha)
    neg = hybrid_similarity(hn.neg0, hn.neg1, alpha)
    return torch.clamp(margin + pos - neg, min=0.0).mean()


def knn_mask(d: torch.Tensor, k: int = SOS_K) -> torch.Tensor:
    """(P, P) bool: [i, j] True when d_j is one of the k nearest neighbours of d_i (j ≠ i)."""
    dist = pairwise_l2(d, d)
    dist = dist.fill_diagonal_(float("inf"))
    k = min(k, d.shape[0] - 1)
    nn_idx = dist.topk(k, dim=1, largest=False).indices
    mask = torch.zeros_like(dist, dtype=torch.bool)
    mask.scatter_(1, nn_idx, True)
    return mask


def sos_regularizer(d0: torch.Tensor, d1: torch.Tensor, k: int = SOS_K) -> torch.Tensor:
    """R_SOS = mean_k ( Σ_{(l,l') ∈ Z_k} (‖d_k − d_l‖ − ‖d'_k − d'_l‖)² )^{1/2}.

    Z_k = {l ≠ k : d_l ∈ kNN(d_k) or d'_l ∈ kNN(d'_k)}, the kNN taken within
    each side of the batch (SOSNet), excluding the descriptor itself.
    """
    with torch.no_grad():
        z = knn_mask(d0, k) | knn_mask(d1, k)
    diff = (pairwise_l2(d0, d0) - pairwise_l2(d1, d1)).pow(2)
    s = (diff * z).sum(1)
    return torch.sqrt(s + 1e-12).mean()


def l2_regularizer(x0: torch.Tensor, x1: torch.Tensor) -> torch.Tensor:
    """R_L2 = mean_k (‖x_k‖ − ‖x'_k‖)² on pre-normalisation descriptors (P, D)."""
    return (x0.norm(dim=1) - x1.norm(dim=1)).pow(2).mean()


def normalized_hamming_distance(b0: torch.Tensor, b1: torch.Tensor) -> torch.Tensor:
    """2·√Hamming(b, b')/√D for {−1, +1} rows (equals ‖b/‖b‖ − b'/‖b'‖‖)."""
    ham = (b0 != b1).sum(1).to(torch.float64)
    return 2.0 * torch.sqrt(ham) / math.sqrt(b0.shape[1])


def total_loss(
    desc0,
    desc1,
    raw0,
    raw1,
    binary: bool,
    gamma: float = GAMMA_L2,
    margin: float = MARGIN,
    alpha: float = ALPHA,
    sos_k: int = SOS_K,
) -> dict:
    """L = L_triplet + R_SOS + γ·R_L2 for a batch of P pairs; returns the terms and ``loss``.

    ``desc*`` are the model outputs: unit vectors (float models) or {−1, +1}
    (binary models, normalised here to b/√D; R_L2 = 0 since ‖b‖ = √D).
    """
    if binary:
        scale = 1.0 / math.sqrt(desc0.shape[1])
        d0, d1 = desc0 * scale, desc1 * scale
        rl2 = desc0.new_zeros(())
    else:
        d0, d1 = desc0, desc1
        rl2 = l2_regularizer(raw0, raw1)
    trip = hybrid_triplet_loss(d0, d1, margin, alpha)
    sos = sos_regularizer(d0, d1, sos_k)
    return {"loss": trip + sos + gamma * rl2, "triplet": trip, "sos": sos, "l2": rl2}


def teacher_target_distance(t: torch.Tensor, binary: bool) -> torch.Tensor:
    """(M, M) target distances from unit teacher descriptors ``t`` (M, Dt).

    Float student: the teacher's own ‖t_i − t_j‖. Binary student: 2·√(θ_ij/π), the
    normalised Hamming distance 2·√(H/D) that SimHash (sign of a random Gaussian
    projection, Charikar 2002) gives in expectation, since E[H/D] = θ/π for the angle θ
    between t_i and t_j. A binary student that matches it does at least as well as SimHash.
    """
    cos = (t @ t.t()).clamp(-1.0, 1.0)
    if not binary:
        return torch.sqrt((2.0 - 2.0 * cos).clamp_min(0.0) + 1e-12)
    theta = torch.arccos(cos * (1 - 1e-6))
    return 2.0 * torch.sqrt(theta / math.pi + 1e-12)


def distillation_loss(desc: torch.Tensor, teacher: torch.Tensor, binary: bool) -> torch.Tensor:
    """Mean over the batch's i < j of (‖d_i − d_j‖ − target_ij)², target from :func:`teacher_target_distance`.

    ``desc`` (M, D): student outputs, unit (float) or {−1, +1} (binary, normalised here to
    b/√D, so ‖d_i − d_j‖ = 2·√(H/D)); ``teacher`` (M, Dt): unit float descriptors of the same
    M patches. The sign's EDE backward carries the gradient into the binary student.
    """
    d = desc * (1.0 / math.sqrt(desc.shape[1])) if binary else desc
    ds = pairwise_l2(d, d)
    with torch.no_grad():
        tgt = teacher_target_distance(teacher.to(ds.dtype), binary)
    iu = torch.triu_indices(d.shape[0], d.shape[0], 1, device=d.device)
    return (ds[iu[0], iu[1]] - tgt[iu[0], iu[1]]).pow(2).mean()
