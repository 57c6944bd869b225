"""Engine kernel variants, side by side in one process (1 thread): the popcount GEMM and the
torch-order float32 sum (``didymosnet.engine._kernels``).

GEMM variants, on the three 3×3 binary-conv shapes of DidymosNet (P output pixels, kw
uint32 words per im2col row, C_out channels):

* ``tile``      the engine's kernel (:func:`K._xnor_gemm`): 8 channels × 16 pixels register tiles
  written as LLVM vector IR (:func:`K.xnor_tile`)
* ``u32``       the previous engine kernel, four output channels per pass with the accumulators in
  memory: uint32 words (vpopcntd), uint32 accumulators, 512-bit vectors
* ``u32_256``   the same loop at LLVM's default width here (256-bit vectors)
* ``u64``       uint64 words (vpopcntq; a 9-word row is padded to 5 uint64), uint64 accumulators
* ``u32_tiled`` ``u32`` over tiles of 256 output pixels (accumulators stay in L1)
* ``u32_regblk`` ``u32`` with 16-pixel register blocks written in numba (accumulate all words,
  store once; LLVM still keeps the block in memory)

All but ``u32_256`` are compiled for 512-bit vectors (:func:`K.wide_vectors`); buffers are
64-byte aligned as in the engine.

Sum variants, over 32 channels of n floats each (the FRN's ν²): ``vector`` (the engine's
:func:`tsum`, one explicit 32-float vector add per step) and ``scalar`` (the same order
written as an element loop over the scratch array, which LLVM leaves scalar because it
cannot prove the scratch and the input distinct). Both give the same bits (checked here).

FRN rsqrt variants, over C channels of n floats (the small late layers): ``per_channel``
(:func:`K.tsum` channel after channel) and ``multi`` (:func:`K._frn_rsqrt_multi`, partial sums
of all channels first, then the lane sums in one loop). Same bits (checked here).

    python benchmarks/engine_gemm.py [--repeats 5] [--json benchmarks/results/engine_gemm.json]

Each figure is the median over ``--repeats`` blocks of calls, variants interleaved.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from numba import njit

from didymosnet.engine import _kernels as K
from didymosnet.features.match import popcount64
from _common import write_json
from didymosnet.machine import machine_description

SHAPES = [(1024, 9, 32), (256, 18, 64), (64, 36, 128)]  # (P, kw32, C_out): conv1, conv3, conv5


def _four_channel(rows, wt, P, kw, cout, acc, z):
    """The engine's previous GEMM: four output channels per pass, accumulators in memory."""
    for co in range(0, cout, 4):
        acc[: 4 * P] = 0
        w0 = co * kw
        for w in range(kw):
            v0, v1, v2, v3 = wt[w0 + w], wt[w0 + kw + w], wt[w0 + 2 * kw + w], wt[w0 + 3 * kw + w]
            o = w * P
            for p in range(P):
                r = rows[o + p]
                acc[p] = np.uint32(acc[p] + K.popcount32(r ^ v0))
                acc[P + p] = np.uint32(acc[P + p] + K.popcount32(r ^ v1))
                acc[2 * P + p] = np.uint32(acc[2 * P + p] + K.popcount32(r ^ v2))
                acc[3 * P + p] = np.uint32(acc[3 * P + p] + K.popcount32(r ^ v3))
        for j in range(4 * P):
            z[co * P + j] = np.float32(kw * 32 - 2 * np.int64(acc[j]))


_four_channel_inline = njit(inline="always", error_model="numpy")(_four_channel)  # body in the caller
gemm_u32_256 = njit(error_model="numpy")(_four_channel)


@njit(error_model="numpy")
def gemm_tile(rows, wbits, P, kw, cout, acc, z):
    """The engine's GEMM; wbits = the weights then their nibbles, as the engine's weight array."""
    n = kw * cout
    K._xnor_gemm(rows, wbits[:n], wbits[n:], P, kw, cout, kw * 32, acc, z, z, False)


@njit(error_model="numpy")
def gemm_u32(rows, wt, P, kw, cout, acc, z):
    K.wide_vectors()
    _four_channel_inline(rows, wt, P, kw, cout, acc, z)


@njit(error_model="numpy")
def gemm_u64(rows, wt, P, kw, cout, acc, z):
    K.wide_vectors()
    for co in range(0, cout, 4):
        acc[: 4 * P] = 0
        w0 = co * kw
        for w in range(kw):
            v0, v1, v2, v3 = wt[w0 + w], wt[w0 + kw + w], wt[w0 + 2 * kw + w], wt[w0 + 3 * kw + w]
            o = w * P
            for p in range(P):
                r = rows[o + p]
                acc[p] += popcount64(r ^ v0)
                acc[P + p] += popcount64(r ^ v1)
                acc[2 * P + p] += popcount64(r ^ v2)
                acc[3 * P + p] += popcount64(r ^ v3)
        for j in range(4 * P):
            z[co * P + j] = np.float32(kw * 64 - 2 * np.int64(acc[j]))


@njit(error_model="numpy")
def gemm_u32_tiled(rows, wt, P, kw, cout, acc, z):
    K.wide_vectors()
    for p0 in range(0, P, 256):
        tp = min(256, P - p0)
        for co in range(0, cout, 4):
            acc[: 4 * tp] = 0
            w0 = co * kw
            for w in range(kw):
                v0, v1, v2, v3 = wt[w0 + w], wt[w0 + kw + w], wt[w0 + 2 * kw + w], wt[w0 + 3 * kw + w]
                o = w * P + p0
                for p in range(tp):
                    r = rows[o + p]
                    acc[p] = np.uint32(acc[p] + K.popcount32(r ^ v0))
                    acc[tp + p] = np.uint32(acc[tp + p] + K.popcount32(r ^ v1))
                    acc[2 * tp + p] = np.uint32(acc[2 * tp + p] + K.popcount32(r ^ v2))
                    acc[3 * tp + p] = np.uint32(acc[3 * tp + p] + K.popcount32(r ^ v3))
            for j in range(4):
                for p in range(tp):
                    z[(co + j) * P + p0 + p] = np.float32(kw * 32 - 2 * np.int64(acc[j * tp + p]))


@njit(error_model="numpy")
def gemm_u32_regblk(rows, wt, P, kw, cout, acc, z):
    K.wide_vectors()
    for co in range(0, cout, 4):
        w0 = co * kw
        for p0 in range(0, P, 16):
            a = acc[:64]
            a[:] = 0
            for w in range(kw):
                v0, v1, v2, v3 = wt[w0 + w], wt[w0 + kw + w], wt[w0 + 2 * kw + w], wt[w0 + 3 * kw + w]
                o = w * P + p0
                for p in range(16):
                    r = rows[o + p]
                    a[p] = np.uint32(a[p] + K.popcount32(r ^ v0))
                    a[16 + p] = np.uint32(a[16 + p] + K.popcount32(r ^ v1))
                    a[32 + p] = np.uint32(a[32 + p] + K.popcount32(r ^ v2))
                    a[48 + p] = np.uint32(a[48 + p] + K.popcount32(r ^ v3))
            for j in range(4):
                for p in range(16):
                    z[(co + j) * P + p0 + p] = np.float32(kw * 32 - 2 * np.int64(a[j * 16 + p]))


@njit(error_model="numpy")
def tsum_scalar(x, off, n, lev):
    """:func:`K.tsum`'s order with element loops over ``lev`` (the previous engine version)."""
    zero = np.float32(0.0)
    if n < 8:
        s = zero
        for i in range(n):
            s = s + x[off + i]
        return s
    lev[:] = zero
    nv = n // 8
    ilp = nv // 4
    i = 0
    while i + 16 <= ilp:
        for j in range(16):
            base = off + (i + j) * 32
            for t in range(32):
                lev[t] = lev[t] + x[base + t]
        i += 16
        for j in range(1, 4):
            for t in range(32):
                lev[j * 32 + t] = lev[j * 32 + t] + lev[(j - 1) * 32 + t]
                lev[(j - 1) * 32 + t] = zero
            if (i & (15 << (j * 4))) != 0:
                break
    while i < ilp:
        base = off + i * 32
        for t in range(32):
            lev[t] = lev[t] + x[base + t]
        i += 1
    for j in range(1, 4):
        for t in range(32):
            lev[t] = lev[t] + lev[j * 32 + t]
    for v in range(ilp * 4, nv):
        for ln in range(8):
            lev[ln] = lev[ln] + x[off + v * 8 + ln]
    s = zero
    for t in range(nv * 8, n):
        s = s + x[off + t]
    for ln in range(8):
        s = s + (((lev[ln] + lev[8 + ln]) + lev[16 + ln]) + lev[24 + ln])
    return s


@njit(error_model="numpy")
def _sum_vector(x, C, n, lev, out):
    for c in range(C):
        out[c] = K.tsum(x, c * n, n, lev, False)


@njit(error_model="numpy")
def _sum_scalar(x, C, n, lev, out):
    for c in range(C):
        out[c] = tsum_scalar(x, c * n, n, lev)


@njit(error_model="numpy")
def _rsqrt_per_channel(z, C, n, eps, lev, r):
    """The FRN's rsqrt(ν² + ε) channel by channel with :func:`K.tsum` (the previous engine)."""
    for c in range(C):
        r[c] = np.float32(1.0) / np.sqrt(K.tsum(z, c * n, n, lev, True) / np.float32(n) + eps[c])


def _aligned(a: np.ndarray) -> np.ndarray:
    """A copy of ``a`` whose data start on a 64-byte boundary."""
    buf = np.empty(a.nbytes + 64, np.uint8)
    off = -buf.ctypes.data % 64
    out = buf[off : off + a.nbytes].view(a.dtype)
    out[:] = a
    return out


def _time(fn, args, calls):
    t0 = time.perf_counter()
    for _ in range(calls):
        fn(*args)
    return (time.perf_counter() - t0) / calls * 1e6


def run(repeats: int = 5) -> dict:
    """The three tables as a dict (µs per call, G binary MAC/s; outputs checked bit-equal)."""
    import numba

    numba.set_num_threads(1)
    rng = np.random.default_rng(0)
    gemms = {
        "tile": gemm_tile,
        "u32": gemm_u32,
        "u32_256": gemm_u32_256,
        "u64": gemm_u64,
        "u32_tiled": gemm_u32_tiled,
        "u32_regblk": gemm_u32_regblk,
    }
    gemm_rows = []
    for P, kw, cout in SHAPES:
        r32 = _aligned(rng.integers(0, 2**32, P * kw, dtype=np.uint64).astype(np.uint32))
        w32 = rng.integers(0, 2**32, kw * cout, dtype=np.uint64).astype(np.uint32)
        kw64 = (kw + 1) // 2
        r64 = _aligned(rng.integers(0, 2**63, P * kw64, dtype=np.uint64))
        w64 = rng.integers(0, 2**63, kw64 * cout, dtype=np.uint64)
        args = {}
        for name, fn in gemms.items():
            wide = name == "u64"
            acc = _aligned(np.zeros(4 * P, np.uint64 if wide else np.uint32))
            z = np.zeros(cout * P, np.float32)
            w = np.concatenate([w32, K.nibble_weights(w32)]) if name == "tile" else w32
            args[name] = (r64, w64, P, kw64, cout, acc, z) if wide else (r32, w, P, kw, cout, acc, z)
            fn(*args[name])
        ref = args["tile"][-1].copy()
        for name in ("u32", "u32_256", "u32_tiled", "u32_regblk"):
            gemms[name](*args[name])
            assert np.array_equal(args[name][-1], ref), name
        ts = {k: [] for k in gemms}
        for _ in range(repeats):
            for name, fn in gemms.items():
                ts[name].append(_time(fn, args[name], 100))
        macs = P * kw * 32 * cout
        row = {"P": P, "kw32": kw, "cout": cout, "binary_macs": macs}
        for name in gemms:
            us = statistics.median(ts[name])
            row[name] = {"us": round(us, 2), "gmacs": round(macs / us / 1e3, 1)}
        gemm_rows.append(row)
    sum_rows = []
    for n in (1024, 256, 64):
        x = (rng.standard_normal(32 * n).astype(np.float32)) ** 2
        lev = np.zeros(128, np.float32)
        a, b = np.zeros(32, np.float32), np.zeros(32, np.float32)
        _sum_vector(x, 32, n, lev, a)
        _sum_scalar(x, 32, n, lev, b)
        assert np.array_equal(a, b)
        ts = {"vector": [], "scalar": []}
        for _ in range(repeats):
            ts["vector"].append(_time(_sum_vector, (x, 32, n, lev, a), 300))
            ts["scalar"].append(_time(_sum_scalar, (x, 32, n, lev, b), 300))
        v, s = statistics.median(ts["vector"]), statistics.median(ts["scalar"])
        sum_rows.append({"channels": 32, "n": n, "vector_us": round(v, 2), "scalar_us": round(s, 2), "speedup": round(s / v, 2)})
    frn_rows = []
    for C, n in ((64, 256), (128, 64), (128, 16), (128, 4)):
        z = (rng.standard_normal(C * n) * 20).astype(np.float32)
        eps = np.full(C, 1e-5, np.float32)
        lev, part = np.zeros(128, np.float32), _aligned(np.zeros(32 * C, np.float32))
        a, b = np.zeros(C, np.float32), np.zeros(C, np.float32)
        _rsqrt_per_channel(z, C, n, eps, lev, a)
        K._frn_rsqrt_multi(z, C, n, eps, b, part)
        assert np.array_equal(a, b)
        ts = {"per_channel": [], "multi": []}
        for _ in range(repeats):
            ts["per_channel"].append(_time(_rsqrt_per_channel, (z, C, n, eps, lev, a), 1000))
            ts["multi"].append(_time(K._frn_rsqrt_multi, (z, C, n, eps, b, part), 1000))
        pc, mu = statistics.median(ts["per_channel"]), statistics.median(ts["multi"])
        frn_rows.append(
            {"channels": C, "n": n, "per_channel_us": round(pc, 2), "multi_us": round(mu, 2), "speedup": round(pc / mu, 2)}
        )
    return {
        "gemm_variants": list(gemms),
        "gemm": gemm_rows,
        "sum": sum_rows,
        "frn_rsqrt": frn_rows,
        "threads": 1,
        "repeats": repeats,
        "machine": machine_description(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path, default=Path("benchmarks/results/engine_gemm.json"))
    a = ap.parse_args()
    res = run(a.repeats)
    for r in res["gemm"]:
        print(
            f"P={r['P']:5d} kw={r['kw32']:2d} cout={r['cout']:3d}  "
            + "  ".join(f"{k} {r[k]['us']:7.2f} us ({r[k]['gmacs']:5.1f} G/s)" for k in res["gemm_variants"])
        )
    for r in res["sum"]:
        print(f"sum 32×{r['n']:4d}: vector {r['vector_us']:.2f} us, scalar {r['scalar_us']:.2f} us ({r['speedup']}×)")
    for r in res["frn_rsqrt"]:
        print(
            f"FRN rsqrt {r['channels']}×{r['n']:3d}: per channel {r['per_channel_us']:.2f} us, "
            f"multi {r['multi_us']:.2f} us ({r['speedup']}×)"
        )
    write_json(a.json, res)


if __name__ == "__main__":
    main()
