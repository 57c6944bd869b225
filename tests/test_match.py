"""Mutual-NN matcher against a brute-force numpy reference and OpenCV's BFMatcher."""

import numpy as np
import pytest

from didymosnet.features.match import match_mutual_nn


def brute(d0, d1, ratio=None):
    if d0.dtype == np.uint8:
        D = np.unpackbits(d0[:, None, :] ^ d1[None, :, :], axis=2).sum(2).astype(np.float64)
    else:
        D = np.sqrt(((d0[:, None, :].astype(np.float64) - d1[None, :, :]) ** 2).sum(2))
    r = D.argmin(1)
    c = D.argmin(0)
    i = np.arange(len(d0))
    keep = c[r] == i
    if ratio is not None:
        s = np.sort(D, axis=1)
        keep &= s[:, 0] < ratio * s[:, 1]
    return np.stack([i[keep], r[keep]], 1), D[i[keep], r[keep]]


def _pair_bits(n0, n1, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, (n0, 32), dtype=np.uint8)
    b = rng.integers(0, 256, (n1, 32), dtype=np.uint8)
    k = min(n0, n1) // 2
    flips = (rng.random((k, 256)) < 0.08).astype(np.uint8)
    b[:k] = a[:k] ^ np.packbits(flips, axis=1)
    return a, b[rng.permutation(n1)]


@pytest.mark.parametrize("n0, n1", [(300, 400), (1, 50), (64, 1), (257, 129)])
def test_hamming_vs_bruteforce(n0, n1):
    a, b = _pair_bits(n0, n1, seed=n0)
    m, d = match_mutual_nn(a, b)
    mr, dr = brute(a, b)
    np.testing.assert_array_equal(m, mr)
    np.testing.assert_array_equal(d, dr.astype(np.float32))
    assert m.dtype == np.int64 and d.dtype == np.float32


def test_hamming_vs_opencv():
    cv2 = pytest.importorskip("cv2")
    a, b = _pair_bits(500, 600, seed=3)
    m, d = match_mutual_nn(a, b)
    cm = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(a, b)
    ref = np.array(sorted((x.queryIdx, x.trainIdx, x.distance) for x in cm))
    assert len(m) >= 250
    np.testing.assert_array_equal(m, ref[:, :2].astype(np.int64))
    np.testing.assert_array_equal(d, ref[:, 2].astype(np.float32))


def test_ratio_and_ties():
    a, b = _pair_bits(200, 300, seed=5)
    for ratio in (0.6, 0.8, 1.0):
        m, d = match_mutual_nn(a, b, ratio=ratio)
        mr, _ = brute(a, b, ratio)
        np.testing.assert_array_equal(m, mr)
    same = np.zeros((3, 32), np.uint8)  # all tie: lowest index wins, as OpenCV
    m, _ = match_mutual_nn(same, same)
    np.testing.assert_array_equal(m, [[0, 0]])


@pytest.mark.parametrize("dim", [128, 256])
def test_float_vs_bruteforce(dim):
    rng = np.random.default_rng(dim)
    a = rng.standard_normal((300, dim)).astype(np.float32)
    b = np.concatenate([a[:150] + 0.3 * rng.standard_normal((150, dim)), rng.standard_normal((200, dim))])
    b = b.astype(np.float32)
    m, d = match_mutual_nn(a, b)
    mr, dr = brute(a, b)
    np.testing.assert_array_equal(m, mr)
    np.testing.assert_allclose(d, dr, rtol=1e-4)
    m, _ = match_mutual_nn(a, b, ratio=0.8)
    np.testing.assert_array_equal(m, brute(a, b, 0.8)[0])


def test_empty_and_errors():
    e8 = np.zeros((0, 32), np.uint8)
    f = np.zeros((5, 128), np.float32)
    for d0, d1 in ((e8, np.zeros((4, 32), np.uint8)), (np.zeros((4, 32), np.uint8), e8), (np.zeros((0, 128), np.float32), f)):
        m, d = match_mutual_nn(d0, d1)
        assert m.shape == (0, 2) and m.dtype == np.int64 and d.shape == (0,) and d.dtype == np.float32
    with pytest.raises(ValueError, match="do not match"):
        match_mutual_nn(np.zeros((2, 32), np.uint8), f)
    with pytest.raises(ValueError, match="ratio"):
        match_mutual_nn(f, f, ratio=1.5)
    with pytest.raises(ValueError, match=r"\(N, D\)"):
        match_mutual_nn(np.zeros(5), f)
