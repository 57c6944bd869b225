"""The shipped pretrained weights (src/didymosnet/weights/): files, loading, budget record, and
patch-matching quality on held-out Eros patches (tests/data/eros_sample.h5, never trained on)."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from didymosnet.eval.patches import evaluate_dataset, load_patch_model
from didymosnet.models import load_model
from didymosnet.models.zoo import WEIGHTS_DIR, pretrained_path
from didymosnet.patches.storage import PatchDataset

SHIPPED = ["hynet", "didymosnet", "didymosnet_pm", "didymosnet_pmp"]
UNIVERSAL = "didymosnet_universal_v6"  # DidymosNet on every body + real frames (issue #16): the user tools' default
UNIVERSAL_V5 = "didymosnet_universal_v5"  # its start (session 17), the binary nets' teacher
UNIVERSAL_V4 = "didymosnet_universal"  # v5's start (session 15), kept for the configs that distil from it
UNIVERSAL_PM = "didymosnet_pm_universal"  # DidymosNet± on the same mix (session 16): shipped, not the default
UNIVERSAL_PM_V2 = "didymosnet_pm_universal_v2"  # its continuation with the v5 teacher (session 19): the same
UNIVERSAL_PMP = "didymosnet_pmp_universal"  # DidymosNet±′ staged from UNIVERSAL_PM_V2 (session 20): the tools' ±′
SAMPLE = Path(__file__).parent / "data" / "eros_sample.h5"


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_file_loads(name):
    p = pretrained_path(name)
    assert p.is_file(), f"{p} is not shipped"
    assert p.stat().st_size < 5 * 1024 * 1024
    blob = torch.load(p, map_location="cpu", weights_only=True)
    assert blob["model"] == name and blob["meta"]["train_body"] == "bennu"
    net = load_model(name, pretrained=True)
    assert not net.training
    x = torch.rand(3, 1, 32, 32)
    with torch.inference_mode():
        d = net(x)
    assert d.shape == (3, net.spec.dim)
    if net.spec.binary_descriptor:  # ±1 entries
        assert torch.equal(d.abs(), torch.ones_like(d))
    else:  # unit vectors
        assert torch.allclose(d.norm(dim=1), torch.ones(3), atol=1e-5)


@pytest.mark.parametrize("path", sorted(WEIGHTS_DIR.glob("*.pt")), ids=lambda p: p.stem)
def test_every_weights_file_loads_into_its_model(path):
    """Each shipped file (the Bennu-only ones, the universal ones and their versions) loads strictly into the
    model its header names, is under 5 MB and describes patches."""
    from didymosnet.models import build_model
    from didymosnet.models.zoo import load_weights, read_weights

    assert path.stat().st_size < 5 * 1024 * 1024
    net = build_model(read_weights(path)["model"])
    load_weights(net, path)
    with torch.inference_mode():
        d = net.eval()(torch.rand(2, 1, 32, 32))
    assert d.shape == (2, net.spec.dim) and torch.isfinite(d).all()


def test_universal_file_resolves_and_loads():
    from didymosnet.extractors import load_describer
    from didymosnet.extractors.describer import Unavailable
    from didymosnet.models.zoo import resolve_weights_path

    p = resolve_weights_path(f"pretrained:{UNIVERSAL}")
    assert p == WEIGHTS_DIR / f"{UNIVERSAL}.pt" and p.stat().st_size < 5 * 1024 * 1024
    blob = torch.load(p, map_location="cpu", weights_only=True)
    assert blob["model"] == "didymosnet" and blob["meta"]["train_body"] == "all"
    d = load_describer("didymosnet", f"pretrained:{UNIVERSAL}", cache=False)
    assert d.weights == p
    x = np.random.default_rng(0).integers(0, 256, (4, 32, 32), dtype=np.uint8)
    ref = load_describer("didymosnet", "pretrained:didymosnet", cache=False).describe(x)
    assert d.describe(x).shape == ref.shape and not (d.describe(x) == ref).all()  # other weights
    with pytest.raises(Unavailable, match="pretrained:nope"):
        load_describer("didymosnet", "pretrained:nope", cache=False)


def test_user_tools_default_to_universal_tables_to_bennu_only():
    """The user tools load the universal file for DidymosNet; Table 1 / Table 2 keep the Bennu-only ones."""
    from didymosnet.eval.stereo import _extractor_or_reason
    from didymosnet.extractors import load_describer, make_extractor

    bennu, universal = WEIGHTS_DIR / "didymosnet.pt", WEIGHTS_DIR / f"{UNIVERSAL}.pt"
    assert load_describer("didymosnet", cache=False).weights == universal
    assert make_extractor("dog+didymosnet", 100).describer.weights == universal
    assert load_describer("didymosnet_pm", cache=False).weights == WEIGHTS_DIR / "didymosnet_pm.pt"
    assert make_extractor("fast+didymosnet_pmp", 100).describer.weights == WEIGHTS_DIR / f"{UNIVERSAL_PMP}.pt"
    assert load_patch_model("didymosnet_pmp").weights == WEIGHTS_DIR / "didymosnet_pmp.pt"  # Table 1: Bennu-only
    assert make_extractor("dog+didymosnet", 100, weights="pretrained:didymosnet").describer.weights == bennu
    assert load_patch_model("didymosnet").weights == bennu  # eval patches (Table 1)
    ext, why = _extractor_or_reason("dog+didymosnet", 100)  # eval stereo (Table 2)
    assert why is None and ext.describer.weights == bennu


def test_budget_record_lists_every_file():
    rows = json.loads((WEIGHTS_DIR / "budget.json").read_text())
    files = sorted(p.name for p in WEIGHTS_DIR.glob("*.pt"))
    assert sorted(r["file"] for r in rows) == files
    for r in rows:
        assert r["steps"] > 0 and r["patches_seen"] == r["steps"] * 1024 and r["wall_s"] > 0
        assert (Path(__file__).parents[1] / r["config_file"]).is_file()
    md = (WEIGHTS_DIR / "BUDGET.md").read_text()
    assert all(f in md for f in files)


@pytest.fixture(scope="module")
def eros_fpr95():
    ds = PatchDataset(SAMPLE)
    out = {}
    for name in ["sift", *SHIPPED]:
        out[name] = evaluate_dataset(ds, load_patch_model(name), n_pairs=5000, seed=0)["fpr95"]
    for u in (UNIVERSAL, UNIVERSAL_V5, UNIVERSAL_V4):
        m = load_patch_model("didymosnet", weights=f"pretrained:{u}")
        out[u] = evaluate_dataset(ds, m, n_pairs=5000, seed=0)["fpr95"]
    for u in (UNIVERSAL_PM, UNIVERSAL_PM_V2):
        m = load_patch_model("didymosnet_pm", weights=f"pretrained:{u}")
        out[u] = evaluate_dataset(ds, m, n_pairs=5000, seed=0)["fpr95"]
    m = load_patch_model("didymosnet_pmp", weights=f"pretrained:{UNIVERSAL_PMP}")
    out[UNIVERSAL_PMP] = evaluate_dataset(ds, m, n_pairs=5000, seed=0)["fpr95"]
    return out


def test_held_out_fpr95(eros_fpr95, tmp_path):
    """Measured quality on a body none of the nets was trained on (docs/evaluation.md, Table 1):
    DidymosNet well below SIFT, HyNet at or below SIFT, and every shipped net far below the
    same architecture with untrained weights (the binary ± nets do not beat SIFT at this budget)."""
    from didymosnet.models import build_model, save_weights

    f = eros_fpr95
    assert f["didymosnet"] < 0.8 * f["sift"], f
    # the universal net saw other Eros renders (SEED=1 scenes, not these) and beats the Bennu-only one
    assert all(f[u] < f["didymosnet"] for u in (UNIVERSAL, UNIVERSAL_V5, UNIVERSAL_V4)), f
    assert f[UNIVERSAL_PM] < f["didymosnet_pm"] and f[UNIVERSAL_PM_V2] < f["didymosnet_pm"], f  # likewise the universal ±
    assert f[UNIVERSAL_PMP] < f["didymosnet_pmp"], f  # and the universal ±′
    assert f["hynet"] <= f["sift"], f
    ds = PatchDataset(SAMPLE)
    torch.manual_seed(0)
    for name in SHIPPED:
        w = save_weights(build_model(name).eval(), tmp_path / f"{name}.pt", meta={"train_body": "bennu"})
        untrained = evaluate_dataset(ds, load_patch_model(name, weights=w), n_pairs=5000, seed=0)["fpr95"]
        assert f[name] < 0.75 * untrained, (name, f[name], untrained)


@pytest.mark.parametrize("name", ["didymosnet", "didymosnet_pmp"])
def test_engine_backend_gives_torch_fpr95(name):
    """eval patches runs nets with binary layers through the deploy engine; the FPR95 equals
    torch eval mode's (binary descriptors are bit-identical, float ones agree to ~1e-7)."""
    ds = PatchDataset(SAMPLE)
    fe = evaluate_dataset(ds, load_patch_model(name, backend="engine"), n_pairs=2000)["fpr95"]
    ft = evaluate_dataset(ds, load_patch_model(name, backend="torch"), n_pairs=2000)["fpr95"]
    assert abs(fe - ft) <= (0.0 if name == "didymosnet_pmp" else 0.05)


def test_install_weights_name_needs_a_run_and_the_model_prefix(tmp_path):
    """`install_weights.py --name` writes a second file of one model, so it refuses to guess: it needs
    --run, and the name must start with MODEL_ (nothing is written when it refuses)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("install_weights", Path(__file__).parents[1] / "scripts" / "install_weights.py")
    iw = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(iw)
    before = sorted(p.name for p in WEIGHTS_DIR.iterdir())
    for argv in (["didymosnet", "--name", "didymosnet_x"], ["didymosnet", "--run", str(tmp_path), "--name", "hynet_x"]):
        with pytest.raises(SystemExit, match="--name needs --run"):
            iw.main(argv)
    assert sorted(p.name for p in WEIGHTS_DIR.iterdir()) == before
