"""The realism measure (didymosnet.eval.realism): a domain classifier that is at chance on one
distribution split in two and near 100 % on two clearly different ones."""

import numpy as np

from didymosnet.eval.realism import STAT_NAMES, domain_gap, patch_statistics, radial_spectrum


def _smooth(rng, n):
    import cv2

    x = rng.normal(128, 40, (n, 32, 32)).astype(np.float32)
    return np.clip([cv2.GaussianBlur(p, (0, 0), 3.0) * 4 - 384 for p in x], 0, 255).astype(np.uint8)


def test_statistics_shape_and_names():
    p = np.random.default_rng(0).integers(0, 256, (5, 32, 32), dtype=np.uint8)
    s = patch_statistics(p)
    assert s.shape == (5, len(STAT_NAMES)) and np.isfinite(s).all()


def test_chance_on_the_same_distribution_and_high_on_different_ones():
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 256, (1200, 32, 32), dtype=np.uint8)
    same = domain_gap(noise[:600], noise[600:], n_max=600)
    assert 35 <= same["accuracy"] <= 65
    diff = domain_gap(noise[:600], _smooth(rng, 600), n_max=600)
    assert diff["accuracy"] > 95
    assert abs(diff["smd_rendered_minus_real"]["grad_p50"]) > 1


def test_radial_spectrum_falls_for_a_smooth_image():
    import cv2

    img = cv2.GaussianBlur(np.random.default_rng(2).normal(0, 1, (256, 256)).astype(np.float32), (0, 0), 3.0)
    f, p = radial_spectrum(img)
    assert f[0] < f[-1] and p[1] > p[-1]
