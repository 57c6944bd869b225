"""Mutual-nearest-neighbour matching of descriptors (torch-free; shared by eval, CLI and engine).

:func:`match_mutual_nn` dispatches on dtype:

* ``uint8`` (N, B) packed bits (B a multiple of 8 bytes, e.g. 32 for 256-bit DidymosNet±):
  Hamming distance = popcount(a XOR b), computed by a numba kernel with the hardware
  popcount over uint64 words, one pass that keeps each row's best/second-best and each
  column's best (no N0×N1 matrix is stored). (faiss ``IndexBinaryFlat`` was measured
  slower here, see docs/engine.md, so faiss is not a dependency.)
* float (N, D): Euclidean distance, from BLAS sgemm ‖a‖² + ‖b‖² − 2·a·bᵀ over blocks of
  ``ROW_BLOCK`` rows and a fused numba pass for the row/column minima of each block.

Ties go to the lowest index (as OpenCV's ``BFMatcher``). ``ratio``: Lowe's test
d₁ < ratio·d₂ on the query (desc0) side, with d the Hamming or Euclidean distance.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types
from numba.extending import intrinsic


@intrinsic
def popcount64(typingctx, x):
    """Hardware popcount of a 64-bit integer (``llvm.ctpop.i64``; vpopcntq when vectorised)."""
    if isinstance(x, types.Integer) and x.bitwidth == 64:

        def codegen(context, builder, sig, args):
            return builder.ctpop(args[0])

        return types.uint64(types.uint64), codegen
    return None


_BIG = np.int32(1 << 30)
ROW_BLOCK = 512  # rows of desc0 per sgemm block in float matching


@njit(cache=True, parallel=True, error_model="numpy")
def _hamming_mnn(a, bt, nchunks, row_j, row_d1, row_d2, col_i, col_d):
    """a (N0, W) uint64, bt (W, N1) uint64 → per-row best j, best and second distances,
    and per-chunk column best (nchunks, N1) (index and distance)."""
    n0, W = a.shape
    n1 = bt.shape[1]
    step = (n0 + nchunks - 1) // nchunks
    for ch in prange(nchunks):
        d = np.empty(n1, np.int32)
        cd = col_d[ch]
        ci = col_i[ch]
        cd[:] = _BIG
        ci[:] = -1
        w4 = W - W % 4
        for i in range(ch * step, min(n0, (ch + 1) * step)):
            d[:] = 0
            for w in range(0, w4, 4):  # 4 words (256 bits) per pass over the columns
                a0, a1, a2, a3 = a[i, w], a[i, w + 1], a[i, w + 2], a[i, w + 3]
                for j in range(n1):
                    d[j] += np.int32(
                        popcount64(a0 ^ bt[w, j])
                        + popcount64(a1 ^ bt[w + 1, j])
                        + popcount64(a2 ^ bt[w + 2, j])
                        + popcount64(a3 ^ bt[w + 3, j])
                    )
            for w in range(w4, W):
                av = a[i, w]
                for j in range(n1):
                    d[j] += np.int32(popcount64(av ^ bt[w, j]))
            m = _BIG
            for j in range(n1):
                m = min(m, d[j])
                better = d[j] < cd[j]
                cd[j] = d[j] if better else cd[j]
                ci[j] = i if better else ci[j]
            jb = 0
            while d[jb] != m:
                jb += 1
            m2 = _BIG
            for j in range(n1):
                v = d[j] if j != jb else _BIG
                m2 = min(m2, v)
            row_j[i], row_d1[i], row_d2[i] = jb, m, m2


@njit(cache=True, parallel=True, error_model="numpy", fastmath={"nnan", "ninf", "nsz"})
def _l2_mnn(s, na, nb, nchunks, row_j, row_d1, row_d2, col_i, col_d):
    """s = a·bᵀ (N0, N1) f4; squared distances na[i] + nb[j] − 2 s[i, j] (clamped at 0)."""
    n0, n1 = s.shape
    step = (n0 + nchunks - 1) // nchunks
    for ch in prange(nchunks):
        d = np.empty(n1, np.float32)
        cd = col_d[ch]
        ci = col_i[ch]
        cd[:] = np.inf
        ci[:] = -1
        for i in range(ch * step, min(n0, (ch + 1) * step)):
            ai = na[i]
            for j in range(n1):
                v = ai + nb[j] - np.float32(2.0) * s[i, j]
                d[j] = v if v > np.float32(0.0) else np.float32(0.0)
            m = np.float32(np.inf)
            for j in range(n1):
                m = d[j] if d[j] < m else m
                better = d[j] < cd[j]
                cd[j] = d[j] if better else cd[j]
                ci[j] = i if better else ci[j]
            jb = 0
            while jb < n1 - 1 and d[jb] != m:
                jb += 1
            m2 = np.float32(np.inf)
            for j in range(n1):
                v = d[j] if j != jb else np.float32(np.inf)
                m2 = v if v < m2 else m2
            row_j[i], row_d1[i], row_d2[i] = jb, m, m2


def _reduce_cols(col_i: np.ndarray, col_d: np.ndarray) -> np.ndarray:
    """Best row per column over chunks (chunks hold increasing rows, so strict < keeps the lowest i)."""
    best_i, best_d = col_i[0].copy(), col_d[0].copy()
    for ci, cd in zip(col_i[1:], col_d[1:]):
        upd = cd < best_d
        best_i[upd], best_d[upd] = ci[upd], cd[upd]
    return best_i


def _nchunks(n0: int) -> int:
    import numba

    return max(1, min(n0, 4 * numba.get_num_threads()))


def _finish(row_j, d1, d2, col_best, ratio, dist):
    i = np.arange(len(row_j))
    row_j = row_j.astype(np.int64)
    keep = col_best[row_j] == i
    if ratio is not None:
        keep &= dist(d1) < ratio * dist(d2)
    m = np.stack([i[keep], row_j[keep]], axis=1).astype(np.int64)
    return m, dist(d1[keep]).astype(np.float32)


def _check(desc, name):
    d = np.asarray(desc)
    if d.ndim != 2:
        raise ValueError(f"{name}: expected an (N, D) descriptor array, got shape {d.shape}")
    return d


def match_mutual_nn(desc0, desc1, ratio: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mutual nearest neighbours of desc0 (N0, ·) and desc1 (N1, ·).

    Returns ``matches`` (M, 2) int64 of (index in desc0, index in desc1), sorted by the
    first column, and ``distances`` (M,) float32 (Hamming bits for uint8, Euclidean for
    float). Both arrays must have the same dtype kind and width.
    """
    d0, d1 = _check(desc0, "desc0"), _check(desc1, "desc1")
    binary = d0.dtype == np.uint8
    if binary != (d1.dtype == np.uint8) or d0.shape[1] != d1.shape[1]:
        raise ValueError(f"descriptors do not match: {d0.dtype}{d0.shape} vs {d1.dtype}{d1.shape}")
    if not binary and not (np.issubdtype(d0.dtype, np.floating) and np.issubdtype(d1.dtype, np.floating)):
        raise ValueError(f"expected uint8 (packed bits) or float descriptors, got {d0.dtype} and {d1.dtype}")
    if ratio is not None and not 0 < ratio <= 1:
        raise ValueError(f"ratio must be in (0, 1], got {ratio}")
    if len(d0) == 0 or len(d1) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.float32)
    n0, n1 = len(d0), len(d1)
    row_j = np.empty(n0, np.int32)
    if binary:
        nch = _nchunks(n0)
        col_i = np.empty((nch, n1), np.int32)
        if d0.shape[1] % 8:
            pad = 8 - d0.shape[1] % 8
            d0 = np.pad(d0, ((0, 0), (0, pad)))
            d1 = np.pad(d1, ((0, 0), (0, pad)))
        a = np.ascontiguousarray(d0).view(np.uint64)
        bt = np.ascontiguousarray(np.ascontiguousarray(d1).view(np.uint64).T)
        r1, r2 = np.empty(n0, np.int32), np.empty(n0, np.int32)
        col_d = np.empty((nch, n1), np.int32)
        _hamming_mnn(a, bt, nch, row_j, r1, r2, col_i, col_d)
        return _finish(row_j, r1, r2, _reduce_cols(col_i, col_d), ratio, lambda x: x.astype(np.float32))
    a = np.ascontiguousarray(d0, np.float32)
    b = np.ascontiguousarray(d1, np.float32)
    na = np.einsum("ij,ij->i", a, a)
    nb = np.einsum("ij,ij->i", b, b)
    r1, r2 = np.empty(n0, np.float32), np.empty(n0, np.float32)
    # blocks of rows: a·bᵀ is never held whole (5000² floats would be a fresh 100 MB array per
    # call, whose page faults cost more than the sgemm on this VM)
    col_is, col_ds = [], []
    for r0 in range(0, n0, ROW_BLOCK):
        r_1 = min(n0, r0 + ROW_BLOCK)
        nch = _nchunks(r_1 - r0)
        ci, cd = np.empty((nch, n1), np.int32), np.empty((nch, n1), np.float32)
        _l2_mnn(a[r0:r_1] @ b.T, na[r0:r_1], nb, nch, row_j[r0:r_1], r1[r0:r_1], r2[r0:r_1], ci, cd)
        ci += np.int32(r0)  # block rows → rows of desc0
        col_is.append(ci)
        col_ds.append(cd)
    col_best = _reduce_cols(np.concatenate(col_is), np.concatenate(col_ds))
    return _finish(row_j, r1, r2, col_best, ratio, np.sqrt)


from ..jitcache import fast_cache_loads  # noqa: E402

fast_cache_loads(globals())  # cache hits without numba's registry refresh (didymosnet.jitcache)
