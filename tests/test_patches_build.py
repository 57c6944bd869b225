"""Patch datasets on a small analytic scene (textured unit sphere, exact ranges)."""

import json

import h5py
import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.errors import UserError
from didymosnet.features.cut import cut_patches
from didymosnet.features.io import to_uint8
from didymosnet.patches import PairSampler, PatchDataset, make_patches
from didymosnet.patches import build as build_mod
from didymosnet.patches.correspond import REASONS
from didymosnet.patches.synthetic import _look_at, render_sphere_view, write_sphere_scene
from didymosnet.scenes.geometry import project
from didymosnet.scenes.scene import load_scene

SIZE = 160


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    root = tmp_path_factory.mktemp("scenes")
    return [write_sphere_scene(root / f"s{k}", n_images=6, size=SIZE, seed=k) for k in range(2)]


@pytest.fixture(scope="module")
def built(scenes, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "sift.h5"
    # parallel OpenCV work in this process first: forked workers used to hang after it
    from didymosnet.features.detect import detect_sift

    detect_sift((np.random.default_rng(0).random((256, 256)) * 255).astype(np.uint8), 500)
    stats = make_patches(scenes, out, {"n_features": 400}, workers=2, progress=False, log=lambda *a: None)
    return out, stats


def _ray_sphere(cam, R, t, uv):
    """Independent exact range to the unit sphere (not from the stored maps)."""
    from didymosnet.scenes.geometry import pixel_rays

    C = -R.T @ t
    d = pixel_rays(cam, uv) @ R
    b = d @ C
    return C, d, -b - np.sqrt(b * b - (C @ C - 1.0))


def test_counts_and_layout(built):
    out, stats = built
    assert not out.with_name(out.name + ".partial").exists()
    with PatchDataset(out) as ds:
        n = len(ds)
        assert n == stats["patches"] > 150
        assert ds.patches.shape == (n, 32, 32) and ds.patches.dtype == np.uint8
        assert ds.attrs["complete"] and ds.config["detector"] == "sift"
        assert json.loads(ds.attrs["scenes"]) and ds.attrs["version"] == 1
        _, cnt = np.unique(ds.track, return_counts=True)
        assert len(cnt) == stats["tracks"] > 30 and cnt.min() >= 2
        # one patch per image per track
        key = ds.track * 1000 + ds.image_index
        assert len(np.unique(key)) == n
        # tracks never span scenes
        for t in np.unique(ds.track):
            assert len(np.unique(ds.scene[ds.track == t])) == 1
        assert set(np.unique(ds.scene)) == {0, 1}
    r = stats["reasons"]
    assert set(r) == set(REASONS)
    assert r["kept"] > 0 and r["occluded"] > 0 and r["not_found"] > 0 and r["no_depth"] > 0
    assert stats["pairs"] == 2 * 15 and len(stats["per_scene"]) == 2


def test_ground_truth_residual(built, scenes):
    """Kept correspondences re-checked with exact ray-sphere geometry (independent of the
    range maps): median reprojection error < 1 px, every one within 3 px."""
    out, stats = built
    assert stats["residual_px_median"] < 1.0
    with PatchDataset(out) as ds:
        sc = [load_scene(s) for s in scenes]
        a, b = ds.edges["a"], ds.edges["b"]
        assert len(a) > 100
        err = []
        for i, j in zip(a, b):
            s = sc[ds.scene[i]]
            ia, ib = int(ds.image_id[i]), int(ds.image_id[j])
            cam, (Ra, ta) = s.camera(ia), s.pose(ia)
            C, d, rng = _ray_sphere(cam, Ra, ta, ds.xy[i][None].astype(np.float64))
            X = C + rng[:, None] * d
            uv = project(s.camera(ib), *s.pose(ib), X)[0][0]
            err.append(np.linalg.norm(uv - ds.xy[j]))
        err = np.array(err)
        assert np.median(err) < 1.0 and err.max() <= 3.0 + 1e-3
        # the stored residual went through the bilinear range map: same up to ~0.1 px
        assert np.abs(err - ds.edges["residual"]).max() < 0.15
        assert np.all(ds.edges["perspective"] <= 60.0)


def _ncc(p, q):
    p = p.reshape(len(p), -1).astype(np.float64)
    q = q.reshape(len(q), -1).astype(np.float64)
    p = (p - p.mean(1, keepdims=True)) / (p.std(1, keepdims=True) + 1e-6)
    q = (q - q.mean(1, keepdims=True)) / (q.std(1, keepdims=True) + 1e-6)
    return (p * q).mean(1)


def test_matching_patches_correlate(built):
    out, _ = built
    with PatchDataset(out) as ds:
        a, b = ds.edges["a"], ds.edges["b"]
        pos = _ncc(ds[a], ds[b])
        rng = np.random.default_rng(0)
        i, j = rng.integers(0, len(ds), (2, 2000))
        keep = ds.track[i] != ds.track[j]
        neg = _ncc(ds[i[keep]], ds[j[keep]])
        assert np.median(pos) > 0.6
        assert np.median(pos) > np.median(neg) + 0.4


def test_patches_are_cut_as_documented(built, scenes):
    out, _ = built
    with PatchDataset(out) as ds:
        s = load_scene(scenes[1])
        rows = np.flatnonzero((ds.scene == 1) & (ds.image_id == s.image_ids[2]))
        img = to_uint8(s.load_image(s.image_ids[2]))
        ref = cut_patches(img, ds.xy[rows], 16 * ds.scale[rows], ds.angle[rows])
        assert np.array_equal(ref, ds[rows])


def test_on_disk_reads_match_ram(built):
    out, _ = built
    with PatchDataset(out) as ram, PatchDataset(out, in_memory=False) as disk:
        idx = np.array([7, 2, 2, len(ram) - 1, 0])
        assert np.array_equal(ram[idx], disk[idx])


def test_sampler(built):
    out, _ = built
    with PatchDataset(out) as ds:
        smp = PairSampler(ds, batch_pairs=16, max_perspective=60, seed=3)
        batches = list(smp.batches(0))
        assert len(batches) == len(smp) >= 2
        for ia, ib in batches:
            assert len(ia) == 16
            assert np.array_equal(ds.track[ia], ds.track[ib])
            assert len(np.unique(ds.track[ia])) == 16  # in-batch negatives are true negatives
            assert np.all(ds.perspective(ia, ib) <= 60)
            assert np.all(ia != ib)
            assert smp.get(ia, ib).shape == (32, 32, 32)
        again = list(PairSampler(ds, batch_pairs=16, seed=3).batches(0))
        assert all(np.array_equal(x[0], y[0]) for x, y in zip(batches, again))
        other = list(PairSampler(ds, batch_pairs=16, seed=4).batches(0))
        assert not all(np.array_equal(x[0], y[0]) for x, y in zip(batches, other))
        # a tight perspective limit removes pairs
        tight = PairSampler(ds, batch_pairs=1, max_perspective=10, seed=0)
        assert tight.n_pairs < smp.n_pairs
        assert np.all(ds.perspective(tight._a, tight._b) <= 10)


def test_fast_variant(scenes, tmp_path):
    out = tmp_path / "fast.h5"
    st = make_patches(scenes[:1], out, {"detector": "fast", "n_features": 400}, workers=1, progress=False, log=lambda *a: None)
    assert st["patches"] > 30 and st["residual_px_median"] < 1.5
    with PatchDataset(out) as ds:
        lev = np.round(np.log(ds.scale) / np.log(1.2))
        assert np.allclose(ds.scale, 1.2**lev, rtol=1e-4)
        s = load_scene(scenes[0])
        rows = np.flatnonzero(ds.image_id == s.image_ids[0])
        img = to_uint8(s.load_image(s.image_ids[0]))
        assert np.array_equal(cut_patches(img, ds.xy[rows], 31 * ds.scale[rows], ds.angle[rows]), ds[rows])


def test_no_depth_scene(tmp_path):
    s = write_sphere_scene(tmp_path / "nodepth", n_images=2, size=64, with_depth=False)
    with pytest.raises(UserError, match="--depth-only"):
        make_patches([s], tmp_path / "x.h5", progress=False)
    assert main(["make-patches", str(s), "--out", str(tmp_path / "x.h5"), "--quiet"]) == 2


def test_pairs_without_correspondences_are_skipped(tmp_path):
    from didymosnet.scenes.scene import Camera
    from didymosnet.scenes.writer import SceneWriter

    cam = Camera(96, 96, 106.0, 106.0, 48.0, 48.0)
    w = SceneWriter(tmp_path / "opp", body="sphere", unit="radius")
    sun = np.array([0.0, 0.0, 1.0])
    for i, C in enumerate([[3.5, 0, 0], [3.4, 0.3, 0.2], [-3.5, 0, 0.1]]):
        R, t = _look_at(np.array(C, float), 0.0)
        img, depth, mask = render_sphere_view(cam, R, t, sun)
        w.add_image(i + 1, f"{i}.png", cam, R, t, image=img, depth=depth, mask=mask)
    w.close(ext=".txt")
    st = make_patches(
        [tmp_path / "opp"], tmp_path / "o.h5", {"max_perspective": 180.0}, workers=1, progress=False, log=lambda *a: None
    )
    assert st["pairs"] == 3 and st["pairs_skipped"] == 2
    assert st["patches"] > 0


def test_interrupt_and_resume(scenes, tmp_path, monkeypatch, built):
    """A build killed in scene 2 leaves FILE.partial (complete=False); --resume finishes it
    and gives exactly the uninterrupted result."""
    out = tmp_path / "r.h5"
    partial = tmp_path / "r.h5.partial"
    calls = {"n": 0}
    real = build_mod.correspond_pair

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 15 + 7:  # 7th pair of scene 2 (6 finished)
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(build_mod, "correspond_pair", flaky)
    with pytest.raises(KeyboardInterrupt):
        make_patches(scenes, out, {"n_features": 400}, workers=1, progress=False, log=lambda *a: None)
    assert partial.exists() and not out.exists()
    with h5py.File(partial, "r") as f:
        assert not f.attrs["complete"] and f["patches"].shape[0] > 0
    with pytest.raises(UserError, match="incomplete"):
        PatchDataset(partial)
    with pytest.raises(UserError, match="configuration"):
        make_patches(scenes, out, {"n_features": 300}, resume=True, workers=1, progress=False, log=lambda *a: None)
    calls["n"] = 0
    monkeypatch.setattr(build_mod, "correspond_pair", lambda *a, **k: (calls.__setitem__("n", calls["n"] + 1), real(*a, **k))[1])
    make_patches(scenes, out, {"n_features": 400}, resume=True, workers=1, progress=False, log=lambda *a: None)
    assert calls["n"] == 15 - 6  # only the unfinished pairs of scene 2 were matched
    assert out.exists() and not partial.exists()
    ref_path, _ = built
    with PatchDataset(out) as a, PatchDataset(ref_path) as b:
        assert np.array_equal(a.patches, b.patches) and np.array_equal(a.track, b.track)
        assert np.array_equal(a.edges["a"], b.edges["a"])


def test_cli(scenes, tmp_path, capsys):
    out = tmp_path / "c.h5"
    rc = main(["make-patches", str(scenes[0]), "--out", str(out), "--n-features", "300", "--workers", "1", "--quiet"])
    assert rc == 0 and out.exists()
    txt = capsys.readouterr().out
    for r in ("not_found", "occluded", "outside_mask", "scale_mismatch", "not_bijective"):
        assert r in txt
    assert main(["make-patches", str(scenes[0]), "--out", str(out), "--quiet"]) == 2  # exists


def test_orientation_check(scenes):
    """``angle_tol``: correspondences whose detected B orientation is more than angle_tol from
    A's orientation carried into B by the ground truth are rejected (``orientation_mismatch``);
    off by default (the paper checks scale only)."""
    from didymosnet.features.detect import detect_sift
    from didymosnet.patches.correspond import image_keypoints, correspond_pair, predicted_angle

    sc = load_scene(scenes[0])
    views = build_mod._scene_views(sc)
    kps = [image_keypoints(detect_sift(to_uint8(sc.load_image(i)), 400), v) for i, v in zip(sc.image_ids, views)]
    n_kept = n_rej = 0
    for i in range(len(kps) - 1):
        a, b, va, vb = kps[i], kps[i + 1], views[i], views[i + 1]
        off = correspond_pair(a, b, va, vb)
        assert off.counts["orientation_mismatch"] == 0
        uv = project(vb.cam, vb.R, vb.t, np.nan_to_num(a.X))[0]
        pred = predicted_angle(a, va, vb, uv)
        diff = np.degrees(np.abs(np.angle(np.exp(1j * (b.kp.angle[off.ib] - pred[off.ia])))))
        on = correspond_pair(a, b, va, vb, angle_tol=30.0)
        expect = off.ia[diff <= 30.0]
        assert np.array_equal(on.ia, expect)
        assert on.counts["orientation_mismatch"] == len(off.ia) - len(expect)
        assert on.counts["kept"] + on.counts["orientation_mismatch"] == off.counts["kept"]
        assert correspond_pair(a, b, va, vb, angle_tol=0.0).counts["kept"] <= on.counts["kept"]
        n_kept += on.counts["kept"]
        n_rej += on.counts["orientation_mismatch"]
    assert n_kept > 30 and n_rej > 0


def test_bad_angle_tol():
    for bad in (-5.0, 200.0, float("nan")):
        with pytest.raises(UserError, match="angle_tol"):
            build_mod.resolve_conf({"angle_tol": bad})
    assert build_mod.resolve_conf({"angle_tol": 30})["angle_tol"] == 30


def test_first_resume_after_a_kill_mid_append(scenes, tmp_path, built):
    """SIGKILL-like death (os._exit, nothing flushed or closed) while scene 2 is being appended to
    FILE.partial: the first --resume must finish the build, identical to the uninterrupted one."""
    import subprocess
    import sys

    out = tmp_path / "k.h5"
    code = f"""
import os, sys
import didymosnet.patches.storage as st
from didymosnet.patches.build import make_patches
real = st.PatchWriter.add_edges
calls = {{"n": 0}}
def dying(self, **kw):
    calls["n"] += 1
    if calls["n"] == 2:  # scene 2: its patches and images are appended, its edges half written
        for k in list(st._EDGE_FIELDS)[:2]:
            st._append(self.f["edges"][k], kw[k])
        os._exit(9)
    return real(self, **kw)
st.PatchWriter.add_edges = dying
make_patches({[str(s) for s in scenes]!r}, {str(out)!r}, {{"n_features": 400}}, workers=1, progress=False,
             log=lambda *a: None)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 9, r.stderr[-2000:]
    assert (tmp_path / "k.h5.partial").exists() and not out.exists()
    make_patches(scenes, out, {"n_features": 400}, resume=True, workers=1, progress=False, log=lambda *a: None)
    ref_path, _ = built
    with PatchDataset(out) as a, PatchDataset(ref_path) as b:
        assert np.array_equal(a.patches, b.patches) and np.array_equal(a.track, b.track)
        assert np.array_equal(a.edges["a"], b.edges["a"]) and np.array_equal(a.image_index, b.image_index)
