"""The .dnet deploy file: round trip, corruption handling, size vs complexity, torch-free import, CLI."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from didymosnet.engine import format as fmt
from didymosnet.errors import UserError

ENGINE_MODELS = ["didymosnet", "didymosnet_pm", "didymosnet_pmp", "didymosnet_scale_k", "didymosnet_scale_ijk"]


def _blob():
    t = {"a": np.arange(5, dtype=np.float32), "b": np.array([[1, 2], [3, 255]], np.uint8), "c": np.array([-7, 9], np.int32)}
    return fmt.dumps({"model": "x", "layers": []}, t), t


def test_roundtrip():
    data, t = _blob()
    header, got = fmt.loads(data)
    assert header["model"] == "x"
    for k, v in t.items():
        np.testing.assert_array_equal(got[k], v)
        assert got[k].dtype == v.dtype


@pytest.mark.parametrize(
    "damage, msg",
    [
        (lambda d: b"XXXXXXXX" + d[8:], "bad magic"),
        (lambda d: d[:8] + (99).to_bytes(4, "little") + d[12:], "version 99"),
        (lambda d: d[:-40], "truncated"),
        (lambda d: d[:10], "truncated"),
        (lambda d: d[:40] + bytes([d[40] ^ 1]) + d[41:], "checksum"),
        (lambda d: d[:-1] + bytes([d[-1] ^ 0x80]), "checksum"),
        (lambda d: d + b"\0", "padded"),
    ],
)
def test_damage_is_a_user_error(damage, msg):
    data, _ = _blob()
    with pytest.raises(UserError, match=msg):
        fmt.loads(damage(data))


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="not found"):
        fmt.read(tmp_path / "nope.dnet")


@pytest.mark.parametrize("name", ENGINE_MODELS)
def test_export_size_matches_complexity(name, tmp_path):
    torch = pytest.importorskip("torch")  # noqa: F841
    from didymosnet.complexity import count
    from didymosnet.engine import Engine
    from didymosnet.engine.export import export_model
    from didymosnet.models import build_model

    m = build_model(name).eval()
    path = export_model(m, tmp_path / f"{name}.dnet")
    kb = path.stat().st_size / 1024
    ref = count(m).size_kb
    assert abs(kb - ref) / ref < 0.05, (kb, ref)
    if name == "didymosnet_pmp":
        assert kb < 100
    eng = Engine.load(path)
    assert eng.dim == m.dim and eng.binary == m.binary_descriptor


def test_export_rejects_float_models(tmp_path):
    pytest.importorskip("torch")
    from didymosnet.engine.export import export_model
    from didymosnet.models import build_model

    with pytest.raises(UserError, match="binary"):
        export_model(build_model("hynet").eval(), tmp_path / "h.dnet")


def test_export_cli(tmp_path, capsys):
    pytest.importorskip("torch")
    from didymosnet.cli import main

    out = tmp_path / "m.dnet"
    assert main(["export", "didymosnet_pmp", "--out", str(out)]) == 0
    assert out.is_file() and "random" in capsys.readouterr().out
    assert main(["export", "nosuchmodel", "--out", str(out)]) == 2
    assert main(["export", "didymosnet", "--weights", str(tmp_path / "none.pt"), "--out", str(out)]) == 2


BLOCK_TORCH = textwrap.dedent("""
    import sys
    class _Block:
        def find_spec(self, name, path=None, target=None):
            if name == "torch" or name.startswith("torch."):
                raise ImportError("torch is blocked in this test")
            return None
    sys.meta_path.insert(0, _Block())
""")


def test_engine_runs_without_torch(tmp_path):
    pytest.importorskip("torch")
    from didymosnet.engine.export import export_model
    from didymosnet.models import build_model

    path = export_model(build_model("didymosnet_pmp").eval(), tmp_path / "m.dnet")
    code = BLOCK_TORCH + textwrap.dedent(f"""
        import numpy as np
        import didymosnet.engine
        from didymosnet.engine import Engine
        from didymosnet.features.match import match_mutual_nn
        d = Engine.load({str(path)!r}).describe(np.zeros((3, 32, 32), np.uint8))
        assert d.shape == (3, 32) and d.dtype == np.uint8
        m, _ = match_mutual_nn(d, d)
        try:
            import torch  # noqa: F401
        except ImportError:
            pass
        else:
            raise SystemExit("torch was importable")
        assert not any(k == "torch" or k.startswith("torch.") for k in sys.modules), "torch got imported"
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().endswith("ok")


def test_first_conv_bias_order_is_probed_and_checked(tmp_path):
    """The exporter records where this machine's torch adds the first conv's bias (oneDNN's AVX2 kernel
    starts its FMA chain from it, the AVX-512 one adds it after); the engine follows the file, files of
    older exporters (no field) mean "after", and any other value is a one-line error."""
    import torch
    import torch.nn.functional as F

    from didymosnet.engine.export import _fma_chain, model_to_dnet
    from didymosnet.engine.runtime import Engine, validate_model
    from didymosnet.models import build_model

    m = build_model("didymosnet_pm").eval()
    header, tensors = model_to_dnet(m)
    order = header["layers"][1]["bias_order"]
    assert order in ("first", "last")
    conv = m.blocks[0][0]
    x = torch.rand(4, 1, 32, 32, generator=torch.Generator().manual_seed(5))
    with torch.no_grad():
        z = F.conv2d(x, conv.weight, conv.bias, 1, 1).numpy()
    xp = np.pad(x.numpy()[:, 0], ((0, 0), (1, 1), (1, 1)))
    w, b = conv.weight.detach().numpy()[:, 0], conv.bias.detach().numpy()
    assert (_fma_chain(xp, w, b, order == "first") != z).mean() < 1e-4  # the probed order is torch's
    assert (_fma_chain(xp, w, b, order != "first") != z).mean() > 0.01  # and the other one is not
    assert Engine(header, tensors).f0[3] == (order == "first")
    del header["layers"][1]["bias_order"]
    assert Engine(header, tensors).f0[3] == 0
    header["layers"][1]["bias_order"] = "middle"
    with pytest.raises(UserError, match="bias_order must be 'first' or 'last', got 'middle'"):
        validate_model(header, tensors)
