"""Model zoo: shapes, batch independence, gradients, packing, bad input, weights files."""

import numpy as np
import pytest
import torch

import didymosnet
from didymosnet.errors import UserError
from didymosnet.models import build_model, list_models, load_weights, pack_binary, save_weights, unpack_binary

ZOO = list_models()


def test_zoo_names():
    assert {
        "hynet",
        "baseline",
        "didymosnet",
        "didymosnet_pm",
        "didymosnet_pmp",
        "didymosnet_scale_k",
        "didymosnet_scale_ijk",
    } <= set(ZOO)


def _perturb(model, seed=0):
    """Non-trivial FRN/TLU/BN parameters (fresh ones are degenerate)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith(("tau", "bias")) and p.ndim == 4:
                p.add_(0.1 * torch.randn(p.shape, generator=g))
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.normal_(0, 0.1, generator=g)
                m.running_var.uniform_(0.5, 2.0, generator=g)
    return model


@pytest.mark.parametrize("name", ZOO)
def test_shapes_and_batch_independence(name):
    torch.manual_seed(0)
    model = _perturb(build_model(name)).eval()
    x = torch.rand(6, 1, 32, 32)
    with torch.no_grad():
        y = model(x)
        y_single = torch.cat([model(x[i : i + 1]) for i in range(6)])
    dim = 256 if name.endswith(("_pm", "_pmp")) else 128
    assert y.shape == (6, dim)
    if model.binary_descriptor:
        assert set(y.unique().tolist()) <= {-1.0, 1.0}
        assert torch.equal(y, y_single)
    else:
        torch.testing.assert_close(y.norm(dim=1), torch.ones(6))
        torch.testing.assert_close(y, y_single, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("name", ZOO)
def test_gradients_reach_first_layer(name):
    torch.manual_seed(0)
    model = build_model(name).train()
    model.set_epoch(0, 10)
    x = torch.rand(8, 1, 32, 32)
    desc, raw = model.forward_with_raw(x)
    loss = (desc * torch.randn_like(desc)).sum() + 0.01 * raw.pow(2).sum()
    loss.backward()
    g = model.blocks[0][0].weight.grad
    assert g is not None and torch.isfinite(g).all() and g.abs().sum() > 0


def test_packing_round_trip_and_opencv_hamming():
    import cv2

    rng = np.random.default_rng(0)
    d = np.where(rng.random((50, 256)) < 0.5, -1.0, 1.0).astype(np.float32)
    p = pack_binary(torch.from_numpy(d))
    assert p.shape == (50, 32) and p.dtype == np.uint8
    np.testing.assert_array_equal(unpack_binary(p), d)
    ham = (d[:10, None, :] != d[None, 10:20, :]).sum(-1)
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    for i, m in enumerate(bf.match(p[:10], p[10:20])):
        assert m.distance == ham[i].min()
    with pytest.raises(ValueError):
        pack_binary(np.ones((3, 7)))


def test_unknown_model_lists_valid_names():
    with pytest.raises(UserError) as e:
        build_model("resnet")
    assert "hynet" in str(e.value) and "didymosnet_pmp" in str(e.value)


@pytest.mark.parametrize("shape", [(2, 3, 32, 32), (2, 1, 64, 64), (1, 32, 32), (4, 1, 32, 31)])
def test_wrong_input_shape(shape):
    model = build_model("didymosnet").eval()
    with pytest.raises(ValueError, match=r"\(N, 1, 32, 32\)"):
        model(torch.rand(*shape))


def test_weights_round_trip_and_bad_files(tmp_path):
    torch.manual_seed(0)
    a = _perturb(build_model("didymosnet")).eval()
    path = save_weights(a, tmp_path / "w.pt", meta={"epochs": 1})
    b = build_model("didymosnet").eval()
    assert load_weights(b, path) == {"epochs": 1}
    x = torch.rand(3, 1, 32, 32)
    torch.testing.assert_close(a(x), b(x))
    m = didymosnet.load_model("didymosnet", weights=path)
    assert not m.training
    # another model's weights
    with pytest.raises(UserError, match="didymosnet_pm"):
        load_weights(build_model("didymosnet_pm"), path)
    # truncated file
    data = path.read_bytes()
    (tmp_path / "trunc.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(UserError, match="cannot read"):
        load_weights(build_model("didymosnet"), tmp_path / "trunc.pt")
    # not a weights file at all
    torch.save({"a": torch.zeros(1)}, tmp_path / "other.pt")
    with pytest.raises(UserError, match="not a didymosnet weights"):
        load_weights(build_model("didymosnet"), tmp_path / "other.pt")
    with pytest.raises(UserError, match="not found"):
        load_weights(build_model("didymosnet"), tmp_path / "missing.pt")


def test_checksum_detects_tampering(tmp_path):
    a = build_model("hynet")
    path = save_weights(a, tmp_path / "w.pt")
    blob = torch.load(path, weights_only=True)
    blob["state_dict"]["head.weight"][0, 0, 0, 0] += 1.0
    torch.save(blob, tmp_path / "bad.pt")
    with pytest.raises(UserError, match="checksum"):
        load_weights(build_model("hynet"), tmp_path / "bad.pt")


def test_state_dict_mismatch_is_an_error(tmp_path):
    a = build_model("didymosnet")
    path = save_weights(a, tmp_path / "w.pt")
    blob = torch.load(path, weights_only=True)
    del blob["state_dict"]["head.weight"]
    from didymosnet.models.zoo import _state_checksum

    blob["checksum"] = _state_checksum(blob["state_dict"])
    torch.save(blob, tmp_path / "partial.pt")
    with pytest.raises(UserError, match="do not fit"):
        load_weights(build_model("didymosnet"), tmp_path / "partial.pt")


def test_weights_half_round_trip(tmp_path):
    """save_weights(half=True) stores float16 (about half the bytes) and loads into the float32 model."""
    from didymosnet.models import build_model, load_weights, save_weights

    torch.manual_seed(0)
    net = build_model("didymosnet").eval()
    full = save_weights(net, tmp_path / "f.pt")
    half = save_weights(net, tmp_path / "h.pt", meta={"a": 1}, half=True)
    assert half.stat().st_size < 0.6 * full.stat().st_size
    other = build_model("didymosnet")
    meta = load_weights(other, half)
    assert meta["stored_dtype"] == "float16" and meta["a"] == 1
    for (k, v), w in zip(net.state_dict().items(), other.state_dict().values()):
        assert w.dtype == v.dtype
        if v.is_floating_point():
            assert torch.equal(w, v.half().to(v.dtype)), k


def test_interpolate_weights(tmp_path):
    from didymosnet.models import interpolate_weights

    torch.manual_seed(0)
    a, b = build_model("didymosnet"), build_model("didymosnet")
    with torch.no_grad():
        for p in b.parameters():
            p.add_(torch.randn_like(p))
    pa, pb = save_weights(a, tmp_path / "a.pt"), save_weights(b, tmp_path / "b.pt")
    sa, sb = a.state_dict(), b.state_dict()
    for alpha in (0.0, 0.25, 1.0):
        m = build_model("didymosnet")
        meta = load_weights(m, interpolate_weights(pa, pb, alpha, tmp_path / f"w{alpha}.pt"))
        assert meta["interpolated"]["alpha"] == alpha
        for k, v in m.state_dict().items():
            want = sa[k] + alpha * (sb[k] - sa[k]) if v.is_floating_point() else sb[k]
            assert torch.allclose(v, want, atol=1e-6), k
    x = torch.rand(4, 1, 32, 32)
    m0 = build_model("didymosnet")
    load_weights(m0, tmp_path / "w0.0.pt")
    assert torch.equal(m0.eval()(x), a.eval()(x))  # alpha 0 is A itself
    save_weights(build_model("didymosnet_pm"), tmp_path / "pm.pt")
    with pytest.raises(UserError, match="cannot interpolate"):
        interpolate_weights(pa, tmp_path / "pm.pt", 0.5, tmp_path / "x.pt")
    with pytest.raises(UserError, match="alpha"):
        interpolate_weights(pa, pb, 1.5, tmp_path / "x.pt")
    assert not (tmp_path / "x.pt").exists()
