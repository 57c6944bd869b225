import time

import cv2
import numpy as np
import pytest

from didymosnet.features.cut import Pyramid, cut_keypoints, cut_patches
from didymosnet.features.detect import detect_sift


def _img(n=256, seed=0, blur=0.0):
    rng = np.random.default_rng(seed)
    img = (rng.random((n, n)) * 255).astype(np.uint8)
    return cv2.GaussianBlur(img, (0, 0), blur) if blur else img


def test_side32_is_exact_crop():
    img = _img()
    x0, y0 = 100, 40
    p = cut_patches(img, [[x0 + 15.5, y0 + 15.5]], 32, [0.0])
    assert p.shape == (1, 32, 32) and p.dtype == np.uint8
    assert np.array_equal(p[0], img[y0 : y0 + 32, x0 : x0 + 32])
    f = cut_patches(img.astype(np.float32), [[x0 + 15.5, y0 + 15.5]], 32, None, dtype=np.float32)
    assert np.array_equal(f[0], img[y0 : y0 + 32, x0 : x0 + 32].astype(np.float32))


def test_rotation_convention():
    img = _img()
    c = [[120 + 15.5, 90 + 15.5]]
    up = cut_patches(img, c, 32, [0.0])[0]
    # angle +90 deg: keypoint direction points up on screen -> patch is the upright one
    # turned clockwise
    assert np.array_equal(cut_patches(img, c, 32, [np.pi / 2])[0], np.rot90(up, -1))
    assert np.array_equal(cut_patches(img, c, 32, [-np.pi / 2])[0], np.rot90(up, 1))
    assert np.array_equal(cut_patches(img, c, 32, [np.pi])[0], np.rot90(up, 2))
    assert np.array_equal(cut_patches(img, c, 32, [np.pi / 2], upright=True)[0], up)


def test_side64_is_downsampled_crop():
    img = _img(blur=3.0)
    x0, y0 = 60, 80
    p = cut_patches(img, [[x0 + 31.5, y0 + 31.5]], 64, [0.0], dtype=np.float32)[0]
    box = img[y0 : y0 + 64, x0 : x0 + 64].astype(np.float32).reshape(32, 2, 32, 2).mean((1, 3))
    assert np.abs(p - box).mean() < 1.0
    # and a 90 deg turn at this scale still maps rows to columns
    p90 = cut_patches(img, [[x0 + 31.5, y0 + 31.5]], 64, [np.pi / 2], dtype=np.float32)[0]
    assert np.abs(p90 - np.rot90(p, -1)).max() < 1e-3


def test_antialiasing():
    """A checkerboard at the Nyquist frequency must average to grey when cut 8x smaller,
    not alias into a pattern."""
    yy, xx = np.mgrid[:512, :512]
    board = (((xx + yy) % 2) * 255).astype(np.uint8)
    p = cut_patches(board, [[255.5, 255.5]], 256, [0.3], dtype=np.float32)[0]
    assert abs(p.mean() - 127.5) < 3 and p.std() < 3


def test_borders_and_empty():
    img = np.full((50, 50), 200, np.uint8)
    rep = cut_patches(img, [[0.0, 0.0]], 32, None, border="replicate")
    zero = cut_patches(img, [[0.0, 0.0]], 32, None, border="zero")
    assert rep.min() == 200 and zero[0, 0, 0] == 0 and zero[0, -1, -1] == 200
    assert cut_patches(img, np.zeros((0, 2)), 32).shape == (0, 32, 32)
    with pytest.raises(ValueError):
        cut_patches(img, [[1.0, 1.0]], 0.0)
    with pytest.raises(ValueError):
        cut_patches(img, [[1.0, 1.0]], 8.0, border="wrap")


def test_matches_per_keypoint_reference():
    """Vectorised, level-grouped cutting equals cutting keypoints one by one."""
    img = _img(300, 2, blur=1.0)
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 300, (200, 2))
    side = rng.uniform(5, 150, 200)
    ang = rng.uniform(-np.pi, np.pi, 200)
    pyr = Pyramid(img)
    allp = cut_patches(pyr, xy, side, ang)
    one = np.stack([cut_patches(img, xy[i : i + 1], side[i], ang[i : i + 1])[0] for i in range(0, 200, 7)])
    assert np.array_equal(allp[::7], one)


def test_cut_keypoints_sift_side():
    img = _img(256, 4, blur=2.0)
    kp = detect_sift(img, 50)
    p = cut_keypoints(img, kp)
    assert p.shape == (len(kp), 32, 32)
    q = cut_patches(img, kp.xy, 16 * kp.scale, kp.angle)
    assert np.array_equal(p, q)


def test_speed_5000_keypoints():
    img = _img(1024, 5, blur=1.0)
    rng = np.random.default_rng(0)
    xy = rng.uniform(10, 1010, (5000, 2))
    side = rng.uniform(8, 200, 5000)
    ang = rng.uniform(-np.pi, np.pi, 5000)
    cut_patches(img, xy, side, ang)
    n = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        best = min(_cpu_time(img, xy, side, ang) for _ in range(3))
    finally:
        cv2.setNumThreads(n)
    # CPU time (robust to other jobs on the machine): ~40 ms single-threaded for the 60 ms
    # target; a per-keypoint loop costs ~2 s
    assert best < 0.15


def _cpu_time(*a):
    t = time.process_time()
    cut_patches(*a)
    return time.process_time() - t
