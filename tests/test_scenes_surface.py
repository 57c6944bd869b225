"""Procedural relief: the kernel's gradient is the gradient of its height (smooth domes and angular blocks)."""

import numpy as np
import pytest

from didymosnet.scenes.surface import SurfaceDetail


def _fd_agreement(detail: SurfaceDetail, n: int = 1000) -> float:
    """Share of random points where grad h matches central differences of h (h is max-combined,
    so a few points sit on a ridge where it has no gradient)."""
    L = detail.scale
    X = np.random.default_rng(0).uniform(-20 * L, 20 * L, (n, 3))
    _, g = detail.height(X)
    eps = 1e-6 * L
    fd = np.empty_like(g)
    for j in range(3):
        d = np.zeros(3)
        d[j] = eps
        fd[:, j] = (detail.height(X + d)[0] - detail.height(X - d)[0]) / (2 * eps)
    err = np.linalg.norm(g - fd, axis=1) / (np.linalg.norm(fd, axis=1) + 1e-3)
    return float((err < 1e-3).mean())


@pytest.mark.parametrize("kw", [{}, {"boulder_facets": 7}, {"boulder_facets": 7, "boulder_texture": 0.2}])
def test_gradient_matches_finite_differences(kw):
    d = SurfaceDetail.for_body("bennu", 30.0, seed=3, boulder_octaves=5, max_per_cell=4, **kw)
    assert _fd_agreement(d) > 0.97


def test_facets_and_texture_change_the_boulders_only_when_set():
    base = SurfaceDetail.for_body("bennu", 30.0, seed=3)
    same = SurfaceDetail.for_body("bennu", 30.0, seed=3, boulder_facets=0, boulder_texture=0.0)
    X = np.random.default_rng(1).uniform(-20, 20, (5000, 3))
    h0, h1 = base.height(X)[0], same.height(X)[0]
    assert np.array_equal(h0, h1)  # defaults: the session-10 surface, bit for bit
    cut = SurfaceDetail.for_body("bennu", 30.0, seed=3, boulder_facets=7).height(X)[0]
    # planes only cut the ellipsoids: blocks are never higher than the domes they are cut from
    # (the relief's other terms are the same), and some are lower
    assert (cut <= h0 + 1e-12).all() and (cut < h0 - 1e-6).mean() > 0.05


def test_albedo_grain_adds_fine_albedo_texture_only_when_set():
    """``albedo_grain`` adds albedo octaves below the coarse three: nearby points (L/400 apart) then differ
    far more, while the relief and the default surface stay bit for bit."""
    base = SurfaceDetail.for_body("eros", 30.0, seed=2)
    grain = SurfaceDetail.for_body("eros", 30.0, seed=2, albedo_grain=0.05)
    X = np.random.default_rng(4).uniform(-20, 20, (4000, 3))
    dX = X + base.scale / 400 * np.array([1.0, 0.0, 0.0])
    h0, _, a0 = base.height(X, albedo=True)
    h1, _, a1 = grain.height(X, albedo=True)
    assert np.array_equal(h0, h1)  # albedo only
    assert np.array_equal(a0, SurfaceDetail.for_body("eros", 30.0, seed=2, albedo_grain=0.0).height(X, albedo=True)[2])
    step0 = np.abs(base.height(dX, albedo=True)[2] - a0).mean()
    step1 = np.abs(grain.height(dX, albedo=True)[2] - a1).mean()
    assert step1 > 5 * step0
    assert abs(a1.mean() - a0.mean()) < 0.02  # zero-mean octaves: the body's albedo is kept
