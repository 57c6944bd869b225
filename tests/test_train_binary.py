"""Binary-net recipe: warm start, distillation from a float teacher, collapse detection."""

import json
import math

import numpy as np
import pytest
import torch

from didymosnet.errors import UserError
from didymosnet.models import build_model, save_weights
from didymosnet.models.zoo import warm_start
from didymosnet.train.config import resolve_config
from didymosnet.train.losses import distillation_loss, pairwise_l2, teacher_target_distance
from didymosnet.train.trainer import Trainer
from didymosnet.train.validation import descriptor_health

from synthpatches import make_patch_file


@pytest.fixture(scope="module")
def patch_file(tmp_path_factory):
    return make_patch_file(tmp_path_factory.mktemp("p") / "synth.h5", n_tracks=320, per_track=3)


@pytest.fixture(scope="module")
def float_weights(tmp_path_factory):
    torch.manual_seed(11)
    m = build_model("didymosnet")
    with torch.no_grad():  # trained-looking thresholds ≥ 0: before a binary conv (kept), before an FP one
        m.blocks[0][2].tau[0, :4] = 0.5
        m.blocks[6][2].tau[0, :5] = 0.5
    return save_weights(m.eval(), tmp_path_factory.mktemp("w") / "dn.pt"), m


def conf(path, model, **extra):
    c = {
        "model": model,
        "data": {"train": str(path), "val_fraction": 0.2, "val_pairs": 300},
        "train": {"epochs": 1, "batch_pairs": 64, "threads": 1, "seed": 3, "max_steps_per_epoch": 2},
    }
    for k, v in extra.items():
        c[k] = v
    return resolve_config(c)


@pytest.mark.parametrize("student", ["didymosnet_pm", "didymosnet_pmp"])
def test_warm_start_copies_all_but_the_head(float_weights, student):
    path, src = float_weights
    m = build_model(student)
    rep = warm_start(m, path)
    sd, ss = m.state_dict(), src.state_dict()
    assert rep["source"] == "didymosnet"
    # the 128-D head does not fit the 256-bit one and keeps its fresh init; everything else is copied
    assert set(rep["kept"]) == {"head.weight", "head.bias", "head_norm.running_mean", "head_norm.running_var"}
    for k in rep["copied"]:
        if not k.endswith(".tau"):
            assert torch.equal(sd[k], ss[k]), k
    assert sd["head.weight"].shape[0] == 256
    # τ before a conv that was binary in the source too is kept as trained; before a conv that
    # becomes binary (±′'s 2×2 head convs) it is set < 0 (τ ≥ 0 would make the channel constant)
    assert torch.equal(m.blocks[0][2].tau, src.blocks[0][2].tau)
    if student == "didymosnet_pmp":
        assert rep["tau_reset"] >= 5 and float(m.blocks[6][2].tau.detach().max()) <= -1.0
    else:
        assert rep["tau_reset"] == 0 and torch.equal(m.blocks[6][2].tau, src.blocks[6][2].tau)
    # ±′: the FP 2×2 convs of DidymosNet become latent weights of binary convs, copied as they are
    if student == "didymosnet_pmp":
        assert torch.equal(sd["blocks.6.0.weight"], ss["blocks.6.0.weight"])


def test_simhash_head_reproduces_simhash_of_the_float_net(float_weights):
    from didymosnet.eval.patches import simhash

    path, src = float_weights
    torch.manual_seed(5)
    m = build_model("didymosnet_pm")
    warm_start(m, path, head="simhash", seed=3)
    x = torch.rand(300, 1, 32, 32)
    with torch.no_grad():
        b = m.eval()(x).numpy()
        d = src.eval()(x).numpy()
    agree = (b == simhash(d, seed=3)).mean()
    assert agree > 0.995, agree  # identical up to float rounding at sign(0)
    assert (b == simhash(d, seed=4)).mean() < 0.7
    with pytest.raises(UserError, match="simhash"):
        warm_start(build_model("didymosnet_pmp"), path, head="simhash")


def test_warm_start_shape_mismatch_names_the_layer(tmp_path):
    hy = save_weights(build_model("hynet").eval(), tmp_path / "hy.pt")
    with pytest.raises(UserError, match="blocks|layer"):
        warm_start(build_model("didymosnet_pm"), hy)
    with pytest.raises(UserError, match="not found"):
        warm_start(build_model("didymosnet_pm"), tmp_path / "missing.pt")
    with pytest.raises(UserError, match="unknown model"):
        warm_start(build_model("didymosnet_pm"), "pretrained:nosuch")


def test_teacher_target_is_simhash_expectation():
    torch.manual_seed(0)
    t = torch.nn.functional.normalize(torch.randn(40, 128, dtype=torch.float64), dim=1)
    tgt = teacher_target_distance(t, binary=True)
    # Monte-Carlo SimHash with many bits approaches the target
    proj = torch.randn(128, 20000, dtype=torch.float64)
    b = torch.where(t @ proj >= 0, 1.0, -1.0).to(torch.float64)
    emp = pairwise_l2(b / math.sqrt(b.shape[1]), b / math.sqrt(b.shape[1]))
    iu = torch.triu_indices(40, 40, 1)
    assert torch.allclose(emp[iu[0], iu[1]], tgt[iu[0], iu[1]], atol=0.02)
    # float student: the teacher's own distances
    assert torch.allclose(teacher_target_distance(t, binary=False), pairwise_l2(t, t), atol=1e-6)


def test_distillation_loss_zero_on_target_and_has_gradient():
    torch.manual_seed(1)
    t = torch.nn.functional.normalize(torch.randn(16, 32), dim=1)
    assert float(distillation_loss(t, t, binary=False)) < 1e-8
    x = torch.randn(16, 64, requires_grad=True)
    from didymosnet.nn import BinarySign

    loss = distillation_loss(BinarySign()(x), t, binary=True)
    loss.backward()
    assert float(loss.detach()) > 0 and float(x.grad.abs().sum()) > 0


def test_descriptor_health_flags_collapse():
    rng = np.random.default_rng(0)
    good = np.where(rng.random((500, 256)) < 0.5, 1.0, -1.0)
    h = descriptor_health(good, binary=True)
    assert h["distinct"] == 1.0 and h["bit_balance"] > 0.9 and not h["collapsed"]
    bad = np.tile(good[:1], (500, 1))
    bad[:100, :3] *= -1  # a few patches differ in 3 bits
    h = descriptor_health(bad, binary=True)
    assert h["collapsed"] and h["distinct"] < 0.01 and h["bit_balance"] < 0.05


def test_distilled_warm_run_logs_terms_and_never_keeps_a_collapsed_epoch(patch_file, float_weights, tmp_path, monkeypatch):
    path, _ = float_weights
    c = conf(
        patch_file,
        "didymosnet_pm",
        init={"weights": str(path)},
        distill={"weight": 1.0, "teacher": "didymosnet", "weights": str(path)},
    )
    tr = Trainer(c, tmp_path / "run", progress=False)
    assert tr.teacher_desc.shape == (len(tr.train_set), 128)
    tr.fit()
    row = json.loads((tmp_path / "run/metrics.jsonl").read_text().splitlines()[-1])
    assert row["distill"] > 0 and 0 < row["val_distinct"] <= 1 and row["collapsed"] is False
    assert (tmp_path / "run/model.pt").is_file()
    # a collapsed epoch is reported and not written as model.pt
    import didymosnet.train.trainer as T

    monkeypatch.setattr(T, "validate", lambda *a, **k: {"fpr95": 1.0, "distinct": 0.01, "bit_balance": 0.0, "collapsed": True})
    tr2 = Trainer(conf(patch_file, "didymosnet_pm"), tmp_path / "run2", progress=False)
    tr2.fit()
    assert not (tmp_path / "run2/model.pt").exists()
    row = json.loads((tmp_path / "run2/metrics.jsonl").read_text().splitlines()[-1])
    assert row["collapsed"] is True


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"train": {"lr": "abc"}}, "lr"),
        ({"train": {"lr": -1}}, "lr"),
        ({"train": {"batch_pairs": 0}}, "batch_pairs"),
        ({"train": {"threads": -1}}, "threads"),
        ({"data": {"val_pairs": 0}}, "val_pairs"),
        ({"train": {"epochs": "abc"}}, "epochs"),
        ({"distill": {"weight": -1}}, "distill.weight"),
    ],
)
def test_config_values_checked(bad, match):
    with pytest.raises(UserError, match=match):
        resolve_config(bad)
