"""numba kernels of the engine: popcount/FMA intrinsics, the torch-order sum, the per-patch pipeline.

Bit conventions inside the engine: activation bit 1 = +1 (sign(0) = +1), channel c of a
pixel lives in uint32 word c // 32, bit c % 32 (LSB first); a pixel's words are
contiguous, pixels row-major (H, W, C/32). The im2col row of one output pixel is the
concatenation of the k·k taps' words (k_h, k_w order), zero-padded to an even number of
uint32 words and read as uint64 (little-endian pairs). Binary weights use the same layout,
so popcount(a XOR w) counts disagreements and the ±1 dot product is K − 2·popcount.
Padding of the binarised input is +1 (all-ones words), as in :class:`BinaryConv2d`.

Float arithmetic is float32 in the order torch uses in eval mode (so sign decisions match
bit for bit): the first conv is an FMA chain over (k_h, k_w) from 0, then + bias (what
oneDNN and torch's native conv do here); FRN is ``γ·(z·rsqrt(ν² + ε)) + β`` with three
separate roundings, rsqrt = 1/sqrt, and ν² = sum(z²)/n with the sum in the order of
torch's AVX2 cascade sum (:func:`tsum`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types
from numba.extending import intrinsic

from ..features.match import popcount64  # noqa: F401  (hardware popcount, shared with the matcher)

# Layer-table columns (int64) of a binary conv layer.
(T_CIN, T_COUT, T_K, T_S, T_PAD, T_HIN, T_HOUT, T_CW, T_KW64, T_WOFF, T_FOFF, T_SCAL, T_MODE,
 T_NPAD, T_KK) = range(15)
N_COLS = 15
MODE_BITS, MODE_FLOAT, MODE_HEAD = 0, 1, 2
F32 = np.float32
PATCH = 32  # compile-time constant: fixed trip counts let LLVM vectorise the first conv


@intrinsic
def fma32(typingctx, a, b, c):
    """Fused a·b + c in float32 (``llvm.fma.f32``), one rounding."""
    if all(t == types.float32 for t in (a, b, c)):
        def codegen(context, builder, sig, args):
            return builder.fma(args[0], args[1], args[2])
        return types.float32(types.float32, types.float32, types.float32), codegen
    return None


@njit(cache=True, error_model="numpy")
def tsum(x, off, n, lev):
    """float32 sum of x[off:off+n] in the order of torch's CPU cascade sum (8 float lanes,
    4-way ILP, 16-step level cascade) — bit-identical to ``torch.sum`` over a contiguous
    row on an AVX2/AVX-512 build (verified in tests). ``lev``: (128,) f4 scratch, laid out
    [level j (4)][accumulator k (4)][lane (8)], so each step is one 32-float vector add."""
    L = 8
    zero = F32(0.0)
    if n < L:
        s = zero
        for i in range(n):
            s = s + x[off + i]
        return s
    lev[:] = zero
    nv = n // L
    ilp = nv // 4
    i = 0
    while i + 16 <= ilp:
        for j in range(16):
            base = off + (i + j) * 32
            for t in range(32):
                lev[t] = lev[t] + x[base + t]
        i += 16  # torch advances before the cascade test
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
        for ln in range(L):
            lev[ln] = lev[ln] + x[off + v * L + ln]
    s = zero
    for t in range(nv * L, n):
        s = s + x[off + t]
    for ln in range(L):
        p = ((lev[ln] + lev[8 + ln]) + lev[16 + ln]) + lev[24 + ln]
        s = s + p
    return s


@njit(cache=True, error_model="numpy")
def _frn_rsqrt(z, sq, off, n, eps, lev):
    """rsqrt(ν² + ε) with ν² = tsum(z²)/n over z[off:off+n] (float32, torch order); sq: scratch."""
    for i in range(n):
        v = z[off + i]
        sq[i] = v * v
    nu2 = tsum(sq, 0, n, lev) / F32(n)
    return F32(1.0) / np.sqrt(nu2 + eps)


@njit(cache=True, error_model="numpy")
def _fill_border(a, hp, wp, cw, pad, value):
    for y in range(hp):
        for x in range(wp):
            if y < pad or x < pad or y >= hp - pad or x >= wp - pad:
                for c in range(cw):
                    a[(y * wp + x) * cw + c] = value
            else:
                for c in range(cw):
                    a[(y * wp + x) * cw + c] = 0


@njit(cache=True, error_model="numpy")
def _first_layer(img, f0, w0, fb, a_out, npad, xpad, z, sq, lev, words):
    """Input FRN(1) → FP conv 1→C 3×3 (pad 1) → FRN → TLU → bits into ``a_out``.

    ``img`` (32, 32) uint8; f0 = [γ, β, ε] of the input FRN; ``w0`` (C, 9) f4; ``fb``
    f4 [bias C | γ C | β C | ε C | τ C]; ``a_out`` uint32 (34·34·C/32) with +1 border.
    """
    H = PATCH
    n = H * H
    C = w0.shape[0]
    # input: u8 / 255 (true division, as torch), FRN(1)
    for i in range(n):
        z[i] = F32(img.flat[i]) / F32(255.0)
    r = _frn_rsqrt(z, sq, 0, n, f0[2], lev)
    hp = H + 2
    xpad[:hp * hp] = F32(0.0)
    for y in range(H):
        for x in range(H):
            xpad[(y + 1) * hp + x + 1] = f0[0] * (z[y * H + x] * r) + f0[1]
    # conv: FMA chain over (kh, kw) from 0, then + bias (vectorised over x)
    for c in range(C):
        b = fb[c]
        w = w0[c]
        for y in range(H):
            o = c * n + y * H
            for x in range(H):
                acc = F32(0.0)
                for kh in range(3):
                    for kw in range(3):
                        acc = fma32(xpad[(y + kh) * hp + kw + x], w[kh * 3 + kw], acc)
                z[o + x] = acc + b
    for i in range(C * n):
        sq[i] = z[i] * z[i]
    _frn_tlu_out(z, sq, fb, C, H, a_out, npad, MODE_BITS, xpad, lev, words)


@njit(cache=True, error_model="numpy")
def _frn_tlu_out(z, sq, fb, C, H, a_out, npad, mode, fout, lev, words):
    """FRN + TLU of z (C, H·H) f4 given sq = z² (C, H·H); sign bits into a_out (mode 0,
    with a +1 border of ``npad``) or the TLU output into fout (C, H, H) (mode 1).

    fb = [bias C | γ C | β C | ε C | τ C]; per channel t = max(γ·(z·r) + β, τ),
    r = 1/sqrt(ν² + ε), each operation rounded to float32 as torch does."""
    n = H * H
    r = np.empty(C, np.float32)
    for c in range(C):
        nu2 = tsum(sq, c * n, n, lev) / F32(n)
        r[c] = F32(1.0) / np.sqrt(nu2 + fb[3 * C + c])
    g = fb[C:2 * C]
    be = fb[2 * C:3 * C]
    tau = fb[4 * C:5 * C]
    if mode != MODE_BITS:  # channels-last (H, W, C) for the batched float tail
        for c in range(C):
            o = c * n
            gc, rc, bc, tc = g[c], r[c], be[c], tau[c]
            for i in range(n):
                fout[i * C + c] = max(gc * (z[o + i] * rc) + bc, tc)
        return
    wp = H + 2 * npad
    cw = C // 32
    _fill_border(a_out, wp, wp, cw, npad, np.uint32(0xFFFFFFFF))
    for wi in range(cw):
        words[:n] = 0
        for b in range(32):  # one vectorised pass per channel: bit b of every pixel's word
            c = wi * 32 + b
            o = c * n
            gc, rc, bc, tc = g[c], r[c], be[c], tau[c]
            sh = np.uint32(b)
            for i in range(n):
                t = max(gc * (z[o + i] * rc) + bc, tc)
                words[i] |= np.uint32(t >= F32(0.0)) << sh
        for y in range(H):
            for x in range(H):
                a_out[((y + npad) * wp + x + npad) * cw + wi] = words[y * H + x]


@njit(cache=True, error_model="numpy")
def _im2col_t(a_in, rows32, hin_p, cw, k, s, hout, kw64):
    """Taps' words of each output pixel p into the transposed im2col rows64[w, p]
    (uint64 word w of pixel p's row = uint32 words 2w, 2w+1; a missing last half is 0)."""
    P = hout * hout
    for oy in range(hout):
        for ox in range(hout):
            p = oy * hout + ox
            j = 0
            for kh in range(k):
                for kw in range(k):
                    src = ((oy * s + kh) * hin_p + ox * s + kw) * cw
                    for c in range(cw):
                        rows32[((j >> 1) * P + p) * 2 + (j & 1)] = a_in[src + c]
                        j += 1
            if j & 1:
                rows32[((j >> 1) * P + p) * 2 + 1] = 0


@njit(cache=True, error_model="numpy")
def _xnor_gemm(rows, wt, P, kw64, cout, kk, acc, z, bias, sq, epi):
    """z[co, p] = float32(K − 2·Σ_w popcount(rows[w, p] ^ wt[co, w])), the ±1 dot product;
    with ``epi`` also + bias[co] (one float32 rounding, as torch) and sq = z².

    rows (kw64, P) uint64 (transposed im2col), wt (C_out, kw64) uint64; acc ≥ 4·P uint64.
    Four output channels per pass: each row word is loaded once for four popcounts, and the
    inner loop runs over output pixels with the weight words broadcast (vectorised to
    vpopcntq). 1.1–1.9× the one-channel loop here (benchmarks/engine_gemm.py)."""
    c4 = cout - cout % 4
    for co in range(0, c4, 4):
        acc[:4 * P] = 0
        w0 = co * kw64
        for w in range(kw64):
            v0, v1, v2, v3 = wt[w0 + w], wt[w0 + kw64 + w], wt[w0 + 2 * kw64 + w], wt[w0 + 3 * kw64 + w]
            o = w * P
            for p in range(P):
                r = rows[o + p]
                acc[p] += popcount64(r ^ v0)
                acc[P + p] += popcount64(r ^ v1)
                acc[2 * P + p] += popcount64(r ^ v2)
                acc[3 * P + p] += popcount64(r ^ v3)
        _gemm_out(acc, co, 4, P, kk, z, bias, sq, epi)
    for co in range(c4, cout):
        acc[:P] = 0
        for w in range(kw64):
            wv = wt[co * kw64 + w]
            o = w * P
            for p in range(P):
                acc[p] += popcount64(rows[o + p] ^ wv)
        _gemm_out(acc, co, 1, P, kk, z, bias, sq, epi)


@njit(cache=True, error_model="numpy")
def _gemm_out(acc, co, m, P, kk, z, bias, sq, epi):
    """Epilogue of ``m`` output channels from co: popcounts → ±1 dot products (+ bias, z²)."""
    for j in range(m):
        o = (co + j) * P
        a = j * P
        if epi:
            b = bias[co + j]
            for p in range(P):
                v = F32(kk - 2 * np.int64(acc[a + p])) + b
                z[o + p] = v
                sq[o + p] = v * v
        else:
            for p in range(P):
                z[o + p] = F32(kk - 2 * np.int64(acc[a + p]))


@njit(cache=True, error_model="numpy")
def _binary_layer(tab, a_in, a_out, wbits, fpar, rows32, acc, z, sq, fout, head_out, lev, words):
    """One binary conv → (FRN → TLU → bits | floats) or → head threshold bits."""
    cout, k, s = tab[T_COUT], tab[T_K], tab[T_S]
    hin_p = tab[T_HIN] + 2 * tab[T_PAD]
    hout, cw, kw64 = tab[T_HOUT], tab[T_CW], tab[T_KW64]
    P = hout * hout
    _im2col_t(a_in, rows32, hin_p, cw, k, s, hout, kw64)
    rows = rows32[:P * 2 * kw64].view(np.uint64)
    wt = wbits[tab[T_WOFF]:tab[T_WOFF] + kw64 * cout]
    fo = tab[T_FOFF]
    mode = tab[T_MODE]
    scal = tab[T_SCAL]
    fb = fpar[fo:]
    _xnor_gemm(rows, wt, P, kw64, cout, tab[T_KK], acc, z, fb, sq, mode != MODE_HEAD and scal == 0)
    if mode == MODE_HEAD:  # bit = s >= thr (pol 1) or s <= thr (pol -1); packbits order
        for c in range(cout):
            thr = fpar[fo + c]
            pol = fpar[fo + cout + c]
            v = z[c]
            on = v >= thr if pol > 0 else v <= thr
            if on:
                head_out[c // 8] |= np.uint8(1 << (7 - c % 8))
        return
    if scal != 0:  # torch order: (((s·λ_k)·α_i)·β_j) + bias
        so = fo + 5 * cout
        for c in range(cout):
            b = fb[c]
            o = c * P
            for p in range(P):
                v = z[o + p] * fpar[so + c]
                if scal == 2:
                    v = v * fpar[so + cout + p // hout]
                    v = v * fpar[so + cout + hout + p % hout]
                v = v + b
                z[o + p] = v
                sq[o + p] = v * v
    _frn_tlu_out(z, sq, fb, cout, hout, a_out, tab[T_NPAD], mode, fout, lev, words)


@njit(cache=True, parallel=True, error_model="numpy")
def run_trunk(imgs, f0, w0, fb0, npad0, tabs, wbits, fpar, out_float, out_bits, chunk):
    """The binary part of the net for each patch (parallel over chunks of patches).

    imgs (N, 32, 32) uint8; tabs (L, N_COLS) int64 binary-layer table; wbits uint64 (all
    binary weights, each layer (C_out, kw64)); fpar f4 per-layer [bias|γ|β|ε|τ|scales], or
    [thr|pol] of a binary head (integers, exact in float32).
    out_float (N, H·W·C) f4 (channels last) for a float tail, or out_bits (N, D/8) uint8 for a binary head.
    """
    N = imgs.shape[0]
    L = tabs.shape[0]
    nchunks = (N + chunk - 1) // chunk
    amax = 34 * 34 * 8
    for ci in prange(nchunks):
        a0 = np.empty(amax, np.uint32)
        a1 = np.empty(amax, np.uint32)
        rows32 = np.empty(1024 * 64, np.uint32)
        acc = np.empty(4 * 1024, np.uint64)
        z = np.empty(32 * 1024 * 8, np.float32)
        sq = np.empty(32 * 1024 * 8, np.float32)
        xpad = np.empty(34 * 34, np.float32)
        lev = np.empty(128, np.float32)
        words = np.empty(1024, np.uint32)
        for n in range(ci * chunk, min(N, (ci + 1) * chunk)):
            _first_layer(imgs[n], f0, w0, fb0, a0, npad0, xpad, z, sq, lev, words)
            src, dst = a0, a1
            for li in range(L):
                _binary_layer(tabs[li], src, dst, wbits, fpar, rows32, acc, z, sq, out_float[n], out_bits[n],
                              lev, words)
                src, dst = dst, src
