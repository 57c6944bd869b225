import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from didymosnet.features.detect import Keypoints, detect, detect_fast, detect_sift


def _texture(n=257, seed=0):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur((rng.random((n, n)) * 255).astype(np.uint8), (0, 0), 2)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)


def test_empty_image():
    for det in (detect_sift, detect_fast):
        kp = det(np.zeros((64, 64), np.uint8), 100)
        assert len(kp) == 0 and kp.xy.shape == (0, 2) and kp.scale.shape == (0,)
        assert len(kp.to_cv()) == 0 and len(kp.select(np.zeros(0, int))) == 0


@pytest.mark.parametrize("name", ["sift", "fast"])
def test_rotation_90_conventions(name):
    """np.rot90 turns the image 90° counter-clockwise on screen: keypoint (x, y) moves
    to (y, W-1-x) and the math-convention angle must grow by +90°."""
    img = _texture()
    kp = detect(img, name, 300)
    kp2 = detect(np.ascontiguousarray(np.rot90(img)), name, 300)
    pred = np.stack([kp.xy[:, 1], img.shape[1] - 1 - kp.xy[:, 0]], 1)
    d, j = cKDTree(kp2.xy).query(pred)
    ok = d < 0.05  # also checks there is no half-pixel bias (SIFT precise upscale)
    # ORB's higher pyramid levels are resized to rounded sizes, so are not exactly
    # rotation-covariant: judge FAST on its full-resolution level
    base = kp.octave == 0 if name == "fast" else np.ones(len(kp), bool)
    assert ok[base].mean() > 0.3
    ok &= base
    da = np.degrees(np.angle(np.exp(1j * (kp2.angle[j[ok]] - kp.angle[ok]))))
    assert np.median(da) == pytest.approx(90, abs=2)
    assert np.mean(np.abs(da - 90) < 5) > 0.6
    assert np.allclose(kp2.scale[j[ok]], kp.scale[ok], rtol=0.05)


def test_scale_definitions():
    img = _texture(512)
    sk = cv2.SIFT_create(200, enable_precise_upscale=True).detect(img, None)
    kp = Keypoints.from_cv(sk, "sift")
    assert np.allclose(np.sort(kp.scale), np.sort([k.size / 2 for k in sk]))
    assert np.allclose(np.sort(kp.patch_side), np.sort([8 * k.size for k in sk]))
    f = detect_fast(img, 500)
    # ORB pyramid: eta = 1.2**level, size = 31*eta
    assert np.allclose(f.scale, 1.2**f.octave, rtol=1e-4)
    assert len(np.unique(f.octave)) > 2
    assert np.allclose(f.patch_side, 31 * f.scale)
    # round trip through OpenCV keypoints
    back = Keypoints.from_cv(kp.to_cv(), "sift")
    assert np.allclose(back.xy, kp.xy) and np.allclose(back.scale, kp.scale)
    assert np.allclose(np.cos(back.angle - kp.angle), 1, atol=1e-5)
    assert np.array_equal(back.octave, kp.octave)


def test_deterministic_and_count():
    img = _texture(400, 1)
    a, b = detect_sift(img, 150), detect_sift(img, 150)
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.angle, b.angle)
    assert 100 <= len(a) <= 220  # n_features, plus extra orientations
    assert np.all(np.diff(a.score) <= 0)
    assert np.all(np.abs(a.angle) <= np.pi + 1e-6)


def test_to_cv_repacks_sift_octave_for_compute():
    """to_cv() re-packs OpenCV's SIFT octave word (octave | layer << 8 | xi << 16), so
    SIFT.compute on our keypoints gives OpenCV's own descriptors."""
    img = _texture(300, 3)
    sift = cv2.SIFT_create(300)
    cvk, d = sift.detectAndCompute(img, None)
    ours = Keypoints.from_cv(cvk, "sift").to_cv()
    assert [k.octave for k in ours] == [k.octave for k in cvk]
    _, d2 = sift.compute(img, ours)
    assert d2.shape == d.shape and np.array_equal(d2, d)


def test_dog_from_octave_0_in_input_pixels():
    """first_octave=0 (the dog0 detector): blobs are found at their centres in the input's pixels,
    at the scale the full DoG gives them, and it finds no keypoint finer than octave 0."""
    h, w = 240, 321  # odd width: the halving is not exact
    yy, xx = np.mgrid[0:h, 0:w]
    centres = [(60.0, 50.0), (200.0, 70.0), (120.0, 160.0), (260.0, 180.0)]
    img = np.zeros((h, w), np.float64)
    for cx, cy in centres:
        img += np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * 6.0**2))
    img = (255 * img / img.max()).astype(np.uint8)
    k0 = detect_sift(img, 0, first_octave=0, contrastThreshold=0.01)
    k1 = detect_sift(img, 0, contrastThreshold=0.01)
    assert len(k0) >= len(centres)
    d, j = cKDTree(k0.xy).query(np.array(centres))
    assert np.all(d < 1.0), d
    d1, j1 = cKDTree(k1.xy).query(np.array(centres))
    assert np.allclose(k0.scale[j], k1.scale[j1], rtol=0.15)
    assert np.array_equal(k0.octave[j], k1.octave[j1])
    tex = _texture(256)
    t0, t1 = detect_sift(tex, 0, first_octave=0), detect_sift(tex, 0)
    assert t0.octave.min() >= 0 and (t1.octave == -1).mean() > 0.3  # the 2× octave is gone
    assert t0.scale.min() > 0.9 * t1.scale[t1.octave >= 0].min()
    with pytest.raises(ValueError):
        detect_sift(img, 10, first_octave=1)


def test_dog_auto_octave_falls_back_to_the_full_pyramid():
    """first_octave="auto" (the doga detector): octave 0's keypoints when they are enough, else
    exactly the full pyramid's, and always the full pyramid when every keypoint is asked for."""
    tex = _texture(256)
    n0 = len(detect_sift(tex, 0, first_octave=0))
    few, many = max(1, n0 // 2), n0 + 50
    a, b = detect_sift(tex, few, first_octave="auto"), detect_sift(tex, few, first_octave=0)
    assert np.array_equal(a.xy, b.xy) and a.octave.min() >= 0
    a, b = detect_sift(tex, many, first_octave="auto"), detect_sift(tex, many)
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.scale, b.scale)
    assert np.array_equal(detect_sift(tex, 0, first_octave="auto").xy, detect_sift(tex, 0).xy)


def test_sift_in_mask_counts_the_keypoints_inside_the_mask():
    """OpenCV keeps the n strongest of the whole image, then masks: fewer than n remain. ``in_mask``
    keeps the n strongest inside the mask, i.e. the first n of every masked keypoint; without a
    mask it changes nothing."""
    tex = _texture(256)
    mask = np.zeros(tex.shape, np.uint8)
    mask[:, :128] = 255
    n = len(detect_sift(tex, 0, mask)) - 5
    cv_count = detect_sift(tex, n, mask)
    ours = detect_sift(tex, n, mask, in_mask=True)
    every = detect_sift(tex, 0, mask)
    assert len(cv_count) < n == len(ours)
    assert np.array_equal(ours.xy, every.xy[:n]) and np.array_equal(ours.angle, every.angle[:n])
    assert np.array_equal(detect_sift(tex, 50, in_mask=True).xy, detect_sift(tex, 50).xy)
    auto = detect_sift(tex, n, mask, first_octave="auto", in_mask=True)
    assert len(auto) == n and (auto.xy[:, 0] < 128.5).all()
