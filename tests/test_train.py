"""Trainer: a short run lowers loss and validation FPR95; resume reproduces an uninterrupted run."""

import json

import pytest
import torch

from didymosnet.cli import main
from didymosnet.errors import UserError
from didymosnet.models import build_model, load_weights
from didymosnet.models.zoo import read_weights
from didymosnet.train.config import resolve_config
from didymosnet.train.trainer import Trainer

from synthpatches import make_patch_file


@pytest.fixture(scope="module")
def patch_file(tmp_path_factory):
    return make_patch_file(tmp_path_factory.mktemp("p") / "synth.h5", n_tracks=320, per_track=3)


def conf(path, model="didymosnet", epochs=4, **train):
    t = {"epochs": epochs, "batch_pairs": 64, "threads": 2, "seed": 3}
    t.update(train)
    return resolve_config({"model": model, "data": {"train": str(path), "val_fraction": 0.2, "val_pairs": 300}, "train": t})


@pytest.mark.parametrize("model", ["didymosnet", "didymosnet_pm"])
def test_short_run_learns(patch_file, tmp_path, model):
    # 6 epochs on this toy set learn or stall depending on the seed and the CPU at the default lr 0.01
    # and 4 steps an epoch (seed 2 learned on the Skylake-SP VMs, stalled at best 0.76·FPR0 on an AMD
    # Zen 3 one, session 13). At lr 1e-3 and 16 pairs a batch (16 steps an epoch) 4 of 5 seeds reach
    # ≤ 0.5·FPR0 there and seed 2 0.16 (both models): a wide margin below the bound
    tr = Trainer(conf(patch_file, model, epochs=6, seed=2, batch_pairs=16, lr=1e-3), tmp_path / "run", progress=False)
    fpr0, loss0 = tr.validate()["fpr95"], tr.validation_loss()
    tr.fit()
    rows = [json.loads(x) for x in (tmp_path / "run/metrics.jsonl").read_text().splitlines()]
    assert len(rows) == 6
    # FPR95 is the learning signal. An untrained net is near-collapsed (all distances ~0, loss ≈
    # margin), so the loss on a fixed validation batch first rises as descriptors spread: for the ±
    # models always, for the float one too at this lr (seed 2 here: 1.83 → 1.96 while FPR95 fell to
    # 0.16× its start; session 13). At lr 0.01 it had fallen on the Skylake-SP VMs, so it was checked.
    assert all(r["val_loss"] > 0 for r in rows) and loss0 > 0
    best = min(r["val_fpr95"] for r in rows)
    # an untrained network is near chance on these patches; training must clearly beat it
    assert fpr0 > 20.0
    assert best < 0.6 * fpr0, (fpr0, [r["val_fpr95"] for r in rows])
    m = build_model(model)
    meta = load_weights(m, tmp_path / "run/model.pt")
    assert meta["epochs"] == 6 and meta["train_patches"] > 0
    for f in ("config.yaml", "metrics.csv", "checkpoint.pt"):
        assert (tmp_path / "run" / f).is_file()


def test_resume_reproduces_uninterrupted_run(patch_file, tmp_path):
    # one thread: with two, this comparison failed once in six runs (atol=0; cause not yet found,
    # see the closing note of the training issue)
    full = Trainer(conf(patch_file, "didymosnet_pmp", epochs=2, max_steps_per_epoch=3, threads=1), tmp_path / "a", progress=False)
    full.fit()
    # "killed" after epoch 1: only the epoch-1 checkpoint exists when the run restarts
    part = Trainer(conf(patch_file, "didymosnet_pmp", epochs=2, max_steps_per_epoch=3, threads=1), tmp_path / "b", progress=False)
    part.train_epoch()
    part.epoch = 1
    (tmp_path / "b").mkdir()
    torch.save(part.state(), tmp_path / "b" / "checkpoint.pt")
    resumed = Trainer(
        conf(patch_file, "didymosnet_pmp", epochs=2, max_steps_per_epoch=3, threads=1), tmp_path / "b", progress=False
    )
    resumed.fit(resume=True)
    sa, sb = full.model.state_dict(), resumed.model.state_dict()
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], rtol=0, atol=0, msg=k)
    with pytest.raises(UserError, match="--resume"):
        Trainer(conf(patch_file, "didymosnet_pmp", epochs=2), tmp_path / "a", progress=False).fit()


def test_config_errors(tmp_path, patch_file):
    with pytest.raises(UserError, match="unknown config key"):
        resolve_config({"trian": {}})
    with pytest.raises(UserError, match="valid"):
        resolve_config({"train": {"lrr": 1}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: [unclosed\n")
    assert main(["train", str(bad)]) == 2
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        f"model: didymosnet_pmp\ndata: {{train: {patch_file}, val_pairs: 100}}\n"
        "train: {epochs: 1, batch_pairs: 64, max_steps_per_epoch: 2}\n"
    )
    assert main(["train", str(cfg), "--run-dir", str(tmp_path / "r"), "--quiet"]) == 0
    assert (tmp_path / "r" / "model.pt").is_file()


def test_bf16_only_where_the_cpu_has_it():
    import torch

    from didymosnet.train.trainer import use_bf16

    assert use_bf16(True, "cpu") is True and use_bf16(False, "cpu") is False
    native = bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())
    assert use_bf16("auto", "cpu") is native  # emulated bf16 convolutions would be far slower than fp32
    with pytest.raises(UserError, match="bf16_binary must be true, false or auto"):
        use_bf16("yes", "cpu")


@pytest.mark.parametrize("ede_from", [0.0, 0.5])
def test_ede_from_starts_the_schedule_later(patch_file, tmp_path, ede_from):
    from didymosnet.nn import EDEState, ede_schedule

    tr = Trainer(
        conf(patch_file, "didymosnet_pmp", epochs=4, max_steps_per_epoch=1, threads=1, ede_from=ede_from),
        tmp_path / "r",
        progress=False,
    )
    seen = []
    for e in range(4):
        tr.epoch = e
        tr.train_epoch()
        t = {float(m.t) for m in tr.model.modules() if isinstance(m, EDEState)}
        assert len(t) == 1
        seen.append(t.pop())
    want = [ede_schedule(ede_from * 4 + (1 - ede_from) * e, 4)[1] for e in range(4)]
    assert seen == pytest.approx(want, rel=1e-6)
    assert seen[0] == pytest.approx(0.1 if ede_from == 0 else 1.0, rel=1e-6)  # t_min·(t_max/t_min)^f
    assert all(a < b for a, b in zip(seen, seen[1:]))  # still sharpens every epoch


@pytest.mark.parametrize("v", [-0.1, 1.0, "x"])
def test_ede_from_range(v):
    with pytest.raises(UserError, match="ede_from"):
        resolve_config({"train": {"ede_from": v}})


def test_stop_after_follows_the_first_epochs_of_the_longer_schedule(patch_file, tmp_path):
    # stop_after: 1 of a 3-epoch schedule trains exactly the first epoch of the 3-epoch run
    # (same lr decay, same weights), and no more
    kw = dict(epochs=3, max_steps_per_epoch=2, threads=1)
    full = Trainer(conf(patch_file, "didymosnet", **kw), tmp_path / "a", progress=False)
    full.train_epoch()
    short = Trainer(conf(patch_file, "didymosnet", stop_after=1, **kw), tmp_path / "b", progress=False)
    short.fit()
    rows = (tmp_path / "b/metrics.jsonl").read_text().splitlines()
    assert len(rows) == 1 and short.epoch == 1
    assert json.loads(rows[0])["lr"] == pytest.approx(full.opt.param_groups[0]["lr"])
    assert json.loads(rows[0])["lr"] > 0  # the 3-epoch decay, not a 1-epoch one that ends at 0
    for k, v in full.model.state_dict().items():
        assert torch.equal(v, short.model.state_dict()[k]), k


@pytest.mark.parametrize("v", [0, 4, 1.5])
def test_stop_after_range(v):
    with pytest.raises(UserError, match="stop_after"):
        resolve_config({"train": {"epochs": 3, "stop_after": v}})


def test_keep_epochs_writes_each_epoch_with_its_validation(patch_file, tmp_path):
    # keep_epochs: epoch_001.pt … are the weights after each epoch; the last equals the trained model,
    # and each file's metadata holds that epoch's validation row (a file per epoch, not only the best)
    tr = Trainer(
        conf(patch_file, "didymosnet", epochs=2, max_steps_per_epoch=2, keep_epochs=True), tmp_path / "r", progress=False
    )
    tr.fit()
    rows = [json.loads(x) for x in (tmp_path / "r/metrics.jsonl").read_text().splitlines()]
    files = sorted((tmp_path / "r").glob("epoch_*.pt"))
    assert [f.name for f in files] == ["epoch_001.pt", "epoch_002.pt"]
    for f, row in zip(files, rows):
        meta = read_weights(f)["meta"]
        assert json.loads(meta["epoch_val"])["val_fpr95"] == pytest.approx(row["val_fpr95"])
        assert meta["epochs_done"] == row["epoch"]
    first, last = (read_weights(f)["state_dict"] for f in files)
    for k, v in tr.model.state_dict().items():
        assert torch.equal(v.contiguous(), last[k].contiguous()), k
    assert any(not torch.equal(first[k], last[k]) for k in last)
    m = build_model("didymosnet")
    load_weights(m, files[0])  # an epoch file is an ordinary weights file
    # install_weights.py --epoch ships that epoch's file with its own validation, not the run's best
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("iw", Path(__file__).parents[1] / "scripts" / "install_weights.py")
    iw = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(iw)
    iw.WDIR = tmp_path / "w"
    iw.WDIR.mkdir()
    out = iw.install(tmp_path / "r", "didymosnet", "all", name="didymosnet_x", epoch=1)
    blob = read_weights(out)
    assert blob["meta"]["best_val_fpr95"] == pytest.approx(rows[0]["val_fpr95"]) and blob["meta"]["selected_epoch"] == 1
    assert all(torch.equal(first[k], blob["state_dict"][k]) for k in first)
    off = Trainer(conf(patch_file, "didymosnet", epochs=1, max_steps_per_epoch=1), tmp_path / "s", progress=False)
    off.fit()
    assert not list((tmp_path / "s").glob("epoch_*.pt"))  # off by default


def test_epoch_selection_script_picks_the_lowest_mean(patch_file, tmp_path):
    # benchmarks/epoch_selection.py scores every kept epoch on other patch files and selects the lowest mean;
    # the incumbent is scored but never selected
    import subprocess
    import sys
    from pathlib import Path

    run = tmp_path / "r"
    Trainer(conf(patch_file, "didymosnet", epochs=3, max_steps_per_epoch=2, keep_epochs=True), run, progress=False).fit()
    bench = Path(__file__).parents[1] / "benchmarks"
    out = tmp_path / "sel.json"
    cmd = [sys.executable, str(bench / "epoch_selection.py"), str(run), "--model", "didymosnet", "--files", str(patch_file)]
    cmd += [
        "--incumbent",
        f"inc={run / 'epoch_001.pt'}",
        "--n-pairs",
        "200",
        "--out",
        str(out),
        "--plot",
        str(tmp_path / "s.png"),
    ]
    subprocess.run(cmd, check=True, cwd=bench, capture_output=True)
    res = json.loads(out.read_text())
    cands = [e for e in res["entries"] if e["role"] == "candidate"]
    assert [e["epoch"] for e in cands] == [1, 2, 3]
    assert res["selected"] == min(cands, key=lambda e: e["mean"])["name"]
    inc = next(e for e in res["entries"] if e["role"] == "incumbent")
    assert inc["mean"] == pytest.approx(cands[0]["mean"])  # the same file, the same pairs
    assert res["beats_incumbent"] == (min(e["mean"] for e in cands) < inc["mean"])
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert [e["run_val_fpr95"] for e in cands] == pytest.approx([r["val_fpr95"] for r in rows])
    assert (tmp_path / "s.png").stat().st_size > 0 and out.with_suffix(".md").is_file()
