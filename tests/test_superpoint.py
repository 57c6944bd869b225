"""SuperPoint: shapes, counts, descriptor norms, weights-key round trip."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from didymosnet.errors import UserError  # noqa: E402
from didymosnet.models.superpoint import SuperPoint, load_weights, simple_nms  # noqa: E402

V1_KEYS = [
    f"{n}.{p}"
    for n in (
        "conv1a",
        "conv1b",
        "conv2a",
        "conv2b",
        "conv3a",
        "conv3b",
        "conv4a",
        "conv4b",
        "convPa",
        "convPb",
        "convDa",
        "convDb",
    )
    for p in ("weight", "bias")
]


def _image(seed=0):
    g = torch.Generator().manual_seed(seed)
    img = torch.rand(1, 1, 64, 64, generator=g)
    return torch.nn.functional.interpolate(img, size=(256, 256), mode="bicubic").clamp(0, 1)


def test_keys_match_superpoint_v1():
    assert sorted(SuperPoint().state_dict()) == sorted(V1_KEYS)
    sd = SuperPoint().state_dict()
    assert tuple(sd["convPb.weight"].shape) == (65, 256, 1, 1)
    assert tuple(sd["convDb.weight"].shape) == (256, 256, 1, 1)


def test_shapes_and_counts():
    torch.manual_seed(0)
    net = SuperPoint(max_keypoints=200, keypoint_threshold=0.0).eval()
    with torch.no_grad():
        scores, dmap = net.dense(_image())
        out = net(_image())[0]
    assert scores.shape == (1, 256, 256) and dmap.shape == (1, 256, 32, 32)
    np.testing.assert_allclose(dmap.norm(dim=1).numpy(), 1, atol=1e-5)
    kp, sc, de = out["keypoints"], out["scores"], out["descriptors"]
    assert len(kp) == 200 and sc.shape == (200,) and de.shape == (200, 256)
    assert (kp >= 4).all() and (kp < 252).all()  # borders removed
    np.testing.assert_allclose(de.norm(dim=1).numpy(), 1, atol=1e-5)
    assert (sc[:-1] >= sc[1:]).all()  # top-k sorted


def test_nms_keeps_isolated_maxima():
    s = torch.zeros(1, 32, 32)
    s[0, 5, 5], s[0, 6, 6], s[0, 20, 20] = 0.9, 0.5, 0.7
    out = simple_nms(s, 4)
    assert out[0, 5, 5] == 0.9 and out[0, 6, 6] == 0 and out[0, 20, 20] == 0.7


def test_weights_round_trip(tmp_path):
    torch.manual_seed(1)
    a = SuperPoint()
    path = tmp_path / "superpoint_v1.pth"
    torch.save(a.state_dict(), path)
    b = load_weights(SuperPoint(), path)
    for k, v in a.state_dict().items():
        assert torch.equal(v, b.state_dict()[k])
    bad = dict(a.state_dict())
    bad["conv9.weight"] = bad.pop("conv1a.weight")
    torch.save(bad, tmp_path / "bad.pth")
    with pytest.raises(UserError, match="not SuperPoint"):
        load_weights(SuperPoint(), tmp_path / "bad.pth")
    with pytest.raises(UserError, match="not found"):
        load_weights(SuperPoint(), tmp_path / "missing.pth")
    with pytest.raises(ValueError, match="unknown SuperPoint option"):
        SuperPoint(nms=3)
