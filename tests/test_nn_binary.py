"""Binary layers: sign/EDE gradient, k/t schedule, weight standardisation, padding, scaling."""

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from didymosnet.nn import FRN, TLU, BinaryConv2d, BinaryQuantize, EDEState, ede_schedule


def test_sign_forward_zero_is_plus_one():
    x = torch.tensor([-2.0, -1e-9, 0.0, 1e-9, 3.0])
    y = BinaryQuantize.apply(x, torch.tensor(1.0), torch.tensor(1.0))
    assert y.tolist() == [-1.0, -1.0, 1.0, 1.0, 1.0]


@pytest.mark.parametrize("k,t", [(10.0, 0.1), (1.0, 1.0), (1.0, 10.0), (2.5, 0.4)])
def test_ede_gradient_matches_numpy(k, t):
    rng = np.random.default_rng(0)
    xn = rng.normal(scale=2.0, size=(64,)).astype(np.float64)
    gn = rng.normal(size=(64,))
    x = torch.tensor(xn, requires_grad=True)
    y = BinaryQuantize.apply(x, torch.tensor(k, dtype=torch.float64), torch.tensor(t, dtype=torch.float64))
    y.backward(torch.tensor(gn))
    ref = gn * k * t * (1.0 - np.tanh(t * xn) ** 2)
    np.testing.assert_allclose(x.grad.numpy(), ref, rtol=1e-12, atol=1e-14)


def test_schedule_values():
    n = 200
    k0, t0 = ede_schedule(0, n)
    assert t0 == pytest.approx(0.1) and k0 == pytest.approx(10.0)
    kh, th = ede_schedule(n // 2, n)
    assert th == pytest.approx(1.0) and kh == pytest.approx(1.0)
    kn, tn = ede_schedule(n, n)
    assert tn == pytest.approx(10.0) and kn == pytest.approx(1.0)
    k, t = ede_schedule(50, n)  # t = 0.1 * 10^(0.25 * 2)
    assert t == pytest.approx(0.1 * 10**0.5) and k == pytest.approx(1 / (0.1 * 10**0.5))


def test_ede_state_set_epoch_updates_buffers():
    s = EDEState()
    s.set_epoch(100, 200)
    assert float(s.t) == pytest.approx(1.0) and float(s.k) == pytest.approx(1.0)
    assert "k" not in s.state_dict() and "t" not in s.state_dict()


def test_weight_standardisation_per_filter():
    conv = BinaryConv2d(3, 4, 3, padding=1)
    w = conv.standardized_weight().detach()
    np.testing.assert_allclose(w.mean(dim=(1, 2, 3)).numpy(), 0, atol=1e-6)
    np.testing.assert_allclose(w.std(dim=(1, 2, 3), unbiased=False).numpy(), 1, atol=1e-4)
    bw = conv.binary_weight().detach()
    assert set(bw.unique().tolist()) <= {-1.0, 1.0}


def test_binary_conv_equals_sign_conv_with_plus_one_padding():
    torch.manual_seed(0)
    conv = BinaryConv2d(5, 6, 3, padding=1, bias=True)
    x = torch.randn(2, 5, 7, 7)
    y = conv(x)
    xb = torch.where(x >= 0, 1.0, -1.0)
    wb = torch.where(conv.standardized_weight() >= 0, 1.0, -1.0)
    ref = F.conv2d(F.pad(xb, (1, 1, 1, 1), value=1.0), wb, conv.bias)
    torch.testing.assert_close(y, ref)
    # +1 padding is zero-padding the real input then binarising (sign(0) = +1)
    ref2 = F.conv2d(torch.where(F.pad(x, (1, 1, 1, 1)) >= 0, 1.0, -1.0), wb, conv.bias)
    torch.testing.assert_close(y, ref2)
    # interior values are integers of matching parity (+ bias)
    z = (y - conv.bias.view(1, -1, 1, 1)).detach()
    assert torch.allclose(z, z.round())


def test_binary_conv_scaling_variants():
    x = torch.randn(2, 4, 6, 6)
    base = BinaryConv2d(4, 3, 2, stride=2, bias=False)
    sk = BinaryConv2d(4, 3, 2, stride=2, bias=False, scaling="k")
    sijk = BinaryConv2d(4, 3, 2, stride=2, bias=False, scaling="ijk", out_hw=(3, 3))
    for m in (sk, sijk):
        m.weight.data.copy_(base.weight.data)
    with torch.no_grad():
        sk.scale_k.copy_(torch.tensor([1.0, 2.0, 3.0]).view(1, 3, 1, 1))
        sijk.scale_k.copy_(sk.scale_k)
        sijk.scale_i.copy_(torch.tensor([1.0, 0.5, 2.0]).view(1, 1, 3, 1))
    y0, yk, yijk = base(x), sk(x), sijk(x)
    torch.testing.assert_close(yk, y0 * sk.scale_k)
    torch.testing.assert_close(yijk, y0 * sk.scale_k * sijk.scale_i)
    assert sum(p.numel() for n, p in sijk.named_parameters() if n.startswith("scale")) == 3 + 3 + 3
    with pytest.raises(ValueError, match="out_hw"):
        BinaryConv2d(4, 3, 2, scaling="ijk")
    with pytest.raises(ValueError, match="valid"):
        BinaryConv2d(4, 3, 2, scaling="abc")


def test_frn_tlu_numpy_reference():
    torch.manual_seed(1)
    frn, tlu = FRN(3), TLU(3)
    with torch.no_grad():
        frn.weight.uniform_(0.5, 2)
        frn.bias.uniform_(-1, 1)
        tlu.tau.uniform_(-1, 0.5)
    x = torch.randn(2, 3, 5, 5)
    y = tlu(frn(x)).detach().numpy()
    xn = x.numpy().astype(np.float64)
    nu2 = (xn**2).mean(axis=(2, 3), keepdims=True)
    eps = 1e-6 + np.abs(frn.eps_learned.detach().numpy())
    ref = frn.weight.detach().numpy() * xn / np.sqrt(nu2 + eps) + frn.bias.detach().numpy()
    ref = np.maximum(ref, tlu.tau.detach().numpy())
    np.testing.assert_allclose(y, ref, rtol=1e-5, atol=1e-5)


def test_no_hardcoded_device():
    conv = BinaryConv2d(2, 2, 3, padding=1).to(torch.float64)
    assert conv.ede.k.dtype == torch.float64 or conv.ede.k.dtype == torch.float32
    y = conv(torch.randn(1, 2, 4, 4, dtype=torch.float64))
    assert y.dtype == torch.float64 and not math.isnan(float(y.detach().sum()))
