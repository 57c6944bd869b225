"""Engine kernels: torch-order float32 sum, hardware popcount in the generated code."""

import re

import numpy as np
import pytest

from didymosnet.engine import _kernels as K


@pytest.mark.parametrize("n", [4, 16, 64, 256, 1024, 8, 24, 520, 4096])
def test_tsum_matches_torch_sum(n):
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(n)
    x = (rng.standard_normal((200, n)) * 3 + 1).astype(np.float32) ** 2
    lev = np.zeros(128, np.float32)
    ours = np.array([K.tsum(row, 0, n, lev, False) for row in x], np.float32)
    ref = torch.from_numpy(x).sum(dim=1).numpy()
    np.testing.assert_array_equal(ours, ref)
    y = np.sqrt(x) * np.where(rng.random(x.shape) < 0.5, -1, 1).astype(np.float32)
    sq = np.array([K.tsum(row, 0, n, lev, True) for row in y], np.float32)  # squares on the fly
    np.testing.assert_array_equal(sq, torch.from_numpy(y).pow(2).sum(dim=1).numpy())
    naive = x.astype(np.float64).sum(1).astype(np.float32)
    assert n < 16 or (ours != naive).any()  # the order matters: the test can fail


def test_gemm_uses_the_targets_popcount():
    """The GEMM compiles to the popcount of the numba target (kernel_target): 16-lane vpopcntd on
    AVX-512 VPOPCNTDQ, the POPCNT instruction on e.g. Haswell (plus the nibble tile's 256-bit vpshufb
    wherever AVX2 lacks VPOPCNTDQ), a bit-trick expansion on plain x86-64."""
    from numba import njit

    f = njit(K._xnor_gemm.py_func, error_model="numpy")  # uncached copy, so the asm is inspectable
    rows = np.zeros(64 * 9, np.uint32)
    z = np.zeros(32 * 64, np.float32)
    wt = np.zeros(32 * 9, np.uint32)
    f(rows, wt, K.nibble_weights(wt), 64, 9, 32, 288, np.zeros(4 * 64, np.uint32), z, np.zeros(160, np.float32), True)
    asm = "\n".join(f.inspect_asm().values())
    target = K.kernel_target()
    assert ("nibble" in target["gemm_tile"]) == K.TILE_NIBBLE
    if K.TILE_NIBBLE:  # x86 AVX2 without VPOPCNTDQ: the register tile's table lookups
        assert re.search(r"vpshufb\s.*%ymm", asm) and K.TILE_P == 8
    cpu = target["cpu_name"]
    if "NEON" in target["popcount"]:  # AArch64: the byte popcount of ASIMD
        assert re.search(r"\bcnt\s+v\d+\.(8|16)b", asm)
    elif "AVX-512" in target["popcount"]:
        assert re.search(r"vpopcntd\s+%zmm", asm)  # 32-bit lanes, not widened to 64; 512-bit vectors
    elif "POPCNT" in target["popcount"] or cpu in ("haswell", "skylake", "broadwell", "znver2", "znver3"):
        assert re.search(r"\bpopcnt[lq]?\s", asm) and not re.search(r"vpopcnt", asm)
    elif cpu in ("x86-64", "generic"):
        assert not re.search(r"popcnt", asm)  # no popcount instruction: LLVM's bit-trick expansion
    np.testing.assert_array_equal(z[:64], 288)  # all-zero bits agree everywhere: dot = K


def test_gemm_matches_numpy():
    rng = np.random.default_rng(3)
    P, kw, cout = 50, 9, 37  # a channel count that is not a multiple of 4 runs the remainder loop
    rows = rng.integers(0, 2**32, P * kw, dtype=np.uint64).astype(np.uint32)
    wt = rng.integers(0, 2**32, cout * kw, dtype=np.uint64).astype(np.uint32)
    z = np.zeros(cout * P, np.float32)
    K._xnor_gemm(rows, wt, K.nibble_weights(wt), P, kw, cout, kw * 32, np.zeros(4 * P, np.uint32), z, z, False)
    rb = np.unpackbits(rows.reshape(kw, P).T.copy().view(np.uint8), axis=1).astype(np.int64) * 2 - 1
    wb = np.unpackbits(wt.reshape(cout, kw).view(np.uint8), axis=1).astype(np.int64) * 2 - 1
    np.testing.assert_array_equal(z.reshape(cout, P), (wb @ rb.T).astype(np.float32))


def test_tsum_is_vectorised():
    """The float sum runs on vectors of the target: AVX (ymm/zmm) where it has them, SSE (xmm) on x86-64,
    ASIMD on AArch64."""
    from numba import njit

    f = njit(K.tsum.py_func, error_model="numpy")
    x = np.ones(1024, np.float32)
    assert f(x, 0, 1024, np.zeros(128, np.float32), False) == 1024
    asm = "\n".join(f.inspect_asm().values())
    if "NEON" in K.kernel_target()["popcount"]:  # AArch64: 4-lane ASIMD adds
        assert re.search(r"\bfadd\s+v\d+\.4s", asm)
    elif K.kernel_target()["cpu_name"] in ("x86-64", "generic"):
        assert re.search(r"\baddps\s.*%xmm", asm)
    else:
        assert re.search(r"vaddps\s.*%[yz]mm", asm)


def test_popcount_scalar():
    from numba import njit

    from didymosnet.features.match import popcount64

    @njit
    def pc(x):
        return popcount64(x)

    @njit
    def pc32(a, b):
        return K.popcount32(a ^ b)  # numba types uint32 ^ uint32 as 64-bit: the low 32 bits count

    for v in (0, 1, 0xFFFFFFFFFFFFFFFF, 0x8000000000000001, 123456789):
        assert pc(np.uint64(v)) == bin(v).count("1")
    for a, b in ((0, 0xFFFFFFFF), (0x80000001, 1), (123456789, 987654321)):
        assert pc32(np.uint32(a), np.uint32(b)) == bin(a ^ b).count("1")


@pytest.mark.parametrize("P", [1, 4, 16])
def test_small_gemm_matches_gemm(P):
    rng = np.random.default_rng(P)
    kw, cout = 16, 130
    rows = rng.integers(0, 2**32, P * kw, dtype=np.uint64).astype(np.uint32)
    wt = rng.integers(0, 2**32, cout * kw, dtype=np.uint64).astype(np.uint32)
    bias = rng.standard_normal(cout).astype(np.float32)
    a, b = np.zeros(cout * P, np.float32), np.zeros(cout * P, np.float32)
    K._xnor_gemm(rows, wt, K.nibble_weights(wt), P, kw, cout, kw * 32, np.zeros(4 * P, np.uint32), a, bias, True)
    wtt = np.ascontiguousarray(wt.reshape(cout, kw).T).reshape(-1)
    K._xnor_gemm_small(rows, wtt, P, kw, cout, kw * 32, np.zeros(cout, np.uint32), b, bias, True)
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a)) > 10


@pytest.mark.parametrize(
    "P,cout,kw", [(64, 37, 9), (256, 16, 9), (16, 130, 9), (32, 16, 36), (16, 8, 62), (16, 8, 1), (16, 8, 31)]
)
def test_register_tile_gemm_matches_numpy(P, cout, kw):
    """P a multiple of TILE_P runs the register tiles; channels past a multiple of TILE_M the
    4-channel and 1-channel loops; with and without the bias epilogue. kw past TILE_BYTE_RUN
    (36, 62) and at it (31) covers the runs of the byte-popcount tile (targets without VPOPCNTDQ,
    e.g. the forced Haswell run); all-ones words give the largest byte counts."""
    rng = np.random.default_rng(P + cout + kw)
    rows = rng.integers(0, 2**32, P * kw, dtype=np.uint64).astype(np.uint32)
    wt = rng.integers(0, 2**32, cout * kw, dtype=np.uint64).astype(np.uint32)
    rows[: 2 * P] = 0  # rows of zeros against all-ones weights: every byte counts 8
    wt[:kw] = 0xFFFFFFFF
    bias = rng.standard_normal(cout).astype(np.float32)
    rb = np.unpackbits(rows.reshape(kw, P).T.copy().view(np.uint8), axis=1).astype(np.int64) * 2 - 1
    wb = np.unpackbits(wt.reshape(cout, kw).view(np.uint8), axis=1).astype(np.int64) * 2 - 1
    dot = (wb @ rb.T).astype(np.float32)
    for epi in (False, True):
        z = np.full(cout * P, np.nan, np.float32)
        K._xnor_gemm(rows, wt, K.nibble_weights(wt), P, kw, cout, kw * 32, np.zeros(4 * P, np.uint32), z, bias, epi)
        np.testing.assert_array_equal(z.reshape(cout, P), dot + bias[:, None] if epi else dot)


@pytest.mark.parametrize("n", [1, 4, 16, 24, 64, 200, 256, 504, 512, 1024, 1100])
def test_multi_channel_frn_sum_matches_tsum(n):
    """Below CASCADE_N one partial-sum pass; from it on (the 32×32 layers) tsum's level cascade per channel."""
    rng = np.random.default_rng(n)
    C = 40
    z = (rng.standard_normal(C * n) * 30).astype(np.float32)
    eps = rng.uniform(1e-6, 1e-3, C).astype(np.float32)
    lev = np.zeros(128, np.float32)
    f = np.float32
    ref = np.array([f(1) / np.sqrt(f(f(K.tsum(z, c * n, n, lev, True)) / f(n)) + eps[c]) for c in range(C)])
    r = np.zeros(C, np.float32)
    K._frn_rsqrt_multi(z, C, n, eps, r, np.full(32 * C + 128, np.nan, np.float32))
    np.testing.assert_array_equal(r, ref)
    naive = (1 / np.sqrt((z.reshape(C, n).astype(np.float64) ** 2).mean(1) + eps)).astype(np.float32)
    assert n < 16 or (r != naive).any()  # float32 order matters, so the comparison can fail


def _frn_tlu_bits_ref(z, fb, C, H):
    """numpy float32 reference of FRN → TLU → sign (the same three roundings; ν² from tsum), as
    (C, H, H) booleans."""
    f = np.float32
    n = H * H
    lev = np.zeros(128, np.float32)
    zc = z[: C * n].reshape(C, n)
    r = np.array([f(1) / np.sqrt(f(K.tsum(z, c * n, n, lev, True)) / f(n) + fb[3 * C + c]) for c in range(C)], np.float32)
    g, be, tau = fb[C : 2 * C, None], fb[2 * C : 3 * C, None], fb[4 * C : 5 * C, None]
    t = g * (zc * r[:, None]) + be
    t = np.where(tau > t, tau, t)  # numba's max(t, τ)
    return (t >= 0).reshape(C, H, H)


@pytest.mark.parametrize("H,C,npad", [(32, 32, 1), (16, 64, 1), (8, 128, 1), (4, 128, 0), (2, 128, 0), (16, 32, 0)])
def test_frn_tlu_sign_bits_match_reference(H, C, npad):
    """The packed sign bits of _frn_tlu_out (register tiles of 16 pixels × 32 channels where 16
    divides H·H, the per-channel loop otherwise) against a numpy float32 reference, bit for bit,
    and the +1 border. z holds integers + a bias (as a binary conv's output) with many ties at 0."""
    rng = np.random.default_rng(H * C)
    n = H * H
    z = (rng.integers(-40, 41, C * n) + np.repeat(rng.standard_normal(C) * 4, n)).astype(np.float32)
    z[rng.random(C * n) < 0.05] = 0
    fb = np.concatenate(
        [
            rng.standard_normal(C),  # bias (already in z)
            1 + 0.5 * rng.standard_normal(C),  # γ (some negative)
            0.3 * rng.standard_normal(C),  # β
            rng.uniform(1e-6, 1e-3, C),  # ε
            rng.standard_normal(C) * 0.3 - 0.2,  # τ (some ≥ 0: channel all ones)
        ]
    ).astype(np.float32)
    fb[2 * C : 2 * C + 4] = 0  # β = 0: FRN output ±0 where z = 0
    wp = H + 2 * npad
    a = np.zeros(C // 32 * wp * wp + 7, np.uint32)
    lev = np.zeros(K.LEV_MAX, np.float32)
    K._frn_tlu_out(z, fb, C, H, a, npad, K.MODE_BITS, z, 0, lev, np.zeros(1024, np.uint32))
    planes = a[: C // 32 * wp * wp].reshape(C // 32, wp, wp)
    inner = planes[:, npad : wp - npad, npad : wp - npad]
    bits = (inner[:, None] >> np.arange(32, dtype=np.uint32)[None, :, None, None]) & 1
    ref = _frn_tlu_bits_ref(z, fb, C, H)
    np.testing.assert_array_equal(bits.reshape(C, H, H).astype(bool), ref)
    assert 0.2 < ref.mean() < 0.8
    if npad:
        border = planes.copy()
        border[:, npad : wp - npad, npad : wp - npad] = 0xFFFFFFFF
        assert (border == 0xFFFFFFFF).all()
    assert (a[-7:] == 0).all()  # nothing written past the planes


@pytest.mark.parametrize(
    "hin,cw,k,s,pad", [(32, 1, 3, 1, 1), (32, 1, 3, 2, 1), (16, 2, 3, 1, 1), (8, 4, 3, 1, 1), (4, 4, 2, 2, 0), (2, 8, 2, 1, 0)]
)
def test_im2col_matches_numpy(hin, cw, k, s, pad):
    rng = np.random.default_rng(hin + cw)
    hp = hin + 2 * pad
    hout = (hp - k) // s + 1
    a = rng.integers(0, 2**32, cw * hp * hp, dtype=np.uint64).astype(np.uint32)
    rows = np.zeros(k * k * cw * hout * hout + 5, np.uint32)
    K._im2col_t(a, rows, hp, cw, k, s, hout)
    pl = a.reshape(cw, hp, hp)
    ref = np.stack(
        [
            pl[c, kh : kh + s * hout : s, kw : kw + s * hout : s].reshape(-1)
            for kh in range(k)
            for kw in range(k)
            for c in range(cw)
        ]
    )
    np.testing.assert_array_equal(rows[:-5].reshape(ref.shape), ref)
    assert (rows[-5:] == 0).all()


@pytest.mark.parametrize("fblk", [0, 1])
def test_frn_tlu_float_output_matches_reference(fblk):
    """Mode 1 (the TLU output channels-last for DidymosNet's float tail, plain or in 2×2 blocks)
    against the numpy float32 reference, bit for bit."""
    rng = np.random.default_rng(fblk)
    C, H = 128, 8
    n = H * H
    z = (rng.integers(-60, 61, C * n) + 0.25).astype(np.float32)
    fb = np.concatenate(
        [
            np.zeros(C),
            1 + 0.5 * rng.standard_normal(C),
            0.3 * rng.standard_normal(C),
            rng.uniform(1e-6, 1e-3, C),
            rng.standard_normal(C) * 0.3 - 0.2,
        ]
    ).astype(np.float32)
    f = np.float32
    lev = np.zeros(128, np.float32)
    r = np.array([f(1) / np.sqrt(f(K.tsum(z, c * n, n, lev, True)) / f(n) + fb[3 * C + c]) for c in range(C)], np.float32)
    t = fb[C : 2 * C, None] * (z.reshape(C, n) * r[:, None]) + fb[2 * C : 3 * C, None]
    t = np.where(fb[4 * C :, None] > t, fb[4 * C :, None], t).reshape(C, H, H)
    ref = t.transpose(1, 2, 0)  # (H, W, C)
    if fblk:
        ref = ref.reshape(H // 2, 2, H // 2, 2, C).transpose(0, 2, 1, 3, 4)
    out = np.full(C * n, np.nan, np.float32)
    K._frn_tlu_out(
        z,
        fb,
        C,
        H,
        np.zeros(1, np.uint32),
        0,
        K.MODE_FLOAT,
        out,
        fblk,
        np.zeros(K.LEV_MAX, np.float32),
        np.zeros(1024, np.uint32),
    )
    np.testing.assert_array_equal(out, ref.reshape(-1))
