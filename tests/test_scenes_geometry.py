"""Pinhole geometry: OpenCV pixel convention, range (not z) round trips, bilinear lookups."""

import numpy as np

from didymosnet.scenes import Camera, geometry
from didymosnet.scenes.viewpoints import look_at

CAM = Camera(100, 80, 120.0, 110.0, 50.0, 40.0)  # COLMAP principal point: image centre


def test_principal_point_is_opencv_centre():
    # COLMAP cx = W/2 is between pixels 49 and 50 in OpenCV pixels: the ray through u_cv = 49.5 is the axis
    r = geometry.pixel_rays(CAM, [[49.5, 39.5]])
    np.testing.assert_allclose(r, [[0, 0, 1]], atol=1e-15)


def test_backproject_project_roundtrip():
    rng = np.random.default_rng(0)
    R, t = look_at(np.array([0.0, 0.0, 10.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    uv = rng.uniform([0, 0], [99, 79], (500, 2))
    rng_ = rng.uniform(5, 15, 500)
    X = geometry.backproject(CAM, R, t, uv, rng_)
    uv2, z, dist = geometry.project(CAM, R, t, X)
    np.testing.assert_allclose(uv2, uv, atol=1e-9)
    np.testing.assert_allclose(dist, rng_, rtol=1e-12)  # range, not z
    assert np.all(z < dist + 1e-12) and np.all(z > 0)
    np.testing.assert_allclose(np.linalg.norm(X - geometry.camera_center(R, t), axis=1), rng_)


def test_sample_depth_bilinear_and_nan():
    d = np.arange(12, dtype=np.float32).reshape(3, 4)
    np.testing.assert_allclose(geometry.sample_depth(d, [[1.5, 0.5], [3, 2], [0, 0]]), [3.5, 11, 0])
    assert np.isnan(geometry.sample_depth(d, [[-0.1, 0], [3.01, 1]])).all()
    d[1, 2] = np.nan
    v = geometry.sample_depth(d, [[1.5, 0.5], [0.5, 0.5], [2.0, 1.0]])
    assert np.isnan(v[0]) and v[1] == 2.5 and np.isnan(v[2])


def test_relative_rotation_deg():
    from scipy.spatial.transform import Rotation

    R1 = Rotation.random(random_state=1).as_matrix()
    R2 = Rotation.from_rotvec([0, np.radians(37.0), 0]).as_matrix() @ R1
    assert abs(geometry.relative_rotation_deg(R1, R2) - 37.0) < 1e-9
    assert abs(geometry.relative_rotation_deg(R1, R1)) < 1e-6


def test_empty_input_shapes():
    assert geometry.pixel_rays(CAM, np.zeros((0, 2))).shape == (0, 3)
    uv, z, dist = geometry.project(CAM, np.eye(3), np.zeros(3), np.zeros((0, 3)))
    assert uv.shape == (0, 2) and z.shape == (0,) and dist.shape == (0,)
    assert geometry.sample_depth(np.ones((2, 2)), np.zeros((0, 2))).shape == (0,)
