"""Image pair selection by relative perspective change (paper, "Training Details").

The perspective change between two images is the rotation angle between their
body→camera orientations, ``angle(R_B R_Aᵀ)`` in degrees (Driver et al. 2022,
AstroVision); pairs above ``max_perspective`` (default 60°) are not used.
"""

from __future__ import annotations

import numpy as np


def perspective_matrix(rotations) -> np.ndarray:
    """(M, M) pairwise perspective change in degrees for (M, 3, 3) body→camera rotations."""
    R = np.asarray(rotations, np.float64).reshape(-1, 3, 3)
    # trace(R_i R_jᵀ) = sum of the elementwise product
    tr = np.einsum("iab,jab->ij", R, R)
    return np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))


def select_pairs(
    rotations, max_perspective: float = 60.0, min_perspective: float = 0.0, max_pairs: int | None = None, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Unordered image pairs (i < j) with ``min ≤ perspective change ≤ max`` degrees.

    ``rotations``: (M, 3, 3). ``max_pairs``: keep a random subset of that many (seeded).
    Returns (pairs (P, 2) int64 indices into ``rotations``, angles (P,) degrees), sorted.
    """
    ang = perspective_matrix(rotations)
    i, j = np.triu_indices(len(ang), 1)
    a = ang[i, j]
    ok = (a <= max_perspective) & (a >= min_perspective)
    pairs, a = np.stack([i[ok], j[ok]], 1).astype(np.int64), a[ok]
    if max_pairs is not None and len(pairs) > max_pairs:
        sel = np.sort(np.random.default_rng(seed).choice(len(pairs), int(max_pairs), replace=False))
        pairs, a = pairs[sel], a[sel]
    return pairs, a
