"""The homographic real-image source (patches/homographic.py), mixing patch files in training
(ConcatPatches, weighted PairSampler) and the TAG sequence split."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.data import TAG_GIF, TAG_GIF_SHA256, TAG_HELDOUT_FRAMES, TAG_HELDOUT_ODD_FRAMES, TAG_TRAIN_FRAMES, tag_sequence
from didymosnet.errors import UserError
from didymosnet.patches import ConcatPatches, PairSampler, PatchDataset
from didymosnet.patches import homographic as H


def test_tag_split_is_disjoint_with_a_gap_and_the_gif_is_intact():
    import hashlib

    assert hashlib.sha256(TAG_GIF.read_bytes()).hexdigest() == TAG_GIF_SHA256
    assert max(TAG_TRAIN_FRAMES) + 4 < min(TAG_HELDOUT_FRAMES) < min(TAG_HELDOUT_ODD_FRAMES)
    assert not set(TAG_HELDOUT_FRAMES) & set(TAG_HELDOUT_ODD_FRAMES) and max(TAG_HELDOUT_ODD_FRAMES) == 41
    fr = tag_sequence([0, 41])
    assert len(fr) == 2 and fr[0].shape == (400, 400) and fr[0].dtype == np.uint8


def test_homography_helpers():
    rng = np.random.default_rng(0)
    conf = H.resolve_conf()
    for _ in range(20):
        Hm = H.random_homography((300, 400), rng, conf)
        assert H.overlap(Hm, (300, 400)) >= conf["min_overlap"]
        xy = rng.uniform(0, 300, (50, 2))
        back = H.apply_h(np.linalg.inv(Hm), H.apply_h(Hm, xy))
        assert np.allclose(back, xy, atol=1e-6)
    # local zoom of a pure scaling by 1.5 and of a rotation
    S = np.diag([1.5, 1.5, 1.0])
    assert np.allclose(H.local_scale(S, [[10, 20]]), 1.5)
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    assert np.allclose(H.local_scale(R, [[3, 4]]), 1.0)
    assert np.isclose(H.predicted_angle_h(R, [[0.0, 0.0]], [0.0])[0], -th)  # y down: +th on screen is −th


def test_parse_frames_and_bad_options():
    assert H.parse_frames("0-2,5") == {0, 1, 2, 5}
    assert H.parse_frames(None) is None
    for bad in ("a-b", "3-1", "-1"):
        with pytest.raises(UserError):
            H.parse_frames(bad)
    with pytest.raises(UserError):
        H.resolve_conf(views=1)
    with pytest.raises(UserError):
        H.resolve_conf(gamma=[1.4, 0.7])
    with pytest.raises(UserError):
        H.resolve_conf(nope=1)


@pytest.fixture(scope="module")
def homog(tmp_path_factory):
    out = tmp_path_factory.mktemp("homog") / "tag.h5"
    st = H.make_homographic_patches(
        [TAG_GIF],
        out,
        {"views": 4, "n_features": 800},
        frames="0-1",
        mask="tag",
        body="bennu",
        workers=1,
        progress=False,
        log=lambda *a: None,
    )
    return out, st


def test_correspondences_are_exact_under_the_homography(homog):
    """Rebuild each view's homography from the seed and check every kept edge: A's keypoint carried
    through H_b·H_a⁻¹ lands within max_px (3) of B's keypoint; patches of one track match."""
    out, st = homog
    assert st["patches"] > 1000 and st["residual_px_median"] < 1.0
    ds = PatchDataset(out)
    conf = H.resolve_conf({"views": 4, "n_features": 800})
    img = tag_sequence([0])[0]
    rng = np.random.default_rng([conf["seed"], 0])
    Hs = [np.eye(3)]
    for _ in range(conf["views"] - 1):  # the same draws as _views: homography, then photometry
        Hm = H.random_homography(img.shape, rng, conf)
        v, _ = H.warp_view(img, np.ones(img.shape, bool), Hm)
        H.photometric(v, rng, conf)
        Hs.append(Hm)
    e = ds.edges
    a, b = e["a"], e["b"]
    s0 = (ds.scene[a] == 0) & (ds.scene[b] == 0)
    a, b = a[s0], b[s0]
    va, vb = ds.image_id[a], ds.image_id[b]
    pred = np.array([H.apply_h(Hs[j] @ np.linalg.inv(Hs[i]), ds.xy[k : k + 1])[0] for i, j, k in zip(va, vb, a)])
    err = np.linalg.norm(pred - ds.xy[b], axis=1)
    assert len(err) > 200 and err.max() <= 3.0 + 1e-4 and np.median(err) < 1.0
    assert np.all(ds.track[a] == ds.track[b])
    with h5py.File(out) as f:
        assert f.attrs["source"] == "homographic" and json.loads(f.attrs["bodies"]) == ["bennu", "bennu"]
    # no keypoint on the masked TAGSAM arm in view 0 (identity)
    from didymosnet.features.masks import tag_mask

    m = tag_mask()
    v0 = (ds.image_id == 0) & (ds.scene == 0)
    xy = np.rint(ds.xy[v0]).astype(int)
    assert m[xy[:, 1], xy[:, 0]].all()


def test_the_build_does_not_depend_on_workers(homog, tmp_path):
    out, _ = homog
    out2 = tmp_path / "w2.h5"
    H.make_homographic_patches(
        [TAG_GIF],
        out2,
        {"views": 4, "n_features": 800},
        frames="0-1",
        mask="tag",
        body="bennu",
        workers=2,
        progress=False,
        log=lambda *a: None,
    )
    with h5py.File(out) as f, h5py.File(out2) as g:
        for k in ("patches", "track", "xy", "edges/a", "edges/b"):
            assert np.array_equal(f[k][()], g[k][()]), k


def test_cli_homographic_and_its_refusals(tmp_path, capsys):
    out = tmp_path / "near.h5"
    assert (
        main(
            [
                "make-patches",
                "--homographic",
                str(TAG_GIF),
                "--frames",
                "3",
                "--views",
                "3",
                "--mask",
                "tag",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    assert PatchDataset(out).n_tracks > 100
    assert main(["make-patches", "--homographic", str(TAG_GIF), "--frames", "3", "--out", str(out), "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["make-patches", str(tmp_path), "--frames", "3", "--out", str(tmp_path / "x.h5")]) == 2
    assert (
        main(["make-patches", "--homographic", str(TAG_GIF), "--frames", "99", "--out", str(tmp_path / "y.h5"), "--quiet"]) == 2
    )


def test_concat_and_weighted_sampler(homog, tmp_path):
    out, _ = homog
    a, b = PatchDataset(out), PatchDataset(out)
    cat = ConcatPatches([a, b])
    n = len(a)
    assert len(cat) == 2 * n and cat.track[n:].min() > cat.track[:n].max()
    idx = np.array([0, n + 5, 3, n])
    assert np.array_equal(cat[idx], np.stack([a[0], b[5], a[3], b[0]]))
    assert np.isnan(cat.perspective(np.array([0]), np.array([n]))).all()
    s = PairSampler(cat, batch_pairs=64, source=cat.source, weights=[0.75, 0.25], seed=1)
    for ia, ib in s.batches(0):
        assert len(ia) == 64
        assert (cat.source[ia] == 0).sum() == 48 and np.all(cat.source[ia] == cat.source[ib])
        assert len(np.unique(cat.track[ia])) == 64 and np.all(cat.track[ia] == cat.track[ib])
    with pytest.raises(UserError):
        PairSampler(cat, batch_pairs=64, source=cat.source, weights=[1.0])


def test_train_config_takes_a_list_with_weights(homog, tmp_path):
    from didymosnet.train.config import resolve_config
    from didymosnet.train.trainer import Trainer

    out, _ = homog
    with pytest.raises(UserError, match="weights"):
        resolve_config({"data": {"train": [str(out), str(out)], "weights": [1.0]}})
    with pytest.raises(UserError, match="data.train"):
        resolve_config({"data": {"train": [3]}})
    conf = {
        "model": "didymosnet",
        "data": {"train": [str(out), str(out)], "weights": [0.5, 0.5], "val_pairs": 100},
        "train": {"epochs": 1, "batch_pairs": 32, "max_steps_per_epoch": 1, "threads": 1, "compile": False},
    }
    t = Trainer(conf, tmp_path / "run", progress=False)
    row = t.fit()
    assert np.isfinite(row["loss"]) and (tmp_path / "run" / "model.pt").is_file()
