"""`didymosnet match`, `match-images`, `to-colmap`: hloc match layout, pairs, RANSAC, COLMAP database."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.data import tag_frames
from didymosnet.features import h5files
from didymosnet.features.geometry import verify
from didymosnet.tools.matching import make_pairs
from didymosnet.features.h5files import _text


def _cli(*argv):
    return main([str(a) for a in argv])


@pytest.fixture(scope="module")
def feats(tmp_path_factory):
    d = tmp_path_factory.mktemp("feats")
    out = d / "f.h5"
    assert (
        _cli("extract", *tag_frames()[:4], "--features", "sift", "--n-features", "500", "--mask", "tag", "--out", out, "--quiet")
        == 0
    )
    return out


def test_matches_layout_and_verification(feats, tmp_path):
    out = tmp_path / "m.h5"
    assert _cli("match", feats, "--sequential", "1", "--verify", "fundamental", "--out", out, "--quiet") == 0
    raw = tmp_path / "raw.h5"
    assert _cli("match", feats, "--sequential", "1", "--out", raw, "--quiet") == 0
    with h5py.File(out) as f, h5py.File(raw) as g, h5py.File(feats) as ff:
        assert _text(f.attrs["feature"]) == "sift"
        grp = f["tag_00.png/tag_05.png"]  # hloc pair key name0/name1
        m0, s0 = grp["matches0"][()], grp["matching_scores0"][()]
        assert m0.shape == (len(ff["tag_00.png/keypoints"]),) and m0.dtype == np.int32
        np.testing.assert_array_equal(grp["scores0"][()], s0)
        valid = m0 >= 0
        assert valid.sum() == grp.attrs["n_inliers"] > 100
        assert grp.attrs["n_putative"] == (g["tag_00.png/tag_05.png/matches0"][()] >= 0).sum()
        assert np.all(s0[~valid] == 0) and np.all((s0[valid] > 0) & (s0[valid] <= 1))
        # one-to-one, indices in range
        assert len(np.unique(m0[valid])) == valid.sum()
        assert m0.max() < len(ff["tag_05.png/keypoints"])
        # inliers obey the epipolar geometry: re-estimating F on them leaves almost all within 5 px
        p0 = ff["tag_00.png/keypoints"][()][valid]
        p1 = ff["tag_05.png/keypoints"][()][m0[valid]]
        inl, F = verify(p0, p1, "fundamental", 5.0)
        assert inl.mean() > 0.95
        assert sorted(h5files.read_matches(out)) == [
            ("tag_00.png", "tag_05.png"),
            ("tag_05.png", "tag_10.png"),
            ("tag_10.png", "tag_15.png"),
        ]


def test_pairs_file_missing_entry_one_line(feats, tmp_path, capsys):
    pairs = tmp_path / "pairs.txt"
    pairs.write_text("# hloc pairs\ntag_00.png tag_10.png\ntag_00.png nope.png\n\ntag_05.png tag_15.png\n")
    out = tmp_path / "m.h5"
    rc = _cli("match", feats, "--pairs", pairs, "--out", out, "--ratio", "0.9", "--quiet")
    err = [e for e in capsys.readouterr().err.splitlines() if e.strip()]
    assert rc == 1 and len(err) == 1 and "nope.png not in" in err[0]
    assert sorted(h5files.read_matches(out)) == [("tag_00.png", "tag_10.png"), ("tag_05.png", "tag_15.png")]


def test_match_refuses_other_features(feats, tmp_path, capsys):
    out = tmp_path / "m.h5"
    assert _cli("match", feats, "--sequential", "1", "--out", out, "--quiet") == 0
    orb = tmp_path / "orb.h5"
    assert _cli("extract", *tag_frames()[:2], "--features", "orb", "--out", orb, "--quiet") == 0
    assert _cli("match", orb, "--sequential", "1", "--out", out, "--quiet") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds matches of sift" in err[0]


def test_essential_needs_intrinsics(feats, tmp_path, capsys):
    assert _cli("match", feats, "--sequential", "1", "--verify", "essential", "--out", tmp_path / "m.h5") == 2
    assert "needs intrinsics" in capsys.readouterr().err
    out = tmp_path / "e.h5"
    assert (
        _cli(
            "match",
            feats,
            "--sequential",
            "1",
            "--verify",
            "essential",
            "--fx",
            "400",
            "--cx",
            "199.5",
            "--cy",
            "199.5",
            "--out",
            out,
            "--quiet",
        )
        == 0
    )
    m = h5files.read_matches(out)[("tag_00.png", "tag_05.png")]
    assert m["verify"] == "essential" and m["n_inliers"] > 50


def test_pairs_generation():
    names = ["c", "a", "b", "d"]
    assert make_pairs(names, sequential=2) == [("a", "b"), ("a", "c"), ("b", "c"), ("b", "d"), ("c", "d")]
    assert len(make_pairs(names, exhaustive=True)) == 6


def test_match_images_json_and_plot(tmp_path, capsys):
    js, png = tmp_path / "r.json", tmp_path / "p.png"
    f = tag_frames()
    assert (
        _cli(
            "match-images", f[0], f[1], "--features", "sift", "--n-features", "500", "--mask", "tag", "--json", js, "--plot", png
        )
        == 0
    )
    r = json.loads(js.read_text())
    assert 200 < r["n_keypoints0"] <= 500 and 200 < r["n_keypoints1"] <= 500
    assert 0 < r["n_inliers"] <= r["n_putative"] <= 500 and r["n_inliers"] > 0.5 * r["n_putative"]
    assert png.stat().st_size > 10_000
    assert "inliers" in capsys.readouterr().out


def test_match_images_black_image_zero_matches(tmp_path):
    import cv2

    black = tmp_path / "black.png"
    cv2.imwrite(str(black), np.zeros((200, 200), np.uint8))
    js = tmp_path / "r.json"
    assert _cli("match-images", black, tag_frames()[0], "--json", js, "--plot", tmp_path / "p.png") == 0
    r = json.loads(js.read_text())
    assert r["n_keypoints0"] == 0 and r["n_putative"] == 0 and r["n_inliers"] == 0


def test_to_colmap_reopened_with_pycolmap(feats, tmp_path, capsys):
    import pycolmap

    m = tmp_path / "m.h5"
    assert _cli("match", feats, "--sequential", "1", "--verify", "fundamental", "--out", m, "--quiet") == 0
    db_path = tmp_path / "db.db"
    assert _cli("to-colmap", feats, m, "--database", db_path) == 0
    assert _cli("to-colmap", feats, m, "--database", db_path) == 2  # refuses to overwrite silently
    capsys.readouterr()
    fe = h5files.read_features(feats)["images"]
    mt = h5files.read_matches(m)
    db = pycolmap.Database.open(str(db_path))
    try:
        assert db.num_images() == 4
        ims = {im.name: im for im in db.read_all_images()}
        assert set(ims) == set(fe)
        kp = db.read_keypoints(ims["tag_05.png"].image_id)
        np.testing.assert_allclose(kp[:, :2], fe["tag_05.png"]["keypoints"] + 0.5, atol=1e-5)  # COLMAP +0.5
        a, b = ims["tag_00.png"].image_id, ims["tag_05.png"].image_id
        dbm = db.read_matches(a, b)
        ref = h5files.matches_to_pairs(mt[("tag_00.png", "tag_05.png")]["matches0"])
        np.testing.assert_array_equal(np.asarray(dbm, np.int64), ref)
        tv = db.read_two_view_geometry(a, b)
        assert len(tv.inlier_matches) == len(ref)
        cam = db.read_camera(ims["tag_00.png"].camera_id)
        assert (cam.width, cam.height) == (400, 400)
    finally:
        db.close()
