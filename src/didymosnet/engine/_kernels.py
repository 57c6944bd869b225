"""numba kernels of the engine: popcount/FMA intrinsics, the torch-order sum, the per-patch pipeline.

Bit conventions inside the engine: activation bit 1 = +1 (sign(0) = +1), channel c of a
pixel lives in uint32 word c // 32, bit c % 32 (LSB first); activations are word planes
(C/32, H, W), row-major. The transposed im2col holds, for each tap/word j = (k_h·k + k_w)·
C/32 + c, the words of every output pixel contiguously (rows[j, p]); binary weights are
(C_out, k·k·C/32) uint32 words in the same j order, so popcount(a XOR w) counts
disagreements and the ±1 dot product is K − 2·popcount.
Padding of the binarised input is +1 (all-ones words), as in :class:`BinaryConv2d`.

Float arithmetic is float32 in the order torch uses in eval mode (so sign decisions match
bit for bit): the first conv is an FMA chain over (k_h, k_w) from 0, then + bias (what
oneDNN and torch's native conv do here); FRN is ``γ·(z·rsqrt(ν² + ε)) + β`` with three
separate roundings, rsqrt = 1/sqrt, and ν² = sum(z²)/n with the sum in the order of
torch's AVX2 cascade sum (:func:`tsum`).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

# Layer-table columns (int64) of a binary conv layer.
(T_CIN, T_COUT, T_K, T_S, T_PAD, T_HIN, T_HOUT, T_CW, T_KW, T_WOFF, T_FOFF, T_SCAL, T_MODE, T_NPAD, T_KK, T_WTOFF, T_FBLK,
 T_WNOFF) = range(18)  # fmt: skip
N_COLS = 18
SMALL_P = 16  # layers with at most this many output pixels use the channel-vectorised GEMM
TILE_M = 8  # register tile of the popcount GEMM: output channels (× TILE_P pixels, below)
MODE_BITS, MODE_FLOAT, MODE_HEAD = 0, 1, 2
F32 = np.float32
U64 = np.uint64  # loop indices of the copy/element loops: see _im2col_t
PATCH = 32  # compile-time constant: fixed trip counts let LLVM vectorise the first conv
# Per-thread scratch sizes of run_trunk (elements); Engine checks every layer fits at load time.
A_MAX = 34 * 34 * 8  # padded activation word planes
ROWS_MAX = 1024 * 36  # transposed im2col words (kw · P)
ACC_MAX = 4 * 1024  # popcount accumulators (4·P, or C_out for the small-P GEMM)
Z_MAX = 32 * 1024 * 8  # float conv outputs (C_out · P)
LEV_MAX = 32 * 256 + 128  # sum scratch: 32 lane sums per channel (C_out ≤ 256) + 128 for tsum
CASCADE_N = 512  # tsum runs its level cascade from this many elements on


_VPOPCNTDQ_CPUS = {"knm", "icelake-client", "icelake-server", "tigerlake", "rocketlake", "sapphirerapids",
                   "emeraldrapids", "graniterapids", "graniterapids-d", "znver4", "znver5"}  # fmt: skip


def _target_features() -> tuple[str, set[str], bool]:
    """(CPU name, '+' features, implied) of the numba target; implied: a forced name whose own
    features LLVM uses (``NUMBA_CPU_FEATURES=""``), not listed in ``features``."""
    from llvmlite import binding as llvm
    from numba.core import config

    name = config.CPU_NAME or llvm.get_host_cpu_name()
    if config.CPU_FEATURES is not None:
        feats, implied = config.CPU_FEATURES, bool(config.CPU_NAME)
    else:  # numba passes the host's features (codegen._get_host_cpu_features)
        feats, implied = llvm.get_host_cpu_features().flatten(), False
    have = {f[1:] for f in feats.split(",") if f.startswith("+")}
    return name, have, implied and not have


def _has_vpopcntdq() -> bool:
    """Whether the numba target has AVX-512 VPOPCNTDQ (a 32-bit-lane vector popcount instruction)."""
    name, have, implied = _target_features()
    return name in _VPOPCNTDQ_CPUS if implied else "avx512vpopcntdq" in have


# The register tile's popcount (fixed at import, for the target numba compiles for; numba's cache
# is keyed by that target too): vpopcntd per 32-bit lane with VPOPCNTDQ, else byte popcounts
# summed in bytes over runs of 31 words and widened once per run (:func:`xnor_tile`).
TILE_BYTE_POPCOUNT = not _has_vpopcntdq()
TILE_BYTE_RUN = 31  # words per byte-accumulated run: ≤ 8 per byte per word, 31·8 = 248 < 256
_AVX2_CPUS = {"haswell", "broadwell", "skylake", "alderlake", "raptorlake", "meteorlake", "znver1", "znver2",
              "znver3"}  # fmt: skip


def _has_avx2_only() -> bool:
    """Whether the numba target is x86-64 with AVX2 (256-bit ``vpshufb``) but without AVX-512BW (whose
    512-bit byte popcount the byte tile uses as it is, e.g. Skylake-SP)."""
    from llvmlite import binding as llvm

    if not llvm.get_process_triple().startswith("x86_64"):
        return False
    name, have, implied = _target_features()
    return name in _AVX2_CPUS if implied else "avx2" in have and "avx512bw" not in have


# x86 with AVX2 but neither VPOPCNTDQ nor AVX-512BW (e.g. AMD Zen 1-3, Intel Haswell, Alder Lake): the
# tile counts bits by nibble-table lookups (vpshufb) with the weights' nibbles split at load time
# (nibble_weights), 8 pixels (one ymm) per tile; elsewhere 16 pixels (one zmm, or what the target splits
# it into).
TILE_NIBBLE = TILE_BYTE_POPCOUNT and _has_avx2_only()
TILE_P = 8 if TILE_NIBBLE else 16


def nibble_weights(wt: np.ndarray) -> np.ndarray:
    """(C_out·kw,) uint32 binary weights → (C_out·kw·2,) uint32: per word its low and high nibbles
    (w & 0x0F0F0F0F, (w >> 4) & 0x0F0F0F0F), interleaved; the weights of the nibble tile."""
    wt = np.asarray(wt, np.uint32)
    return np.stack([wt & np.uint32(0x0F0F0F0F), (wt >> np.uint32(4)) & np.uint32(0x0F0F0F0F)], axis=-1).reshape(-1)


def kernel_target() -> dict:
    """The CPU numba compiles the kernels for and the popcount path that gives: every kernel is plain
    LLVM IR (``llvm.ctpop``, ``llvm.fma``), so any x86-64 or AArch64 target compiles it and gives the
    same bits; only the speed differs (``docs/engine.md``, "Portability").

    numba compiles for ``NUMBA_CPU_NAME`` (default: the host) with the features of
    ``NUMBA_CPU_FEATURES``; when only the name is set, numba still adds the *host's* features, so a
    forced target needs both (``NUMBA_CPU_NAME=haswell NUMBA_CPU_FEATURES=""``: exactly Haswell's)."""
    import os

    from numba.core import config

    from llvmlite import binding as llvm

    name, have, implied = _target_features()
    if llvm.get_process_triple().startswith(("aarch64", "arm64")):  # ASIMD (NEON) is part of ARMv8-A
        path = "AArch64 NEON cnt (byte popcounts, summed by LLVM)"
    elif implied:
        path = f"as LLVM's {name!r} target defines (its own features only)"
    else:
        vp = "avx512vpopcntdq" in have
        pc = "popcnt" in have
        path = (
            "AVX-512 VPOPCNTDQ (vpopcntd, 16 lanes)"
            if vp
            else "POPCNT (scalar per word, vectorised by LLVM where it can)"
            if pc
            else "no popcount instruction (LLVM's bit-trick expansion)"
        )
    forced = bool(config.CPU_NAME or os.environ.get("NUMBA_CPU_FEATURES") is not None)
    tile = (
        "vpopcntd per 32-bit lane"
        if not TILE_BYTE_POPCOUNT
        else f"nibble lookups (vpshufb), widened every {TILE_BYTE_RUN} words"
        if TILE_NIBBLE
        else f"byte popcounts, widened every {TILE_BYTE_RUN} words"
    )
    out = {"cpu_name": name, "forced": forced, "popcount": path, "gemm_tile": tile}
    if config.CPU_NAME and config.CPU_FEATURES is None:
        out["warning"] = "NUMBA_CPU_NAME without NUMBA_CPU_FEATURES keeps the host's features"
    return out


@intrinsic
def popcount32(typingctx, x):
    """Hardware popcount of the low 32 bits of an integer (``llvm.ctpop.i32``; vpopcntd when
    vectorised). numba widens ``uint32 ^ uint32`` to 64 bits; the truncation lets LLVM keep
    the XOR in 32-bit lanes."""
    if isinstance(x, types.Integer) and x.bitwidth in (32, 64):

        def codegen(context, builder, sig, args):
            v = args[0]
            if v.type.width != 32:
                v = builder.trunc(v, ir.IntType(32))
            return builder.ctpop(v)

        return types.uint32(x), codegen
    return None


@intrinsic
def wide_vectors(typingctx):
    """Mark the calling function for 512-bit vectors (LLVM function attributes
    ``prefer-vector-width`` and ``min-legal-vector-width`` = 512). LLVM's default for this
    Xeon is 256-bit vectors; the pixel loop of the popcount GEMM runs faster at 512 bits
    (``benchmarks/engine_gemm.py``). Harmless on CPUs without AVX-512 (the backend never uses
    wider vectors than the target has). llvmlite only accepts its own list of attributes, so
    the two string attributes are added to the attribute set directly."""

    def codegen(context, builder, sig, args):
        attrs = builder.function.attributes
        for a in ('"prefer-vector-width"="512"', '"min-legal-vector-width"="512"'):
            set.add(attrs, a)
        return context.get_dummy_value()

    return types.void(), codegen


@intrinsic
def fma32(typingctx, a, b, c):
    """Fused a·b + c in float32 (``llvm.fma.f32``), one rounding."""
    if all(t == types.float32 for t in (a, b, c)):

        def codegen(context, builder, sig, args):
            return builder.fma(args[0], args[1], args[2])

        return types.float32(types.float32, types.float32, types.float32), codegen
    return None


def _vec_add_codegen(square: bool):
    def codegen(context, builder, sig, args):
        vt = ir.VectorType(ir.FloatType(), 32)
        d = context.make_array(sig.args[0])(context, builder, args[0]).data
        s = context.make_array(sig.args[2])(context, builder, args[2]).data
        dp = builder.gep(d, [context.cast(builder, args[1], sig.args[1], types.intp)])
        sp = builder.gep(s, [context.cast(builder, args[3], sig.args[3], types.intp)])
        dv = builder.bitcast(dp, vt.as_pointer())
        a = builder.load(dv, align=4)
        b = builder.load(builder.bitcast(sp, vt.as_pointer()), align=4)
        if square:
            b = builder.fmul(b, b)  # no fast-math flags: rounded, never contracted into an FMA
        builder.store(builder.fadd(a, b), dv, align=4)
        return context.get_dummy_value()

    return codegen


def _vec_add_typer(dst, doff, src, soff):
    ok = all(isinstance(a, types.Array) and a.dtype == types.float32 for a in (dst, src))
    if not ok or not isinstance(doff, types.Integer) or not isinstance(soff, types.Integer):
        return None
    return types.void(dst, doff, src, soff)


@intrinsic
def vadd32(typingctx, dst, doff, src, soff):
    """dst[doff:doff+32] += src[soff:soff+32] for float32 arrays, as one <32 x float> add
    (lane-wise, so each element gets exactly the scalar addition). The caller keeps both
    ranges in bounds and disjoint. An explicit vector because LLVM cannot prove the two
    arrays distinct and leaves the unrolled element loop scalar (``benchmarks/engine_gemm.py``)."""
    sig = _vec_add_typer(dst, doff, src, soff)
    return None if sig is None else (sig, _vec_add_codegen(False))


@intrinsic
def vsqadd32(typingctx, dst, doff, src, soff):
    """dst[doff:doff+32] += src[soff:soff+32]² (each square rounded to float32, then added)."""
    sig = _vec_add_typer(dst, doff, src, soff)
    return None if sig is None else (sig, _vec_add_codegen(True))


def _array_ptr(context, builder, sig, args, k, ik, elty):
    """Pointer to element args[ik] of array args[k], as a pointer to ``elty``."""
    d = context.make_array(sig.args[k])(context, builder, args[k]).data
    p = builder.gep(d, [context.cast(builder, args[ik], sig.args[ik], types.intp)])
    return builder.bitcast(p, elty.as_pointer())


def _vec_run_codegen(square: bool):
    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        vt = ir.VectorType(ir.FloatType(), 32)
        dv = _array_ptr(context, builder, sig, args, 0, 1, vt)
        sp = _array_ptr(context, builder, sig, args, 2, 3, ir.FloatType())
        n = context.cast(builder, args[4], sig.args[4], types.intp)
        a0 = builder.load(dv, align=4)
        entry = builder.basic_block
        loop = builder.append_basic_block("vrun32.loop")
        done = builder.append_basic_block("vrun32.done")
        builder.cbranch(builder.icmp_signed(">", n, ir.Constant(i64, 0)), loop, done)
        builder.position_at_end(loop)
        i = builder.phi(i64)
        a = builder.phi(vt)
        i.add_incoming(ir.Constant(i64, 0), entry)
        a.add_incoming(a0, entry)
        xp = builder.gep(sp, [builder.mul(i, ir.Constant(i64, 32))])
        x = builder.load(builder.bitcast(xp, vt.as_pointer()), align=4)
        if square:
            x = builder.fmul(x, x)  # no fast-math flags: rounded, never contracted into an FMA
        a_next = builder.fadd(a, x)
        i_next = builder.add(i, ir.Constant(i64, 1))
        i.add_incoming(i_next, loop)
        a.add_incoming(a_next, loop)
        builder.cbranch(builder.icmp_signed("<", i_next, n), loop, done)
        builder.position_at_end(done)
        res = builder.phi(vt)
        res.add_incoming(a0, entry)
        res.add_incoming(a_next, loop)
        builder.store(res, dv, align=4)
        return context.get_dummy_value()

    return codegen


def _vec_run_typer(dst, doff, src, soff, nsteps):
    sig = _vec_add_typer(dst, doff, src, soff)
    if sig is None or not isinstance(nsteps, types.Integer):
        return None
    return types.void(dst, doff, src, soff, nsteps)


@intrinsic
def vrun32(typingctx, dst, doff, src, soff, nsteps):
    """dst[doff:doff+32] += src[soff+32·s : soff+32·s+32] for s = 0 … nsteps−1 in turn: the
    additions of ``nsteps`` :func:`vadd32` calls, with the 32-float accumulator in registers over
    the loop (loaded and stored once) instead of each add waiting for the previous one's store.
    The caller keeps the ranges in bounds and disjoint."""
    sig = _vec_run_typer(dst, doff, src, soff, nsteps)
    return None if sig is None else (sig, _vec_run_codegen(False))


@intrinsic
def vsqrun32(typingctx, dst, doff, src, soff, nsteps):
    """:func:`vrun32` of the squares (each rounded to float32, then added): ``nsteps`` :func:`vsqadd32`."""
    sig = _vec_run_typer(dst, doff, src, soff, nsteps)
    return None if sig is None else (sig, _vec_run_codegen(True))


@intrinsic
def sign_pack_tile(typingctx, z, zoff, n, fb, C, r, c0, out, ooff):
    """16 pixels × 32 channels of FRN → TLU → sign, packed: for i < 16,
    out[ooff + i] = Σ_b [max(γ_c·(z[zoff + b·n + i]·r_c) + β_c, τ_c) ≥ 0] << b with c = c0 + b,
    γ_c = fb[C + c], β_c = fb[2C + c], τ_c = fb[4C + c], r_c = r[c]: the float32 operations of
    :func:`_frn_tlu_out`'s element loop (three roundings, numba's ``max``: τ if τ > t else t),
    as <16 x float> vectors with the 16 words kept in one register over the 32 channels,
    stored once. The caller keeps every index in bounds."""
    f4 = types.float32
    ok = (
        all(isinstance(a, types.Array) and a.dtype == f4 for a in (z, fb, r))
        and isinstance(out, types.Array)
        and out.dtype == types.uint32
        and all(isinstance(t, types.Integer) for t in (zoff, n, C, c0, ooff))
    )
    if not ok:
        return None
    sig = types.void(z, zoff, n, fb, C, r, c0, out, ooff)

    def codegen(context, builder, sig, args):
        i32, i64 = ir.IntType(32), ir.IntType(64)
        vf, vi = ir.VectorType(ir.FloatType(), 16), ir.VectorType(i32, 16)
        zp = _array_ptr(context, builder, sig, args, 0, 1, ir.FloatType())
        op = _array_ptr(context, builder, sig, args, 7, 8, vi)
        fbp = context.make_array(sig.args[3])(context, builder, args[3]).data
        rp = context.make_array(sig.args[5])(context, builder, args[5]).data
        n_, C_, c0_ = (context.cast(builder, args[k], sig.args[k], types.intp) for k in (2, 4, 6))
        zero = ir.Constant(vf, [0.0] * 16)
        bc = ir.Constant(vi, [0] * 16)

        def splat(x):
            u = ir.Constant(vf, ir.Undefined)
            return builder.shuffle_vector(builder.insert_element(u, x, ir.Constant(i32, 0)), u, bc)

        w = ir.Constant(vi, [0] * 16)
        for b in range(32):
            c = builder.add(c0_, ir.Constant(i64, b))
            g = builder.load(builder.gep(fbp, [builder.add(C_, c)]))
            be = builder.load(builder.gep(fbp, [builder.add(builder.mul(C_, ir.Constant(i64, 2)), c)]))
            tau = splat(builder.load(builder.gep(fbp, [builder.add(builder.mul(C_, ir.Constant(i64, 4)), c)])))
            rc = builder.load(builder.gep(rp, [c]))
            zv = builder.load(builder.bitcast(builder.gep(zp, [builder.mul(n_, ir.Constant(i64, b))]), vf.as_pointer()), align=4)
            t = builder.fadd(builder.fmul(splat(g), builder.fmul(zv, splat(rc))), splat(be))
            t = builder.select(builder.fcmp_ordered(">", tau, t), tau, t)  # numba's max(t, τ)
            bit = builder.zext(builder.fcmp_ordered(">=", t, zero), vi)
            w = builder.or_(w, builder.shl(bit, ir.Constant(vi, [b] * 16)))
        builder.store(w, op, align=4)
        return context.get_dummy_value()

    return sig, codegen


def _tile_byte_runs(builder, entry, rp, wp, roff_, P_, woff_, kw_, splat):
    """The K loop of :func:`xnor_tile` for targets without a 32-bit-lane vector popcount: per word
    and channel the popcounts of the bytes of r ^ w are added as bytes; after each run of
    TILE_BYTE_RUN words the four bytes of each 32-bit lane are summed into the lane's accumulator.
    The same integers as the 32-bit popcount (every byte sum stays below 256). The byte counts:

    * ``TILE_NIBBLE`` (x86 AVX2): two 16-entry table lookups (``vpshufb``) of the nibbles,
      popcount(r_lo ^ w_lo) + popcount(r_hi ^ w_hi); the row's nibbles are split once per word for
      all TILE_M channels and the weights' at load time (wp holds :func:`nibble_weights`, channel
      stride 2·kw), so a channel costs two broadcast loads, two xors, two shuffles and two byte adds
      per word (~8 vector operations with ``llvm.ctpop.v32i8``, which splits r ^ w per channel);
    * else ``llvm.ctpop`` of the bytes (a nibble-table shuffle on AVX-512BW, NEON ``cnt``, LLVM's
      bit trick on plain x86-64).

    Returns the TILE_M accumulators, builder positioned after the loop."""
    i8, i32, i64 = ir.IntType(8), ir.IntType(32), ir.IntType(64)
    vi, vb = ir.VectorType(i32, TILE_P), ir.VectorType(i8, 4 * TILE_P)
    if TILE_NIBBLE:
        pshufb = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vb, [vb, vb]), "llvm.x86.avx2.pshuf.b")
        lut = ir.Constant(vb, [bin(i % 16).count("1") for i in range(4 * TILE_P)])
        m4, s4 = ir.Constant(vi, [0x0F0F0F0F] * TILE_P), ir.Constant(vi, [4] * TILE_P)
    else:
        ctpop = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vb, [vb]), f"llvm.ctpop.v{4 * TILE_P}i8")

    def counts(w):
        r = builder.load(builder.bitcast(builder.gep(rp, [builder.add(roff_, builder.mul(w, P_))]), vi.as_pointer()), align=4)
        out = []
        if TILE_NIBBLE:
            rlo, rhi = builder.and_(r, m4), builder.and_(builder.lshr(r, s4), m4)
            w2 = builder.add(woff_, builder.shl(w, ir.Constant(i64, 1)))
            for j in range(TILE_M):
                o = builder.add(w2, builder.mul(kw_, ir.Constant(i64, 2 * j)))
                lo, hi = (builder.load(builder.gep(wp, [builder.add(o, ir.Constant(i64, h))])) for h in (0, 1))
                plo = builder.call(pshufb, [lut, builder.bitcast(builder.xor(rlo, splat(lo, vi)), vb)])
                out.append(builder.add(plo, builder.call(pshufb, [lut, builder.bitcast(builder.xor(rhi, splat(hi, vi)), vb)])))
        else:
            wrow = builder.add(woff_, w)
            for j in range(TILE_M):
                wv = builder.load(builder.gep(wp, [builder.add(wrow, builder.mul(kw_, ir.Constant(i64, j)))]))
                out.append(builder.call(ctpop, [builder.bitcast(builder.xor(r, splat(wv, vi)), vb)]))
        return out

    outer = builder.append_basic_block("xnor_tile.run")
    inner = builder.append_basic_block("xnor_tile.loop")
    widen = builder.append_basic_block("xnor_tile.widen")
    done = builder.append_basic_block("xnor_tile.done")
    builder.branch(outer)
    builder.position_at_end(outer)
    w0 = builder.phi(i64)
    w0.add_incoming(ir.Constant(i64, 0), entry)
    acc32 = []
    for _ in range(TILE_M):
        a = builder.phi(vi)
        a.add_incoming(ir.Constant(vi, [0] * TILE_P), entry)
        acc32.append(a)
    wend = builder.add(w0, ir.Constant(i64, TILE_BYTE_RUN))
    wend = builder.select(builder.icmp_signed("<", wend, kw_), wend, kw_)
    builder.branch(inner)
    builder.position_at_end(inner)
    w = builder.phi(i64)
    w.add_incoming(w0, outer)
    accb = []
    for _ in range(TILE_M):
        a = builder.phi(vb)
        a.add_incoming(ir.Constant(vb, [0] * 4 * TILE_P), outer)
        accb.append(a)
    newb = [builder.add(a, c) for a, c in zip(accb, counts(w))]
    w_next = builder.add(w, ir.Constant(i64, 1))
    w.add_incoming(w_next, inner)
    for a, n in zip(accb, newb):
        a.add_incoming(n, inner)
    builder.cbranch(builder.icmp_signed("<", w_next, wend), inner, widen)
    builder.position_at_end(widen)
    m8, m16 = ir.Constant(vi, [0x00FF00FF] * TILE_P), ir.Constant(vi, [0xFFFF] * TILE_P)
    s8, s16 = ir.Constant(vi, [8] * TILE_P), ir.Constant(vi, [16] * TILE_P)
    new32 = []
    for a32, b in zip(acc32, newb):
        v = builder.bitcast(b, vi)
        v = builder.add(builder.and_(v, m8), builder.and_(builder.lshr(v, s8), m8))  # byte pairs
        v = builder.add(builder.and_(v, m16), builder.lshr(v, s16))  # the lane's four bytes
        new32.append(builder.add(a32, v))
    w0.add_incoming(wend, widen)
    for a, n in zip(acc32, new32):
        a.add_incoming(n, widen)
    builder.cbranch(builder.icmp_signed("<", wend, kw_), outer, done)
    builder.position_at_end(done)
    return new32


@intrinsic
def xnor_tile(typingctx, rows, roff, P, wt, woff, kw, z, zoff, kk, bias, boff, epi):
    """One register tile of the popcount GEMM: TILE_M output channels × TILE_P pixels.

    For j < TILE_M and i < TILE_P: z[zoff + j·P + i] = float32(kk − 2·Σ_w popcount(
    rows[roff + w·P + i] ^ wt[woff + j·kw + w])), + bias[boff + j] if ``epi`` (one float32
    rounding, as torch). Written as LLVM IR with explicit <TILE_P x i32> vectors: the TILE_M
    accumulators live in registers for the whole loop over the kw words, so each row vector
    is loaded once for TILE_M xor/popcount/add triples and nothing is stored until the end.
    numba's loop vectoriser keeps the accumulators in memory instead (the 4-channel loop of
    :func:`_xnor_gemm`, 2.0–2.5× slower, ``benchmarks/engine_gemm.py``). Without VPOPCNTDQ
    (``TILE_BYTE_POPCOUNT``) the popcounts are summed in bytes and widened once per run of words
    (:func:`_tile_byte_runs`; same integers); with ``TILE_NIBBLE``, wt is :func:`nibble_weights`
    of the weights (channel j at woff + 2·j·kw). The caller keeps every index in bounds and kw ≥ 1."""
    sig = types.void(rows, roff, P, wt, woff, kw, z, zoff, kk, bias, boff, epi)

    def codegen(context, builder, sig, args):
        i32, i64 = ir.IntType(32), ir.IntType(64)
        vi, vf = ir.VectorType(i32, TILE_P), ir.VectorType(ir.FloatType(), TILE_P)
        data = [context.make_array(sig.args[k])(context, builder, args[k]).data for k in (0, 3, 6, 9)]
        rp, wp, zp, bp = data
        roff_, P_, woff_, kw_, zoff_, kk_, boff_ = (
            context.cast(builder, args[k], sig.args[k], types.intp) for k in (1, 2, 4, 5, 7, 8, 10)
        )
        epi_ = context.cast(builder, args[11], sig.args[11], types.boolean)
        ctpop = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vi, [vi]), f"llvm.ctpop.v{TILE_P}i32")
        lane0 = ir.Constant(i32, 0)
        bcast = ir.Constant(ir.VectorType(i32, TILE_P), [0] * TILE_P)

        def splat(x, vt):
            u = ir.Constant(vt, ir.Undefined)
            return builder.shuffle_vector(builder.insert_element(u, x, lane0), u, bcast)

        entry = builder.basic_block
        if TILE_BYTE_POPCOUNT:
            new = _tile_byte_runs(builder, entry, rp, wp, roff_, P_, woff_, kw_, splat)
        else:
            loop = builder.append_basic_block("xnor_tile.loop")
            done = builder.append_basic_block("xnor_tile.done")
            builder.branch(loop)
            builder.position_at_end(loop)
            w = builder.phi(i64)
            w.add_incoming(ir.Constant(i64, 0), entry)
            accs = []
            for _ in range(TILE_M):
                a = builder.phi(vi)
                a.add_incoming(ir.Constant(vi, [0] * TILE_P), entry)
                accs.append(a)
            rptr = builder.gep(rp, [builder.add(roff_, builder.mul(w, P_))])
            r = builder.load(builder.bitcast(rptr, vi.as_pointer()), align=4)
            wrow = builder.add(woff_, w)
            new = []
            for j, a in enumerate(accs):
                wv = builder.load(builder.gep(wp, [builder.add(wrow, builder.mul(kw_, ir.Constant(i64, j)))]))
                new.append(builder.add(a, builder.call(ctpop, [builder.xor(r, splat(wv, vi))])))
            w_next = builder.add(w, ir.Constant(i64, 1))
            w.add_incoming(w_next, loop)
            for a, n in zip(accs, new):
                a.add_incoming(n, loop)
            builder.cbranch(builder.icmp_signed("<", w_next, kw_), loop, done)
            builder.position_at_end(done)
        kkv = splat(builder.trunc(kk_, i32), vi)
        one = ir.Constant(vi, [1] * TILE_P)
        for j, a in enumerate(new):
            v = builder.sitofp(builder.sub(kkv, builder.shl(a, one)), vf)  # exact: |kk| < 2^24
            b = builder.load(builder.gep(bp, [builder.add(boff_, ir.Constant(i64, j))]))
            v = builder.select(epi_, builder.fadd(v, splat(b, vf)), v)
            zptr = builder.gep(zp, [builder.add(zoff_, builder.mul(P_, ir.Constant(i64, j)))])
            builder.store(v, builder.bitcast(zptr, vf.as_pointer()), align=4)
        return context.get_dummy_value()

    ok = (
        all(isinstance(a, types.Array) and a.dtype == types.uint32 for a in (rows, wt))
        and isinstance(z, types.Array)
        and z.dtype == types.float32
        and isinstance(bias, types.Array)
        and bias.dtype == types.float32
        and all(isinstance(t, types.Integer) for t in (roff, P, woff, kw, zoff, kk, boff))
    )
    return (sig, codegen) if ok else None


@njit(cache=True, error_model="numpy", inline="always")
def _tsum_lanes(x, off, n, lev, square):
    """The 32 lane sums of :func:`tsum` over x[off:off+n], n ≥ 8, left in lev[0:32] (lanes
    [accumulator k (4)][lane (8)]) before its final reduction; lev: (≥ 128,) f4 scratch."""
    nv = n // 8
    ilp = nv // 4
    cascade = ilp >= 16  # else levels 1-3 stay zero: adding them is exact, so skip it
    zero = F32(0.0)
    if cascade:
        lev[:128] = zero
    else:
        lev[:32] = zero
    i = 0
    while i + 16 <= ilp:
        if square:
            vsqrun32(lev, 0, x, off + i * 32, 16)
        else:
            vrun32(lev, 0, x, off + i * 32, 16)
        i += 16  # torch advances before the cascade test
        for j in range(1, 4):
            vadd32(lev, j * 32, lev, (j - 1) * 32)
            lev[(j - 1) * 32 : j * 32] = zero
            if (i & (15 << (j * 4))) != 0:
                break
    if square:
        vsqrun32(lev, 0, x, off + i * 32, ilp - i)
    else:
        vrun32(lev, 0, x, off + i * 32, ilp - i)
    if cascade:
        for j in range(1, 4):
            vadd32(lev, 0, lev, j * 32)
    for v in range(ilp * 4, nv):
        for ln in range(8):
            e = x[off + v * 8 + ln]
            lev[ln] = lev[ln] + (e * e if square else e)


@njit(cache=True, error_model="numpy", inline="always")
def _tsum_final(x, off, n, lanes, q, square):
    """The end of :func:`tsum`: the n mod 8 leftover elements of x[off:off+n], then the 8 lane
    totals ((l_k0 + l_k1) + l_k2) + l_k3 of lanes[q:q+32], added in turn."""
    s = F32(0.0)
    for t in range(n // 8 * 8, n):
        e = x[off + t]
        s = s + (e * e if square else e)
    if n >= 8:  # (below 8 the lanes are all zero and adding them is exact)
        for ln in range(8):
            s = s + (((lanes[q + ln] + lanes[q + 8 + ln]) + lanes[q + 16 + ln]) + lanes[q + 24 + ln])
    return s


@njit(cache=True, error_model="numpy")
def tsum(x, off, n, lev, square):
    """float32 sum of x[off:off+n] (of its squares, each rounded to float32, if ``square``) in
    the order of torch's CPU cascade sum (8 float lanes, 4-way ILP, 16-step level cascade) —
    bit-identical to ``torch.sum`` over a contiguous row (of ``x * x``) on an AVX2/AVX-512
    build (verified in tests). ``lev``: (128,) f4 scratch, laid out [level j (4)][accumulator
    k (4)][lane (8)], so each step is one 32-float vector add (runs of steps in registers,
    :func:`vrun32`)."""
    if n < 8:
        s = F32(0.0)
        for i in range(n):
            v = x[off + i]
            s = s + (v * v if square else v)
        return s
    _tsum_lanes(x, off, n, lev, square)
    return _tsum_final(x, off, n, lev, 0, square)


@njit(cache=True, error_model="numpy")
def _frn_rsqrt(z, off, n, eps, lev):
    """rsqrt(ν² + ε) with ν² = tsum(z²)/n over z[off:off+n] (float32, torch order)."""
    nu2 = tsum(z, off, n, lev, True) / F32(n)
    return F32(1.0) / np.sqrt(nu2 + eps)


@njit(cache=True, error_model="numpy")
def _frn_rsqrt_multi(z, C, n, eps, r, part):
    """r[c] = rsqrt(ν_c² + ε_c) for the C rows z[c·n:(c+1)·n] at once: the float32 order of
    :func:`tsum`, but the 32 lane sums of every channel go to ``part`` (≥ 32·C f4, + 128 of
    scratch when n ≥ CASCADE_N) and the final, sequential lane sums run channel after channel
    in one loop, so the CPU overlaps their dependency chains instead of paying each one per
    channel (the small late layers: 128 channels of 4–64 pixels; the 32 of 1024)."""
    wide_vectors()
    nv = n // 8
    ilp = nv // 4
    if n >= 8 and ilp >= 16:  # level cascade: per channel in the scratch after the C·32 lanes
        t = 32 * C
        for c in range(C):
            _tsum_lanes(z, c * n, n, part[t : t + 128], True)
            part[c * 32 : c * 32 + 32] = part[t : t + 32]
    elif n >= 8:
        part[: 32 * C] = F32(0.0)
        for c in range(C):
            o = c * n
            q = c * 32
            vsqrun32(part, q, z, o, ilp)
            for v in range(ilp * 4, nv):
                for ln in range(8):
                    e = z[o + v * 8 + ln]
                    part[q + ln] = part[q + ln] + e * e
    for c in range(C):
        s = _tsum_final(z, c * n, n, part, c * 32, True)
        r[c] = F32(1.0) / np.sqrt(s / F32(n) + eps[c])


@njit(cache=True, error_model="numpy")
def _fill_border(a, wp, cw, pad, value):
    """Set the ``pad``-wide border of each of the ``cw`` (wp, wp) word planes of ``a`` to ``value``."""
    for c in range(cw):
        o = c * wp * wp
        for y in range(wp):
            r = o + y * wp
            if y < pad or y >= wp - pad:
                for x in range(wp):
                    a[r + x] = value
            else:
                for x in range(pad):
                    a[r + x] = value
                    a[r + wp - 1 - x] = value


@njit(cache=True, error_model="numpy")
def _first_layer(img, f0, w0, fb, a_out, npad, xpad, z, lev, words):
    """Input FRN(1) → FP conv 1→C 3×3 (pad 1) → FRN → TLU → bits into ``a_out``.

    ``img`` (32, 32) uint8; f0 = [γ, β, ε(, bias_first)] of the input FRN (bias_first ≠ 0: the conv's
    FMA chain starts from the bias, else the bias is added after it); ``w0`` (C, 9) f4; ``fb``
    f4 [bias C | γ C | β C | ε C | τ C]; ``a_out`` uint32 (34·34·C/32) with +1 border.
    """
    wide_vectors()
    H = PATCH
    n = H * H
    C = w0.shape[0]
    # input: u8 / 255 (true division, as torch), FRN(1)
    for i in range(n):
        z[i] = F32(img.flat[i]) / F32(255.0)
    r = _frn_rsqrt(z, 0, n, f0[2], lev)
    hp = H + 2
    xpad[: hp * hp] = F32(0.0)
    for y in range(H):
        for x in range(H):
            xpad[(y + 1) * hp + x + 1] = f0[0] * (z[y * H + x] * r) + f0[1]
    # conv: FMA chain over (kh, kw) from 0, then + bias (oneDNN's AVX-512 order), or from the bias
    # (its AVX2 order); vectorised over x, two output rows per pass (twice the independent FMA chains
    # in flight: the 9-FMA chain is latency-bound; 1.25-1.3x faster here, same order per output)
    bias_first = f0.shape[0] > 3 and f0[3] != F32(0.0)
    for c in range(C):
        b = fb[c]
        w = w0[c]
        a0 = b if bias_first else F32(0.0)
        b_after = F32(0.0) if bias_first else b
        for y in range(0, H, 2):
            o = c * n + y * H
            for x in range(H):
                acc = a0
                acc2 = a0
                for kh in range(3):
                    for kw in range(3):
                        wv = w[kh * 3 + kw]
                        q = (y + kh) * hp + kw + x
                        acc = fma32(xpad[q], wv, acc)
                        acc2 = fma32(xpad[q + hp], wv, acc2)
                z[o + x] = acc + b_after
                z[o + H + x] = acc2 + b_after
    _frn_tlu_out(z, fb, C, H, a_out, npad, MODE_BITS, xpad, 0, lev, words)


@njit(cache=True, error_model="numpy")
def _frn_tlu_out(z, fb, C, H, a_out, npad, mode, fout, fblk, lev, words):
    """FRN + TLU of z (C, H·H) f4; sign bits into a_out (mode 0, with a +1 border of
    ``npad``) or the TLU output into fout (mode 1): channels-last (H, W, C), or with ``fblk``
    in 2×2 blocks (H/2, W/2, 2, 2, C), which is the im2col of the float tail's first 2×2
    stride-2 conv, so the tail reads it without a transpose (mode 1 overwrites z with the TLU
    output on the way: channel-major vector passes, then a 16-channel blocked transpose).

    fb = [bias C | γ C | β C | ε C | τ C]; per channel t = max(γ·(z·r) + β, τ),
    r = 1/sqrt(ν² + ε), each operation rounded to float32 as torch does; the bits of 16 pixels ×
    32 channels at a time in registers (:func:`sign_pack_tile`) when 16 divides H·H. ``lev``: f4
    scratch of at least 32·C + 128 (:func:`_frn_rsqrt_multi`; a smaller one takes :func:`tsum`
    per channel)."""
    wide_vectors()
    n = H * H
    r = np.empty(C, np.float32)
    if lev.size >= 32 * C + 128:  # (a smaller scratch takes the per-channel loop)
        _frn_rsqrt_multi(z, C, n, fb[3 * C : 4 * C], r, lev)
    else:
        for c in range(C):  # written out, not _frn_rsqrt: that call per channel measured 1.4–1.7× slower
            nu2 = tsum(z, c * n, n, lev, True) / F32(n)
            r[c] = F32(1.0) / np.sqrt(nu2 + fb[3 * C + c])
    g = fb[C : 2 * C]
    be = fb[2 * C : 3 * C]
    tau = fb[4 * C : 5 * C]
    if mode != MODE_BITS:  # channels-last (H, W, C) for the batched float tail
        un = U64(n)
        for c in range(C):  # TLU in place, one vectorised pass per channel
            o = U64(c * n)
            gc, rc, bc, tc = g[c], r[c], be[c], tau[c]
            for i in range(un):
                z[o + i] = max(gc * (z[o + i] * rc) + bc, tc)
        h2 = H // 2
        for c0 in range(0, C, 16):  # then the transpose, 16 channels (one cache line) per pixel
            m = U64(min(16, C - c0))
            for y in range(H):
                for x in range(H):
                    q = ((y >> 1) * h2 + (x >> 1)) * 4 + (y & 1) * 2 + (x & 1) if fblk else y * H + x
                    qo = U64(q * C + c0)
                    zo = U64(c0 * n + y * H + x)
                    for c in range(m):
                        fout[qo + c] = z[zo + c * un]
        return
    wp = H + 2 * npad
    cw = C // 32
    _fill_border(a_out, wp, cw, npad, np.uint32(0xFFFFFFFF))
    for wi in range(cw):
        o = wi * wp * wp + npad * wp + npad
        zo = wi * 32 * n
        if H % 16 == 0:  # 16-pixel runs of a row: packed in registers, straight into the plane
            for y in range(H):
                for x0 in range(0, H, 16):
                    sign_pack_tile(z, zo + y * H + x0, n, fb, C, r, wi * 32, a_out, o + y * wp + x0)
        else:
            if n % 16 == 0:
                for i0 in range(0, n, 16):
                    sign_pack_tile(z, zo + i0, n, fb, C, r, wi * 32, words, i0)
            else:
                words[:n] = 0
                for b in range(32):  # one vectorised pass per channel: bit b of every pixel's word
                    c = wi * 32 + b
                    gc, rc, bc, tc = g[c], r[c], be[c], tau[c]
                    sh = np.uint32(b)
                    for i in range(n):
                        t = max(gc * (z[c * n + i] * rc) + bc, tc)
                        words[i] = np.uint32(words[i] | (np.uint32(t >= F32(0.0)) << sh))  # keeps 32-bit lanes
            for y in range(H):
                ao, wo = U64(o + y * wp), U64(y * H)
                for x in range(U64(H)):
                    a_out[ao + x] = words[wo + x]


@njit(cache=True, error_model="numpy")
def _im2col_t(a_in, rows, hin_p, cw, k, s, hout):
    """Transposed im2col of planar bit words: rows[j, p] = the word of tap/word j
    (j = (k_h·k + k_w)·cw + c) under output pixel p. For stride 1 every (j, output row)
    is a contiguous copy. The copy loops index with uint64: with signed indices numba adds a
    negative-index wrap-around to every access and LLVM leaves the copy scalar (5–17× slower,
    same words)."""
    P = hout * hout
    plane = hin_p * hin_p
    j = 0
    uh, us = U64(hout), U64(s)
    for kh in range(k):
        for kw in range(k):
            for c in range(cw):
                src = c * plane + kh * hin_p + kw
                dst = j * P
                for oy in range(hout):
                    sr = U64(src + oy * s * hin_p)
                    dr = U64(dst + oy * hout)
                    if s == 1:
                        for ox in range(uh):
                            rows[dr + ox] = a_in[sr + ox]
                    else:
                        for ox in range(uh):
                            rows[dr + ox] = a_in[sr + ox * us]
                j += 1


@njit(cache=True, error_model="numpy")
def _xnor_gemm(rows, wt, wn, P, kw, cout, kk, acc, z, bias, epi):
    """z[co, p] = float32(K − 2·Σ_w popcount(rows[w, p] ^ wt[co, w])), the ±1 dot product;
    with ``epi`` also + bias[co] (one float32 rounding, as torch).

    rows (kw, P) uint32 (transposed im2col), wt (C_out, kw) uint32; wn = nibble_weights(wt) where
    ``TILE_NIBBLE`` (else unused, may be empty); acc ≥ 4·P uint32.
    When P is a multiple of TILE_P, blocks of TILE_M channels run as register tiles
    (:func:`xnor_tile`). The remaining channels (and every channel when P is not a multiple of
    TILE_P) take the older loop: four output channels per pass, each row word loaded once for
    four popcounts, the inner loop over output pixels with the weight words broadcast, so LLVM
    vectorises it to vpopcntd on 32-bit lanes (the explicit uint32 casts keep numba from
    widening them to 64 bits), accumulators in memory. Variants (the 4-channel loop, 64-bit
    words, pixel tiles, numba-level register blocking) in ``benchmarks/engine_gemm.py``."""
    wide_vectors()
    c0 = 0
    if P % TILE_P == 0 and kw > 0:
        c0 = cout - cout % TILE_M
        for co in range(0, c0, TILE_M):
            for p0 in range(0, P, TILE_P):
                if TILE_NIBBLE:
                    xnor_tile(rows, p0, P, wn, 2 * co * kw, kw, z, co * P + p0, kk, bias, co, epi)
                else:
                    xnor_tile(rows, p0, P, wt, co * kw, kw, z, co * P + p0, kk, bias, co, epi)
    c4 = c0 + (cout - c0) // 4 * 4
    for co in range(c0, c4, 4):
        acc[: 4 * P] = 0
        w0 = co * kw
        for w in range(kw):
            v0, v1, v2, v3 = wt[w0 + w], wt[w0 + kw + w], wt[w0 + 2 * kw + w], wt[w0 + 3 * kw + w]
            o = w * P
            for p in range(P):
                r = rows[o + p]
                acc[p] = np.uint32(acc[p] + popcount32(r ^ v0))
                acc[P + p] = np.uint32(acc[P + p] + popcount32(r ^ v1))
                acc[2 * P + p] = np.uint32(acc[2 * P + p] + popcount32(r ^ v2))
                acc[3 * P + p] = np.uint32(acc[3 * P + p] + popcount32(r ^ v3))
        _gemm_out(acc, co, 4, P, kk, z, bias, epi)
    for co in range(c4, cout):
        acc[:P] = 0
        for w in range(kw):
            wv = wt[co * kw + w]
            o = w * P
            for p in range(P):
                acc[p] = np.uint32(acc[p] + popcount32(rows[o + p] ^ wv))
        _gemm_out(acc, co, 1, P, kk, z, bias, epi)


@njit(cache=True, error_model="numpy")
def _xnor_gemm_small(rows, wtt, P, kw, cout, kk, acc, z, bias, epi):
    """:func:`_xnor_gemm` for layers with few output pixels (the 2×2 convs: P = 16, 4, 1),
    vectorised over output channels instead: wtt (kw, C_out) uint32 is the transposed
    weight matrix; acc ≥ C_out uint32. Same z (C_out, P) and the same float32 rounding."""
    wide_vectors()
    uc = U64(cout)
    for p in range(P):
        acc[:cout] = 0
        for w in range(kw):
            r = rows[w * P + p]
            o = U64(w * cout)
            for co in range(uc):  # uint64 index: vectorised without numba's wrap-around test
                acc[co] = np.uint32(acc[co] + popcount32(r ^ wtt[o + co]))
        for co in range(cout):
            v = F32(kk - 2 * np.int64(acc[co]))
            z[co * P + p] = v + bias[co] if epi else v


@njit(cache=True, error_model="numpy")
def _gemm_out(acc, co, m, P, kk, z, bias, epi):
    """Epilogue of ``m`` output channels from co: popcounts → ±1 dot products (+ bias)."""
    for j in range(m):
        o = (co + j) * P
        a = j * P
        if epi:
            b = bias[co + j]
            for p in range(P):
                z[o + p] = F32(kk - 2 * np.int64(acc[a + p])) + b
        else:
            for p in range(P):
                z[o + p] = F32(kk - 2 * np.int64(acc[a + p]))


@njit(cache=True, error_model="numpy")
def _layer_gemm(tab, rows, wbits, acc, z, bias, epi):
    """The popcount GEMM of one layer from its im2col ``rows``: the channel-vectorised kernel
    when the layer has a transposed weight copy (≤ SMALL_P output pixels), else the pixel one."""
    P, kw, cout = tab[T_HOUT] * tab[T_HOUT], tab[T_KW], tab[T_COUT]
    if tab[T_WTOFF] >= 0:
        wtt = wbits[tab[T_WTOFF] : tab[T_WTOFF] + kw * cout]
        _xnor_gemm_small(rows, wtt, P, kw, cout, tab[T_KK], acc, z, bias, epi)
    else:
        wt = wbits[tab[T_WOFF] : tab[T_WOFF] + kw * cout]
        wn = wbits[tab[T_WNOFF] : tab[T_WNOFF] + 2 * kw * cout] if tab[T_WNOFF] >= 0 else wbits[:0]
        _xnor_gemm(rows, wt, wn, P, kw, cout, tab[T_KK], acc, z, bias, epi)


@njit(cache=True, error_model="numpy")
def _binary_layer(tab, a_in, a_out, wbits, fpar, rows, acc, z, fout, head_out, lev, words):
    """One binary conv → (FRN → TLU → bits | floats) or → head threshold bits."""
    cout, k, s = tab[T_COUT], tab[T_K], tab[T_S]
    hin_p = tab[T_HIN] + 2 * tab[T_PAD]
    hout, cw = tab[T_HOUT], tab[T_CW]
    P = hout * hout
    _im2col_t(a_in, rows, hin_p, cw, k, s, hout)
    fo = tab[T_FOFF]
    mode = tab[T_MODE]
    scal = tab[T_SCAL]
    fb = fpar[fo:]
    _layer_gemm(tab, rows, wbits, acc, z, fb, mode != MODE_HEAD and scal == 0)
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
                z[o + p] = v + b
    _frn_tlu_out(z, fb, cout, hout, a_out, tab[T_NPAD], mode, fout, tab[T_FBLK], lev, words)


@njit(cache=True, parallel=True, error_model="numpy")
def frn_tlu_cl(y, g, be, eps, tau):
    """In-place FRN + TLU of channels-last float32 y (B, H·W, C) for the float tail:
    y = max(γ·(y·r) + β, τ), r = 1/sqrt(mean_HW(y²) + ε), per patch and channel (ν² summed in
    float64; the tail is not bit-exact with torch, its outputs agree to ~1e-7)."""
    B, n, C = y.shape
    for b in prange(B):
        acc = np.zeros(C, np.float64)
        for i in range(n):
            for c in range(C):
                v = y[b, i, c]
                acc[c] += v * v
        r = np.empty(C, np.float32)
        for c in range(C):
            r[c] = F32(1.0) / np.sqrt(F32(acc[c] / n) + eps[c])
        for i in range(n):
            for c in range(C):
                y[b, i, c] = max(g[c] * (y[b, i, c] * r[c]) + be[c], tau[c])


@njit(cache=True, error_model="numpy")
def aligned_empty(n, dtype):
    """Uninitialised (n,) array of a 4-byte dtype whose data start on a 64-byte boundary (one
    cache line; a 512-bit load from it never splits)."""
    buf = np.empty(n + 16, dtype)
    off = ((64 - buf.ctypes.data % 64) % 64) // 4
    return buf[off : off + n]


@njit(cache=True, parallel=True, error_model="numpy")
def run_trunk(imgs, f0, w0, fb0, npad0, tabs, wbits, fpar, out_float, out_bits, chunk):
    """The binary part of the net for each patch (parallel over chunks of patches).

    imgs (N, 32, 32) uint8; tabs (L, N_COLS) int64 binary-layer table; wbits uint32 (all
    binary weights, each layer (C_out, kw)); fpar f4 per-layer [bias|γ|β|ε|τ|scales], or
    [thr|pol] of a binary head (integers, exact in float32).
    out_float (N, H·W·C) f4 (channels last) for a float tail, or out_bits (N, D/8) uint8 for a binary head.
    """
    N = imgs.shape[0]
    L = tabs.shape[0]
    nchunks = (N + chunk - 1) // chunk
    for ci in prange(nchunks):
        a0 = aligned_empty(A_MAX, np.uint32)
        a1 = aligned_empty(A_MAX, np.uint32)
        rows = aligned_empty(ROWS_MAX, np.uint32)
        acc = aligned_empty(ACC_MAX, np.uint32)
        z = aligned_empty(Z_MAX, np.float32)
        xpad = np.empty(34 * 34, np.float32)
        lev = np.empty(LEV_MAX, np.float32)
        words = np.empty(1024, np.uint32)
        for n in range(ci * chunk, min(N, (ci + 1) * chunk)):
            _first_layer(imgs[n], f0, w0, fb0, a0, npad0, xpad, z, lev, words)
            src, dst = a0, a1
            for li in range(L):
                _binary_layer(tabs[li], src, dst, wbits, fpar, rows, acc, z, out_float[n], out_bits[n], lev, words)
                src, dst = dst, src


from ..jitcache import fast_cache_loads  # noqa: E402

fast_cache_loads(globals())  # cache hits without numba's registry refresh (didymosnet.jitcache)
