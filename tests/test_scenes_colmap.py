"""COLMAP model round trips (bin/txt, ids from 0), pycolmap interop, and bad scene input."""

import numpy as np
import pytest

from didymosnet.errors import UserError
from didymosnet.scenes import Camera, load_scene
from didymosnet.scenes import colmap
from didymosnet.scenes.writer import SceneWriter


def _model(rng):
    cams = {0: colmap.ColmapCamera(0, "PINHOLE", 64, 48, np.array([70.0, 71.0, 32.0, 24.5]))}
    imgs, pts = {}, {}
    for i in range(3):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q *= np.sign(q[0])
        imgs[i] = colmap.ColmapImage(
            i, q, rng.normal(size=3), 0, f"img_{i}.png", rng.uniform(0, 60, (4, 2)), np.array([0, 1, -1, 2])
        )
    for p in range(3):
        pts[p] = colmap.ColmapPoint3D(
            p, rng.normal(size=3), np.array([1, 2, 3], np.uint8), 0.25, np.array([0, 1]), np.array([p, p])
        )
    return colmap.ColmapModel(cams, imgs, pts)


@pytest.mark.parametrize("ext", [".bin", ".txt"])
def test_roundtrip_ids_from_zero(tmp_path, ext):
    m = _model(np.random.default_rng(0))
    colmap.write_model(m, tmp_path, ext)
    r = colmap.read_model(tmp_path)
    assert sorted(r.images) == [0, 1, 2] and sorted(r.cameras) == [0] and sorted(r.points3D) == [0, 1, 2]
    for i in m.images:
        a, b = m.images[i], r.images[i]
        assert a.name == b.name and a.camera_id == b.camera_id
        np.testing.assert_array_equal(a.qvec, b.qvec)
        np.testing.assert_array_equal(a.tvec, b.tvec)
        np.testing.assert_array_equal(a.xys, b.xys)
        np.testing.assert_array_equal(a.point3D_ids, b.point3D_ids)
    np.testing.assert_array_equal(r.cameras[0].params, m.cameras[0].params)
    for p in m.points3D:
        np.testing.assert_array_equal(r.points3D[p].xyz, m.points3D[p].xyz)
        np.testing.assert_array_equal(r.points3D[p].image_ids, m.points3D[p].image_ids)
        assert r.points3D[p].error == m.points3D[p].error


def test_pycolmap_reads_our_model(tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    m = _model(np.random.default_rng(1))
    colmap.write_model(m, tmp_path, ".bin")
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.num_images() == 3 and rec.num_points3D() == 3
    for i, im in m.images.items():
        pim = rec.image(i)
        assert pim.name == im.name
        R = colmap.qvec_to_rotmat(im.qvec)
        np.testing.assert_allclose(pim.cam_from_world().rotation.matrix(), R, atol=1e-12)
        np.testing.assert_allclose(pim.cam_from_world().translation, im.tvec, atol=1e-12)
    assert list(rec.camera(0).params) == list(m.cameras[0].params)


def test_quaternion_roundtrip():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(20, random_state=0).as_matrix()
    for r in R:
        np.testing.assert_allclose(colmap.qvec_to_rotmat(colmap.rotmat_to_qvec(r)), r, atol=1e-12)


def _scene(tmp_path):
    cam = Camera(16, 12, 20.0, 20.0, 8.0, 6.0)
    w = SceneWriter(tmp_path, body="test", unit="km")
    w.add_image(
        0,
        "a.png",
        cam,
        np.eye(3),
        np.array([0, 0, 5.0]),
        image=np.zeros((12, 16), np.uint8),
        depth=np.full((12, 16), 5.0, np.float32),
    )
    w.close()
    return tmp_path


def test_missing_cameras_bin(tmp_path):
    _scene(tmp_path)
    (tmp_path / "cameras.bin").unlink()
    with pytest.raises(UserError, match="cameras.bin"):
        load_scene(tmp_path)


def test_truncated_images_bin(tmp_path):
    _scene(tmp_path)
    p = tmp_path / "images.bin"
    p.write_bytes(p.read_bytes()[:-7])
    with pytest.raises(UserError, match="images.bin.*truncated"):
        load_scene(tmp_path)


def test_no_model(tmp_path):
    with pytest.raises(UserError, match="no COLMAP model"):
        load_scene(tmp_path)


def test_unreadable_png(tmp_path):
    _scene(tmp_path)
    (tmp_path / "images" / "a.png").write_bytes(b"not a png")
    with pytest.raises(UserError, match="a.png"):
        load_scene(tmp_path).load_image(0)


def test_negative_depth(tmp_path):
    _scene(tmp_path)
    d = np.full((12, 16), 5.0, np.float32)
    d[3, 4] = -1
    np.save(tmp_path / "depth" / "a.npy", d)
    with pytest.raises(UserError, match="negative"):
        load_scene(tmp_path).load_depth(0)


def test_missing_depth_message(tmp_path):
    _scene(tmp_path)
    (tmp_path / "depth" / "a.npy").unlink()
    s = load_scene(tmp_path)
    assert not s.has_depth
    with pytest.raises(UserError, match="--depth-only"):
        s.load_depth(0)


def test_scene_accessors(tmp_path):
    _scene(tmp_path)
    s = load_scene(tmp_path)
    assert s.image_ids == [0] and s.names == {0: "a.png"} and s.body == "test" and s.unit == "km"
    np.testing.assert_allclose(s.center(0), [0, 0, -5.0])
    assert s.camera(0).K[0, 2] == 8.0 and s.sun(0) is None
    assert s.load_image(0).shape == (12, 16) and s.load_depth(0).dtype == np.float32
    assert s.load_mask(0).all()  # no mask file: finite depth


def test_rgb_replicated_gray_is_gray(tmp_path):
    import cv2

    _scene(tmp_path)
    g = np.arange(12 * 16, dtype=np.uint16).reshape(12, 16) * 300
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.dstack([g, g, g]))
    img = load_scene(tmp_path).load_image(0)
    assert img.dtype == np.uint16 and img.shape == (12, 16)
    np.testing.assert_array_equal(img, g)


def test_written_files_follow_the_umask(tmp_path):
    """The model files are written through mkstemp (0600); they get the usual 0666 & ~umask."""
    import os
    import stat

    from didymosnet.scenes.colmap import _atomic_write, _umask

    _atomic_write(tmp_path / "cameras.bin", b"x")
    mode = stat.S_IMODE(os.stat(tmp_path / "cameras.bin").st_mode)
    assert mode == 0o666 & ~_umask() and mode != 0o600 or _umask() == 0o066
