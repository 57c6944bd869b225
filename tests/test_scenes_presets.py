"""Render presets, Hapke photometry, camera ADC and campaign view sampling."""

import dataclasses

import numpy as np
import pytest

from didymosnet.errors import UserError
from didymosnet.scenes.photometry import expose, hapke, lunar_lambert
from didymosnet.scenes.presets import PRESETS, preset_conf, resolve_preset
from didymosnet.scenes.render import RenderConf
from didymosnet.scenes.shapes import BODIES, load_shape
from didymosnet.scenes.surface import SurfaceDetail
from didymosnet.scenes.viewpoints import Phase, sample_views


def _normal_albedo(ph: dict) -> float:
    kw = {k: v for k, v in ph.items() if k != "model"}
    return float(hapke(1.0, 1.0, 1e-4, **kw))


@pytest.mark.parametrize("theta_bar", [0.0, 15.0, 35.0])
def test_hapke_reciprocal_and_bounded(theta_bar):
    """BRDF = (I/F)/mu0 is symmetric under swapping incidence and emission (Helmholtz reciprocity)."""
    rng = np.random.default_rng(0)
    i, e = np.radians(rng.uniform(0, 85, 200)), np.radians(rng.uniform(0, 85, 200))
    az = rng.uniform(0, np.pi, 200)
    cos_g = np.cos(i) * np.cos(e) + np.sin(i) * np.sin(e) * np.cos(az)
    g = np.arccos(np.clip(cos_g, -1, 1))
    a = hapke(np.cos(i), np.cos(e), g, 0.3, theta_bar_deg=theta_bar) / np.cos(i)
    b = hapke(np.cos(e), np.cos(i), g, 0.3, theta_bar_deg=theta_bar) / np.cos(e)
    np.testing.assert_allclose(a, b, rtol=1e-9)
    assert np.all(a >= 0) and np.all(np.isfinite(a))
    # unlit or unseen: 0
    assert hapke(-0.1, 0.5, 0.3, 0.3) == 0.0 and hapke(0.5, -0.1, 0.3, 0.3) == 0.0


def test_hapke_roughness_darkens_the_limb_and_surge_brightens_opposition():
    g = np.radians(60.0)
    smooth = hapke(np.cos(np.radians(70)), np.cos(np.radians(10)), g, 0.3, theta_bar_deg=0.0)
    rough = hapke(np.cos(np.radians(70)), np.cos(np.radians(10)), g, 0.3, theta_bar_deg=30.0)
    assert rough < smooth  # shadowing by unresolved slopes at grazing incidence
    near = hapke(1.0, 1.0, np.radians(0.5), 0.1, B0=2.0, h=0.05)
    flat = hapke(1.0, 1.0, np.radians(0.5), 0.1, B0=0.0, h=0.05)
    assert near > 2.0 * flat
    # the phase curve falls off faster than lunar-Lambert's at large phase for a dark rough surface
    gs = np.radians([10.0, 90.0])
    hk = hapke(np.cos(gs / 2), np.cos(gs / 2), gs, 0.05, theta_bar_deg=28.0)
    ll = lunar_lambert(np.cos(gs / 2), np.cos(gs / 2), gs, 0.05)
    assert hk[1] / hk[0] < ll[1] / ll[0]


@pytest.mark.parametrize(
    "name,albedo",
    [("bennu", 0.045), ("itokawa", 0.27), ("eros", 0.23), ("67p", 0.068), ("generic", 0.10)],
)
def test_preset_hapke_matches_the_cited_albedo(name, albedo):
    """The solved Hapke parameters give the published geometric albedo (docs/scenes.md, 'Presets')."""
    assert _normal_albedo(PRESETS[name].photometry) == pytest.approx(albedo, rel=0.01)


def test_presets_build_and_legacy_is_the_old_default():
    assert preset_conf("legacy") == RenderConf()
    fields = {f.name for f in dataclasses.fields(SurfaceDetail)}
    for name, p in PRESETS.items():
        c = preset_conf(name, size=384)
        assert c.size == 384 and (c.preset == name or name == "legacy")
        assert set(p.detail) <= fields, name
        if name != "legacy":
            assert c.photometry["model"] == "hapke" and c.campaign and c.psf_sigma > 0 and c.adc_bits == 12
    assert resolve_preset("auto", "bennu").name == "bennu"
    assert resolve_preset("auto", "").name == "generic"
    assert {b for b in BODIES} <= set(PRESETS)
    with pytest.raises(UserError, match="unknown preset 'mars'.*valid: auto"):
        resolve_preset("mars", "bennu")
    # CLI-style overrides win; None means "the preset's"
    assert preset_conf("bennu", size=128, fov_deg=None).fov_deg == PRESETS["bennu"].camera.get("fov_deg", 20.0)


def test_adc_quantises_before_the_output_depth():
    rad = np.linspace(0.0, 0.1, 64 * 64).reshape(64, 64)
    img8, _ = expose(rad, np.random.default_rng(1), bits=8, adc_bits=12, read_noise=0.0, psf_sigma=0.0)
    assert img8.dtype == np.uint8 and img8.max() <= 255 and img8.min() == 0
    ref, _ = expose(rad, np.random.default_rng(1), bits=8, read_noise=0.0, psf_sigma=0.0)
    assert np.abs(img8.astype(int) - ref.astype(int)).max() <= 1  # the 12-bit stage moves a level at most


def test_pixel_aspect_binning():
    """Tall detector pixels (NEAR MSI 27 x 16 um): the noise is of the coarse rows, so in the square-pixel
    product it is correlated down a column and not along a row; the shape and exposure are kept."""
    rad = np.full((120, 120), 0.05)
    kw = dict(bits=8, read_noise=300.0, psf_sigma=0.0, exposure_jitter=(1.0, 1.0))
    sq, g1 = expose(rad, np.random.default_rng(0), **kw)
    tall, g2 = expose(rad, np.random.default_rng(0), pixel_aspect=27 / 16, **kw)
    assert tall.shape == sq.shape == (120, 120) and g1 == g2

    def corr(a, axis):
        a = a.astype(float) - a.mean()
        b = np.roll(a, 1, axis)
        return (a * b)[1:-1, 1:-1].mean() / a.var()

    assert abs(corr(sq, 0)) < 0.1 and abs(corr(sq, 1)) < 0.1
    assert corr(tall, 0) > 0.3 and abs(corr(tall, 1)) < 0.1
    assert abs(tall.mean() - sq.mean()) < 1.0
    with pytest.raises(UserError, match="pixel_aspect must be >= 1"):
        expose(rad, np.random.default_rng(0), pixel_aspect=0.5)


def test_deblur_and_stray_light():
    """A ground product's PSF correction (``deblur``: Wiener) restores the sharpness the PSF took and
    amplifies the noise; ``stray_light`` lifts the shadows beside a lit area. Off, both leave the image
    bit for bit."""
    x = np.zeros((96, 96))
    x[:, 48:] = 0.06  # a lit half beside a dark one
    kw = dict(bits=8, read_noise=20.0, psf_sigma=1.2, exposure_jitter=(1.0, 1.0))
    base, _ = expose(x, np.random.default_rng(0), **kw)
    same, _ = expose(x, np.random.default_rng(0), deblur=0.0, stray_light=(0.0, 0.0), **kw)
    assert np.array_equal(base, same)
    sharp, _ = expose(x, np.random.default_rng(0), deblur=0.003, **kw)
    edge = lambda a: np.abs(np.diff(a[10:-10, 40:56].astype(float), axis=1)).max(1).mean()  # noqa: E731
    assert edge(sharp) > 1.3 * edge(base)
    flat = lambda a: a[10:-10, 56:90].astype(float).std()  # noqa: E731
    assert flat(sharp) > 1.5 * flat(base)
    lifted, _ = expose(x, np.random.default_rng(0), stray_light=(0.2, 10.0), **kw)
    assert lifted[:, 38:46].mean() > base[:, 38:46].mean() + 5
    for bad in (dict(stray_light=(0.2, 0.0)), dict(stray_light=(1.5, 10.0)), dict(deblur=-1.0)):
        with pytest.raises(UserError, match="stray_light|deblur"):
            expose(x, np.random.default_rng(0), **bad, **kw)


def test_phase_camera_overrides_apply_to_that_phase_only():
    from didymosnet.scenes.render import _view_conf, check_phase_cameras
    from didymosnet.scenes.viewpoints import View

    camp = (Phase("far", 0.5, (1.0, 3.0), (10.0, 60.0)), Phase("close", 0.5, (0.05, 0.2), (25.0, 60.0), camera={"deblur": 0.01}))
    conf = RenderConf(campaign=camp)
    far, close = (View(np.eye(3), np.zeros(3), np.array([0, 0, 1.0]), {"campaign_phase": n}) for n in ("far", "close"))
    assert _view_conf(conf, far) is conf and _view_conf(conf, close).deblur == 0.01
    as_dict = RenderConf(campaign=({"name": "close", "weight": 1.0, "altitude": (0.05, 0.2), "phase_deg": (25.0, 60.0)},))
    assert _view_conf(as_dict, close) is as_dict  # dict phases, as sample_views takes them
    # camera and exposure only, checked before any view renders; pairs from scene.json stay hashable
    for bad in ({"deblurr": 0.01}, {"bits": 16}, {"size": 64}):
        typo = RenderConf(campaign=(Phase("close", 1.0, (0.05, 0.2), (25.0, 60.0), camera=bad),))
        with pytest.raises(UserError, match="cannot be set per phase"):
            check_phase_cameras(typo)
    ph = Phase("c", 1.0, (0.05, 0.2), (25.0, 60.0), camera={"stray_light": [0.15, 20]})
    assert hash(ph) == hash(Phase("c", 1.0, (0.05, 0.2), (25.0, 60.0), camera=[["stray_light", [0.15, 20]]]))


def test_campaign_views():
    shape = load_shape("bennu")
    camp = (
        Phase("survey", 0.5, (1.0, 3.0), (10.0, 60.0)),
        Phase("descent", 0.5, (0.05, 0.2), (25.0, 60.0), site=True, cone_deg=20.0),
    )
    views = sample_views(shape, 40, np.random.default_rng(3), campaign=camp, min_altitude=0.02)
    names = [v.info["campaign_phase"] for v in views]
    assert {"survey", "descent"} == set(names)
    R = shape.radius
    desc = [v for v in views if v.info["campaign_phase"] == "descent"]
    for v in views:
        lo, hi = (1.0, 3.0) if v.info["campaign_phase"] == "survey" else (0.05, 0.2)
        assert max(lo * R, 0.02) * 0.999 <= v.info["altitude"] <= hi * R * 1.001
    # every descent view looks at one site: the optical axes meet in one point
    A = np.stack([v.R[2] for v in desc])
    C = np.stack([-v.R.T @ v.t for v in desc])
    Pj = [np.eye(3) - np.outer(x, x) for x in A]
    P = np.linalg.solve(sum(Pj), sum(p @ c for p, c in zip(Pj, C)))
    assert max(np.linalg.norm(p @ (P - c)) for p, c in zip(Pj, C)) < 1e-9
    # oblique phases: emission from the radial direction in range, incidence = phase - emission
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    camp = (Phase("oblique", 1.0, (0.2, 0.3), (95.0, 100.0), emission_deg=(40.0, 55.0)),)
    obl = sample_views(shape, 12, np.random.default_rng(5), campaign=camp)
    for v in obl:
        C = -v.R.T @ v.t
        look = v.R[2]
        # the optical axis meets the mesh at P (slant range = altitude); e and i from P's face normal
        P = C + look * v.info["altitude"]
        tri = RayMeshIntersector(shape.trimesh).intersects_first(C[None], look[None])[0]
        f = shape.faces[tri]
        n = shape.face_normals[tri]
        assert abs((P - shape.vertices[f[0]]) @ n) < 1e-9 * R  # the first hit along the axis is P's face
        n = n if n @ P > 0 else -n
        e = np.degrees(np.arccos(np.clip(-look @ n, -1, 1)))
        i = np.degrees(np.arccos(np.clip(v.sun @ n, -1, 1)))
        assert 40.0 - 1e-6 <= e <= 55.0 + 1e-6 and 95.0 - 1e-6 <= v.info["phase_deg"] <= 100.0 + 1e-6
        assert abs(i - (v.info["phase_deg"] - e)) < 1e-6 and i < 90.0
    with pytest.raises(ValueError, match="emission_deg"):
        Phase("bad", 1.0, (0.2, 0.3), (95.0, 100.0), emission_deg=(60.0, 95.0))
    # legacy sampling is untouched by the new arguments
    a = sample_views(shape, 5, np.random.default_rng(7))
    b = sample_views(shape, 5, np.random.default_rng(7), campaign=(), min_altitude=0.0)
    assert all(np.array_equal(x.R, y.R) and np.array_equal(x.t, y.t) for x, y in zip(a, b))


def test_detail_seed_override_picks_the_surface(tmp_path):
    """A ``seed`` in the detail parameters picks the surface (a sweep over surfaces); without one the
    surface follows the render seed, as before."""
    import json

    from didymosnet.scenes.render import render_scene

    conf = RenderConf(size=48, shadows=False)
    a = render_scene("bennu", tmp_path / "a", 1, seed=3, conf=conf, workers=1, progress=False)
    b = render_scene("bennu", tmp_path / "b", 1, seed=3, conf=conf, workers=1, progress=False, detail_overrides={"seed": 11})
    ja, jb = (json.loads((d / "scene.json").read_text()) for d in (a, b))
    assert ja["renderer"]["detail_params"]["seed"] == 3
    assert jb["renderer"]["detail_params"]["seed"] == 11
    ia, ib = (sorted((d / "images").iterdir()) for d in (a, b))
    assert ia[0].read_bytes() != ib[0].read_bytes()
