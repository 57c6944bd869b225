"""The engine against the PyTorch models in eval mode (bit-exact binary descriptors, cos ≥ 0.9999 float).

Weights are made non-trivial first (fresh FRN/TLU/BN are degenerate): FRN γ/β, TLU τ,
learned ε, biases and BN running statistics are perturbed at random, then a few SGD steps
are taken in train mode. Patches are cut from a real NEAR MSI Eros frame (random positions,
scales and orientations) plus synthetic corner cases (constant, saturated, edges at the border).
"""

import numpy as np
from paths import EROS_CLOSE
import pytest

torch = pytest.importorskip("torch")

from didymosnet.engine import Engine  # noqa: E402
from didymosnet.engine.export import export_model  # noqa: E402
from didymosnet.features.match import match_mutual_nn  # noqa: E402
from didymosnet.models import build_model, pack_binary, prepare_patches  # noqa: E402

FRAME = EROS_CLOSE  # bundled real NEAR MSI frame (didymosnet.data)


def nontrivial(name: str, seed: int = 0, sgd_steps: int = 2):
    """A zoo model with perturbed normalisation parameters and a few small SGD steps, in eval mode.

    FRN γ ≈ 1 ± 0.3, β ~ N(0, 0.3²), TLU τ ~ N(−0.4, 0.3²) (mostly active), learned ε ~ U(0, 1e-3),
    biases ~ N(0, 0.05²) for full-precision convs and N(0, 2²) for binary ones (their outputs
    are integers of magnitude ~√K), BN running mean/var perturbed."""
    from didymosnet.nn import BinaryConv2d

    torch.manual_seed(seed)
    m = build_model(name)
    g = torch.Generator().manual_seed(seed + 1)
    m.train()
    opt = torch.optim.SGD(m.parameters(), lr=1e-3)
    x = torch.rand(64, 1, 32, 32, generator=g)
    target = torch.randn(64, m.dim, generator=g)
    for _ in range(sgd_steps):
        opt.zero_grad()
        (m(x) * target).mean().backward()
        opt.step()
    binary_bias = {id(mod.bias) for mod in m.modules() if isinstance(mod, BinaryConv2d) and mod.bias is not None}
    with torch.no_grad():
        for pname, p in m.named_parameters():
            if pname.endswith("tau"):
                p.copy_(torch.randn(p.shape, generator=g) * 0.3 - 0.4)
            elif "eps_learned" in pname:
                p.copy_(torch.rand(p.shape, generator=g) * 1e-3)
            elif pname.endswith(".weight") and p.ndim == 4 and p.shape[0] == 1:  # FRN γ
                p.add_(torch.randn(p.shape, generator=g) * 0.3)
            elif pname.endswith(".bias") and p.ndim == 4:  # FRN β
                p.copy_(torch.randn(p.shape, generator=g) * 0.3)
            elif pname.endswith(".bias"):
                p.copy_(torch.randn(p.shape, generator=g) * (2.0 if id(p) in binary_bias else 0.05))
            elif "scale_" in pname:
                p.copy_(1 + 0.3 * torch.randn(p.shape, generator=g))
        m.head_norm.running_mean.add_(torch.randn(m.dim, generator=g) * 0.5)
        m.head_norm.running_var.mul_(torch.rand(m.dim, generator=g) * 3 + 0.5)
    return m.eval()


def _frame():
    import cv2

    from didymosnet.features.io import read_gray

    img = read_gray(FRAME)
    return cv2.resize(img, (1024, 1024), interpolation=cv2.INTER_CUBIC)


def realistic_patches(n: int, seed: int = 0) -> np.ndarray:
    """n uint8 32×32 patches: random crops (position, side 12–120 px, angle) of the frame + corner cases."""
    from didymosnet.features.cut import cut_patches

    rng = np.random.default_rng(seed)
    img = _frame()
    xy = rng.uniform(0, 1024, (n, 2))
    side = rng.uniform(12, 120, n)
    ang = rng.uniform(-np.pi, np.pi, n)
    p = cut_patches(img, xy, side, ang)
    special = [
        np.zeros((32, 32), np.uint8),
        np.full((32, 32), 255, np.uint8),
        np.tile(np.arange(32, dtype=np.uint8) * 8, (32, 1)),
    ]
    edge = np.zeros((32, 32), np.uint8)
    edge[:, :1] = 255  # an edge on the border column
    special.append(edge)
    special.append(edge.T.copy())
    corner = np.zeros((32, 32), np.uint8)
    corner[-2:, -2:] = 200
    special.append(corner)
    k = min(len(special), n)
    p[:k] = np.stack(special[:k])
    return p


def torch_describe(model, patches: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        out = []
        for i in range(0, len(patches), 2048):
            out.append(model(prepare_patches(patches[i : i + 2048])))
        d = torch.cat(out)
    return pack_binary(d) if model.binary_descriptor else d.numpy()


@pytest.fixture(scope="module")
def patches10k():
    return realistic_patches(10_000)


def _engine(model, tmp_path, **conf):
    path = tmp_path / f"{model.name}.dnet"
    export_model(model, path)
    return Engine.load(path, **conf)


def _varying_sign_fraction(model, patches):
    """Per binary layer: the fraction of its input (channel, y, x) positions whose sign varies
    across the patches (shows the weights are not degenerate; fresh FRN/TLU give ~0)."""
    from didymosnet.nn import BinaryConv2d

    fr = []

    def hook(mod, inp):
        f = (inp[0] >= 0).float().mean(0)
        fr.append(float(((f > 0.02) & (f < 0.98)).float().mean()))

    hooks = [m.register_forward_pre_hook(hook) for m in model.modules() if isinstance(m, BinaryConv2d)]
    with torch.no_grad():
        model(prepare_patches(patches))
    for h in hooks:
        h.remove()
    return fr


def test_pmp_bit_identical_10k(patches10k, tmp_path):
    model = nontrivial("didymosnet_pmp")
    var = _varying_sign_fraction(model, patches10k[:512])
    assert len(var) == 8 and min(var) > 0.3, var
    eng = _engine(model, tmp_path, threads=2)
    got = eng.describe(patches10k)
    ref = torch_describe(model, patches10k)
    assert got.shape == (10_000, 32) and got.dtype == np.uint8
    bits = np.unpackbits(ref, axis=1)
    assert 0.2 < bits.mean() < 0.8 and (bits.std(axis=0) > 0.1).mean() > 0.9  # not a constant descriptor
    n_diff = int(np.unpackbits(got ^ ref).sum())
    assert n_diff == 0, f"{n_diff} of {bits.size} bits differ"


@pytest.mark.parametrize("name", ["didymosnet_pm"])
def test_pm_bit_identical(name, patches10k, tmp_path):
    model = nontrivial(name, seed=3)
    p = patches10k[:1500]
    got = _engine(model, tmp_path).describe(p)
    ref = torch_describe(model, p)
    assert min(_varying_sign_fraction(model, p[:512])) > 0.3
    assert (np.unpackbits(ref, axis=1).std(axis=0) > 0.1).mean() > 0.5
    assert int(np.unpackbits(got ^ ref).sum()) == 0


@pytest.fixture(scope="module")
def sift_pair():
    """Patches of SIFT keypoints in the frame and in a rotated (5°), scaled (1.05) second view."""
    import cv2

    from didymosnet.features.cut import cut_keypoints
    from didymosnet.features.detect import detect_sift

    img = _frame()
    h, w = img.shape
    img2 = cv2.warpAffine(img, cv2.getRotationMatrix2D((w / 2, h / 2), 5.0, 1.05), (w, h))
    return cut_keypoints(img, detect_sift(img, 500)), cut_keypoints(img2, detect_sift(img2, 500))


@pytest.mark.parametrize("name", ["didymosnet", "didymosnet_scale_k", "didymosnet_scale_ijk"])
def test_float_cosine_and_matches(name, sift_pair, tmp_path):
    model = nontrivial(name, seed=7)
    eng = _engine(model, tmp_path)
    p1, p2 = sift_pair
    e1, e2 = eng.describe(p1), eng.describe(p2)
    t1, t2 = torch_describe(model, p1), torch_describe(model, p2)
    cos = np.concatenate([(e1 * t1).sum(1), (e2 * t2).sum(1)])
    assert cos.min() >= 0.9999, cos.min()
    np.testing.assert_allclose(np.linalg.norm(e1, axis=1), 1, atol=1e-5)
    me, _ = match_mutual_nn(e1, e2)
    mt, _ = match_mutual_nn(t1, t2)
    assert len(me) > 50
    np.testing.assert_array_equal(me, mt)


def test_threads_and_batch_independence(tmp_path):
    model = nontrivial("didymosnet_pmp", seed=11)
    eng = _engine(model, tmp_path)
    p = realistic_patches(300, seed=2)
    a = eng.describe(p, threads=1)
    b = eng.describe(p, threads=2)
    one = eng.describe(p[7:8])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(one, a[7:8])
    np.testing.assert_array_equal(eng.describe(p[:, None]), a)  # (N, 1, 32, 32) accepted


def test_default_threads_are_every_core_and_restored(monkeypatch):
    """Engine default ``threads`` 0: describe runs at NUMBA_NUM_THREADS (as OpenCV's SIFT uses the
    cores), an explicit count is honoured, and the caller's numba setting comes back afterwards."""
    import numba

    from didymosnet.engine import runtime

    seen = []
    with runtime.threads(0):
        seen.append(numba.get_num_threads())
    with runtime.threads(1):
        seen.append(numba.get_num_threads())
    assert seen == [numba.config.NUMBA_NUM_THREADS, 1]
    assert runtime.Engine.default_conf["threads"] == 0
    numba.set_num_threads(1)
    try:
        with runtime.threads(0):
            assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS
        assert numba.get_num_threads() == 1
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_empty_and_bad_input(tmp_path):
    for name, cols, dt in (("didymosnet_pmp", 32, np.uint8), ("didymosnet", 128, np.float32)):
        eng = _engine(build_model(name).eval(), tmp_path)
        out = eng.describe(np.zeros((0, 32, 32), np.uint8))
        assert out.shape == (0, cols) and out.dtype == dt
        assert eng.describe(np.zeros((1, 32, 32), np.uint8)).shape == (1, cols)
    with pytest.raises(ValueError, match="32, 32"):
        eng.describe(np.zeros((4, 31, 32), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        eng.describe(np.zeros((4, 32, 32), np.float32))
    with pytest.raises(ValueError, match="numpy"):
        eng.describe([[0] * 32] * 32)


def test_float_tail_blocks(tmp_path):
    """The float tail runs in blocks of ``tail_block`` patches; the block size changes nothing
    but BLAS rounding (a partial last block included)."""
    model = nontrivial("didymosnet", seed=5)
    p = realistic_patches(130, seed=4)
    whole = _engine(model, tmp_path, tail_block=10**6).describe(p)
    blocked = _engine(model, tmp_path, tail_block=32).describe(p)
    assert blocked.shape == whole.shape == (130, 128)
    np.testing.assert_allclose(blocked, whole, atol=1e-5)
    np.testing.assert_allclose(_engine(model, tmp_path, tail_block=32).describe(p[129:]), whole[129:], atol=1e-5)
