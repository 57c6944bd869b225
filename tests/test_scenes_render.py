"""Renderer: geometric consistency of range maps, landmarks, determinism, depth-only, bad input."""

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.errors import UserError
from didymosnet.scenes import load_scene
from didymosnet.scenes.checks import landmark_reprojection, scene_consistency
from didymosnet.scenes.render import RenderConf, render_scene
from didymosnet.scenes.shapes import BODIES, load_shape


@pytest.fixture(scope="module")
def bennu_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenes") / "bennu"
    render_scene("bennu", out, 5, seed=1, conf=RenderConf(size=256, points_per_image=100), workers=2, progress=False)
    return out


def _digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


def test_scene_complete(bennu_scene):
    s = load_scene(bennu_scene)
    assert s.image_ids == list(range(5)) and s.body == "bennu" and s.unit == "km" and s.has_depth
    for i in s.image_ids:
        img, d, m = s.load_image(i), s.load_depth(i), s.load_mask(i)
        assert img.dtype == np.uint8 and img.shape == d.shape == m.shape == (256, 256)
        assert np.all(np.isfinite(d[m])) and m.mean() > 0.2
        if (~m).sum() > 100:  # lit surface brighter than shadow / sky
            assert img[m].mean() > 1.5 * max(img[~m].mean(), 1.0)
        assert abs(np.linalg.norm(s.sun(i)) - 1) < 1e-12 and np.all(d[m] > 0)


def test_geometric_consistency(bennu_scene):
    res = scene_consistency(load_scene(bennu_scene), rel_tol=0.005)
    assert res["pairs_with_overlap"] >= 8 and res["points"] > 50000
    assert res["fraction"] >= 0.97, res


def test_landmarks_reproject(bennu_scene):
    s = load_scene(bennu_scene)
    ids, xyz, obs = s.points3D
    assert len(ids) == 500 and sum(len(o) > 1 for o in obs.values()) > 100  # tracked across images
    res = landmark_reprojection(s)
    assert res["max_px"] <= 0.01, res


def test_pycolmap_agrees_on_projection(bennu_scene):
    """Independent check of frames and the +0.5 pixel shift: pycolmap's own projection of our landmarks."""
    pycolmap = pytest.importorskip("pycolmap")
    rec = pycolmap.Reconstruction(str(bennu_scene))
    rec.update_point_3d_errors()
    assert rec.num_points3D() == 500 and rec.compute_mean_reprojection_error() < 1e-6


def test_determinism_and_workers(tmp_path):
    conf = RenderConf(size=64, points_per_image=20)
    render_scene("itokawa", tmp_path / "a", 3, seed=7, conf=conf, workers=2, progress=False)
    render_scene("itokawa", tmp_path / "b", 3, seed=7, conf=conf, workers=1, progress=False)
    render_scene("itokawa", tmp_path / "c", 3, seed=8, conf=conf, workers=1, progress=False)
    da, db, dc = _digest(tmp_path / "a"), _digest(tmp_path / "b"), _digest(tmp_path / "c")
    assert da == db and len(da) == 3 * 3 + 4
    assert da["images/000000.png"] != dc["images/000000.png"]


def test_16bit_and_no_detail(tmp_path):
    render_scene("phobos", tmp_path / "p", 2, seed=0, conf=RenderConf(size=48, bits=16, detail=False), workers=1, progress=False)
    s = load_scene(tmp_path / "p")
    img = s.load_image(0)
    assert img.dtype == np.uint16 and img.max() > 255
    assert s.meta["renderer"]["detail"] is False and s.meta["renderer"]["detail_params"] is None


def test_interrupted_render_is_not_a_scene(tmp_path, monkeypatch):
    from didymosnet.scenes import render

    calls = []
    real = render._render_task

    def flaky(*a):
        if calls:
            raise KeyboardInterrupt
        calls.append(1)
        return real(*a)

    monkeypatch.setattr(render, "_render_task", flaky)
    with pytest.raises(KeyboardInterrupt):
        render_scene("bennu", tmp_path / "s", 3, seed=0, conf=RenderConf(size=32), workers=1, progress=False)
    assert (tmp_path / "s" / "images" / "000000.png").exists()
    with pytest.raises(UserError):
        load_scene(tmp_path / "s")
    assert not list((tmp_path / "s").rglob("*.tmp"))


def test_depth_only_leaves_images(bennu_scene, tmp_path):
    s0 = load_scene(bennu_scene)
    root = tmp_path / "real"
    shutil.copytree(bennu_scene, root)
    shutil.rmtree(root / "depth")
    shutil.rmtree(root / "masks")
    before = {k: v for k, v in _digest(root).items()}
    assert main(["render", "--scene", str(root), "--mesh", "bennu", "--depth-only", "--quiet"]) == 0
    after = _digest(root)
    assert all(after[k] == v for k, v in before.items())  # images and COLMAP untouched
    s = load_scene(root)
    assert s.has_depth
    d0, d = s0.load_depth(0), s.load_depth(0)
    both = np.isfinite(d0) & np.isfinite(d)
    # plain mesh vs relief: same body, ranges differ by the relief only (< 5%)
    assert both.mean() > 0.3 and np.median(np.abs(d[both] - d0[both]) / d0[both]) < 0.01
    res = scene_consistency(s)
    assert res["fraction"] >= 0.97, res


def test_67p_rescaled_volume():
    m = load_shape("67p")
    assert abs(m.trimesh.volume - 18.7) / 18.7 < 0.01
    assert abs(load_shape("bennu").trimesh.volume - 0.0623) < 0.001


def test_bad_input_one_line(tmp_path, capsys):
    assert main(["render", "--body", "vesta", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "vesta" in err and all(b in err for b in BODIES)
    with pytest.raises(UserError, match="unknown body"):
        load_shape("ceres")
    obj = tmp_path / "empty.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(UserError, match="no faces"):
        load_shape(obj)
    assert main(["render", "--body", str(obj), "--out", str(tmp_path / "y"), "--quiet"]) == 2
    assert "no faces" in capsys.readouterr().err
    # depth-only on a folder without a COLMAP model
    (tmp_path / "nomodel").mkdir()
    assert main(["render", "--scene", str(tmp_path / "nomodel"), "--mesh", "bennu", "--depth-only"]) == 2
    assert "no COLMAP model" in capsys.readouterr().err


def test_cli_truncated_model_and_bad_png(bennu_scene, tmp_path, capsys):
    root = tmp_path / "t"
    shutil.copytree(bennu_scene, root)
    (root / "cameras.bin").unlink()
    assert main(["render", "--scene", str(root), "--mesh", "bennu", "--depth-only", "--quiet"]) == 2
    assert "cameras.bin" in capsys.readouterr().err
    shutil.copy(bennu_scene / "cameras.bin", root / "cameras.bin")
    p = root / "images.bin"
    p.write_bytes(p.read_bytes()[:100])
    assert main(["render", "--scene", str(root), "--mesh", "bennu", "--depth-only", "--quiet"]) == 2
    assert "truncated" in capsys.readouterr().err
    shutil.copy(bennu_scene / "images.bin", p)
    (root / "images" / "000001.png").write_bytes(b"\x89PNG broken")
    sheet = tmp_path / "sheet.png"
    assert (
        main(["render", "--scene", str(root), "--mesh", "bennu", "--depth-only", "--quiet", "--contact-sheet", str(sheet)]) == 2
    )
    assert "000001.png" in capsys.readouterr().err


def test_cli_negative_depth(bennu_scene, tmp_path, capsys):
    root = tmp_path / "neg"
    shutil.copytree(bennu_scene, root)
    d = np.load(root / "depth" / "000002.npy")
    d[5, 5] = -0.1
    np.save(root / "depth" / "000002.npy", d)
    assert main(["render", "--scene", str(root), "--contact-sheet", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "000002.npy" in err and "negative" in err and "\n" not in err


def test_contact_sheet(bennu_scene, tmp_path):
    from PIL import Image

    from didymosnet.scenes.contact import contact_sheet

    out = contact_sheet([bennu_scene], tmp_path / "c.png", n_per_scene=3, thumb=96)
    im = Image.open(out)
    assert im.size == (3 * 100 + 4, 2 * 100 + 4)


def test_render_pool_after_parallel_opencv_does_not_hang(tmp_path):
    """A fork pool render (workers=2) after the parent ran multi-threaded OpenCV code (the demo's
    order: SIFT first, then render) finishes: no OpenCV thread-pool call inside a forked child."""
    import subprocess
    import sys

    code = (
        "import cv2, numpy as np, sys; cv2.setNumThreads(2); "
        "cv2.SIFT_create(500).detect(np.random.default_rng(0).integers(0, 255, (512, 512), dtype=np.uint8), None); "
        "from didymosnet.scenes.render import RenderConf, render_scene; "
        "render_scene('bennu', sys.argv[1], 2, seed=1, conf=RenderConf(size=64), workers=2, progress=False); "
        "print(cv2.getNumThreads())"
    )
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "s")], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-500:]
    assert out.stdout.split()[-1] == "2"  # the caller's OpenCV threads are restored


def test_aa_footprint_sharpens_shading_and_keeps_geometry(tmp_path):
    """A smaller anti-alias footprint keeps finer relief octaves in the shading (more pixel-scale energy);
    the relief's height, and so every range map, is the same: only grad h is ever faded."""
    hf = {}
    for aa in (1.0, 0.3):
        conf = RenderConf(size=96, points_per_image=20, aa_footprint=aa)
        render_scene("itokawa", tmp_path / str(aa), 2, seed=7, conf=conf, workers=1, progress=False)
        s = load_scene(tmp_path / str(aa))
        assert s.meta["renderer"]["aa_footprint"] == aa
        imgs = [s.load_image(i).astype(float) for i in range(2)]
        lap = [np.abs(im[1:-1, 1:-1] * 4 - im[:-2, 1:-1] - im[2:, 1:-1] - im[1:-1, :-2] - im[1:-1, 2:]) for im in imgs]
        hf[aa] = (np.mean([lp[im[1:-1, 1:-1] > 0].mean() for lp, im in zip(lap, imgs)]), [s.load_depth(i) for i in range(2)])
    assert hf[0.3][0] > 1.1 * hf[1.0][0]
    for a, b in zip(hf[1.0][1], hf[0.3][1]):
        np.testing.assert_array_equal(a, b)
