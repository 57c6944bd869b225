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
    ours = np.array([K.tsum(row, 0, n, lev) for row in x], np.float32)
    ref = torch.from_numpy(x).sum(dim=1).numpy()
    np.testing.assert_array_equal(ours, ref)
    naive = x.astype(np.float64).sum(1).astype(np.float32)
    assert n < 16 or (ours != naive).any()  # the order matters: the test can fail


def _has_vpopcntdq() -> bool:
    try:
        return "avx512_vpopcntdq" in open("/proc/cpuinfo").read()
    except OSError:
        return False


@pytest.mark.skipif(not _has_vpopcntdq(), reason="CPU lacks AVX-512 VPOPCNTDQ")
def test_gemm_uses_vector_popcount():
    from numba import njit

    f = njit(K._xnor_gemm.py_func, error_model="numpy")  # uncached copy, so the asm is inspectable
    rows = np.zeros(64 * 5, np.uint64)
    z = np.zeros(32 * 64, np.float32)
    f(rows, np.zeros(32 * 5, np.uint64), 64, 5, 32, 320, np.zeros(64, np.uint64), z, np.zeros(160, np.float32),
      z.copy(), True)
    asm = "\n".join(f.inspect_asm().values())
    assert re.search(r"vpopcntq\s+%[yz]mm", asm)
    np.testing.assert_array_equal(z[:64], 320)  # all-zero bits agree everywhere: dot = K


def test_popcount_scalar():
    from numba import njit

    @njit
    def pc(x):
        return K.popcount64(x)

    for v in (0, 1, 0xFFFFFFFFFFFFFFFF, 0x8000000000000001, 123456789):
        assert pc(np.uint64(v)) == bin(v).count("1")
