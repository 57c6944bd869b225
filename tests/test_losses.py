"""Losses against a direct numpy evaluation of the paper's equations on hand-built batches."""

import math

import numpy as np
import pytest
import torch

from didymosnet.metrics import fpr95, pose_auc
from didymosnet.train.losses import (
    ALPHA,
    MARGIN,
    hardest_negatives,
    hybrid_normaliser,
    hybrid_triplet_loss,
    knn_mask,
    l2_regularizer,
    normalized_hamming_distance,
    sos_regularizer,
    total_loss,
)


def unit(x):
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def batch(p=7, d=5, seed=0):
    rng = np.random.default_rng(seed)
    a = unit(rng.normal(size=(p, d)))
    b = unit(a + 0.6 * rng.normal(size=(p, d)))
    return a, b


def np_sh(x, y, z):
    return (ALPHA * (1 - x @ y) + np.linalg.norm(x - y)) / z


def np_triplet(a, b):
    """Direct loop over the paper's equations."""
    p = len(a)
    z = hybrid_normaliser()
    B = [("a", i) for i in range(p)] + [("b", i) for i in range(p)]
    vec = lambda s: a[s[1]] if s[0] == "a" else b[s[1]]
    total = 0.0
    for k in range(p):
        cand = [s for s in B if s[1] != k]  # B without d_k and d'_k
        dk_v = min(cand, key=lambda s: np.linalg.norm(vec(s) - b[k]))  # d_k^∨
        dpk_v = min(cand, key=lambda s: np.linalg.norm(a[k] - vec(s)))  # d'_k^∨
        if np.linalg.norm(vec(dk_v) - b[k]) < np.linalg.norm(a[k] - vec(dpk_v)):
            n0, n1 = vec(dk_v), b[k]
        else:
            n0, n1 = a[k], vec(dpk_v)
        total += max(0.0, MARGIN + np_sh(a[k], b[k], z) - np_sh(n0, n1, z))
    return total / p


def np_sos(a, b, k=8):
    p = len(a)
    da = np.linalg.norm(a[:, None] - a[None], axis=-1)
    db = np.linalg.norm(b[:, None] - b[None], axis=-1)
    out = 0.0
    for i in range(p):
        oa = [j for j in np.argsort(da[i]) if j != i][:k]
        ob = [j for j in np.argsort(db[i]) if j != i][:k]
        zset = set(oa) | set(ob)
        out += math.sqrt(sum((da[i, j] - db[i, j]) ** 2 for j in zset))
    return out / p


def test_normaliser_bounds_gradient():
    z = hybrid_normaliser(2.0)
    assert 2.7 < z < 2.8
    theta = np.linspace(0, np.pi, 10001)
    g = np.gradient((2 * (1 - np.cos(theta)) + 2 * np.sin(theta / 2)) / z, theta)
    assert np.abs(g).max() <= 1.0 + 1e-3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_triplet_matches_numpy(seed):
    a, b = batch(seed=seed)
    got = hybrid_triplet_loss(torch.tensor(a), torch.tensor(b)).item()
    assert got == pytest.approx(np_triplet(a, b), rel=1e-6, abs=1e-8)


def test_hardest_negative_hand_built():
    # 3 pairs in 2-D; d'_0's nearest non-matching descriptor is d_1 (anchor side)
    a = unit(np.array([[1.0, 0.0], [0.9, 0.5], [-1.0, 0.0]]))
    b = unit(np.array([[0.8, 0.6], [0.0, 1.0], [-1.0, -0.2]]))
    hn = hardest_negatives(torch.tensor(a), torch.tensor(b))
    # for k = 0: nearest to d'_0 among {d1, d2, d'1, d'2} is d_1 (index 1);
    # nearest to d_0 among the same set is d_1 too, at distance |d0-d1| > |d1-d'0|
    assert hn.index[0].item() == 1
    assert bool(hn.anchor_side[0]) == (np.linalg.norm(a[1] - b[0]) < np.linalg.norm(a[0] - a[1]))
    # for k = 2 the only close descriptors are its own pair -> negative is far
    assert hn.index[2].item() not in (2, 5)
    # every chosen negative is never the pair itself
    for k in range(3):
        assert hn.index[k].item() not in (k, k + 3)


def test_sos_matches_numpy_and_neighbour_set():
    a, b = batch(p=12, d=6, seed=3)
    got = sos_regularizer(torch.tensor(a), torch.tensor(b), k=4).item()
    assert got == pytest.approx(np_sos(a, b, k=4), rel=1e-6)
    m = knn_mask(torch.tensor(a), 4).numpy()
    da = np.linalg.norm(a[:, None] - a[None], axis=-1)
    for i in range(12):
        expect = set([j for j in np.argsort(da[i]) if j != i][:4])
        assert set(np.flatnonzero(m[i])) == expect
        assert not m[i, i]


def test_l2_regularizer():
    x0 = torch.tensor([[3.0, 4.0], [1.0, 0.0]])
    x1 = torch.tensor([[0.0, 1.0], [0.0, 2.0]])
    assert l2_regularizer(x0, x1).item() == pytest.approx(((5 - 1) ** 2 + (1 - 2) ** 2) / 2)


def test_hamming_identity():
    rng = np.random.default_rng(0)
    b0 = np.where(rng.random((20, 256)) < 0.5, -1.0, 1.0)
    b1 = np.where(rng.random((20, 256)) < 0.5, -1.0, 1.0)
    d = 256
    l2 = np.linalg.norm(b0 / np.sqrt(d) - b1 / np.sqrt(d), axis=1)
    ham = normalized_hamming_distance(torch.tensor(b0), torch.tensor(b1)).numpy()
    np.testing.assert_allclose(l2, ham, rtol=1e-12)
    np.testing.assert_allclose(ham, 2 * np.sqrt((b0 != b1).sum(1)) / np.sqrt(d))


def test_total_loss_terms():
    a, b = batch(p=10, d=8, seed=5)
    out = total_loss(torch.tensor(a), torch.tensor(b), torch.tensor(3 * a), torch.tensor(2 * b), binary=False)
    assert out["loss"].item() == pytest.approx(np_triplet(a, b) + np_sos(a, b) + 0.1 * 1.0, rel=1e-6)
    sgn = torch.tensor(np.sign(a + 1e-9))
    outb = total_loss(sgn, torch.tensor(np.sign(b + 1e-9)), None, None, binary=True)
    assert outb["l2"].item() == 0.0


def test_fpr95_hand_computed():
    # 20 positives with distances 0.05..1.00, negatives 0.5..2.4 step 0.1
    pos = np.arange(1, 21) * 0.05
    neg = np.arange(5, 25) * 0.1
    d = np.concatenate([pos, neg])
    y = np.concatenate([np.ones(20), np.zeros(20)])
    # 95% of 20 = 19 positives -> threshold = 19th smallest = 0.95 -> negatives <= 0.95: 0.5..0.9 = 5 of 20
    assert fpr95(d, y) == pytest.approx(5 / 20)
    assert fpr95(np.r_[0.1, 0.2, 0.9], np.r_[1, 1, 0]) == 0.0
    with pytest.raises(ValueError):
        fpr95([0.1], [1])


def test_pose_auc_known_errors():
    errs = [1.0, 3.0, 7.0, 180.0]
    a5, a10, a20 = pose_auc(errs)
    # recall steps: 0 until 1deg, .25 at 1, .5 at 3, .75 at 7 ... integral up to 5:
    # trapezoids (0,0)-(1,.25): .125; (1,.25)-(3,.5): .75; (3,.5)-(5,.5): 1.0 -> 1.875/5
    assert a5 == pytest.approx(1.875 / 5)
    # up to 10 the curve is linear from (3, .5) to (7, .75), then flat at .75:
    # .125 + .75 + (.5 + .75)/2*4 + .75*3 = 5.625
    assert a10 == pytest.approx(5.625 / 10)
    assert a20 == pytest.approx((5.625 + 0.75 * 10) / 20)
    assert pose_auc([]) == [0.0, 0.0, 0.0]
