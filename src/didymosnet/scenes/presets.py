"""Render presets: per-body surface, photometry, camera and imaging campaign from published measurements.

``preset_conf(name_or_body, **overrides)`` gives the :class:`~.render.RenderConf` of a preset;
``didymosnet render --preset NAME`` does the same (``auto``: the body's own preset, or ``generic``
for a user's mesh). ``legacy``, the default, is the renderer of the standard datasets and the
shipped weights (scripts/build_standard_datasets.sh pins it): lunar-Lambert, one altitude spread,
the session-1 relief. It stays the default until a preset measures more real (docs/scenes.md).

Every number of a preset is cited in :data:`Preset.sources` and in docs/scenes.md ("Presets").
Lengths of the relief are relative to ``scale`` = bounding radius / 30 (see :class:`.surface.SurfaceDetail`);
campaign altitudes are in body radii above the surface point below the camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import UserError
from .viewpoints import Phase


@dataclass(frozen=True)
class Preset:
    """One render preset; ``detail`` overrides :meth:`.surface.SurfaceDetail.for_body`'s defaults."""

    name: str
    summary: str
    detail: dict = field(default_factory=dict)
    photometry: dict | None = None  # {"model": "hapke", w, b, c, B0, h, theta_bar_deg}; None: lunar-Lambert
    camera: dict = field(default_factory=dict)  # RenderConf camera fields (read_noise, full_well, adc_bits, exposure_*)
    campaign: tuple = ()  # viewpoints.Phase tuples; () = the legacy altitude spread
    sources: tuple = ()
    render: dict = field(default_factory=dict)  # other RenderConf fields (e.g. horizon_steps)


# Relief octaves tied to the finest GSD of the campaign: the smallest boulder of octave k has radius
# 0.1 · cell_k = 0.1 · (boulder_radius_max / 0.45) · scale · 2^-k; 8 octaves from 1.5 · scale reach
# ~0.26 % of scale (2 cm on Bennu), the few-pixel GSD of a 10-m descent frame at 384 px. Blocky
# boulders (height / radius 0.7: axial ratio c/a ~0.5 of Itokawa's and Ryugu's boulders, partly
# buried) and rougher small-scale relief (Hurst 0.6) for the rubble piles.
_RUBBLE_FINE = dict(boulder_octaves=8, noise_octaves=11, boulder_height=0.7, hurst=0.6)
_FINE_SHADOWS = dict(horizon_steps=8)  # the relief's own shadows marched over more scales

# Campaign phases (altitudes in body radii; docs/scenes.md, "Presets"), after OSIRIS-REx at Bennu
# (R ~ 0.25-0.29 km): Detailed Survey 3.6-5 km, Orbital A/B 1.3 km / 0.68 km, Recon A/B/C 1 km /
# 625 m / 250 m, the TAG descent from the 125 m Checkpoint to contact; and Hayabusa2 at Ryugu (5-20 km
# boxes, rehearsal descents to ~22 m). Phase angles: surveys at moderate phase, descents 25-70 deg.
_RUBBLE_CAMPAIGN = (
    Phase("survey", 0.3, (1.0, 4.0), (10.0, 90.0)),
    Phase("recon", 0.3, (0.08, 1.0), (20.0, 90.0)),
    Phase("descent", 0.4, (0.02, 0.4), (25.0, 70.0), site=True, cone_deg=25.0),
)
# NEAR at Eros (orbits of 200-350 km down to 50 km, a 5 km low pass; R ~ 17 km), Mars Express at
# Phobos (fly-bys), Rosetta at 67P (125 km down to a 6 km fly-by; R ~ 2.7 km).
_CRATERED_CAMPAIGN = (
    Phase("approach", 0.2, (3.0, 8.0), (10.0, 100.0)),
    Phase("survey", 0.5, (0.3, 3.0), (10.0, 100.0)),
    Phase("low orbit", 0.3, (0.05, 0.3), (20.0, 90.0)),
)

# Hapke parameters (photometry.hapke). Where a parameter was not found in a retrievable published
# fit it is marked "assumed"; w of the dark bodies is then solved so that the model's normal albedo
# (I/F at i = e = g = 0) equals the published geometric albedo (docs/scenes.md gives each solve).
_DARK_SURGE = dict(B0=2.28, h=0.0573)  # Phobos, Fornasier et al. 2024 (A&A 686, A203); stand-in for dark bodies

# Camera: a CCD with a 12-bit ADC (NEAR MSI; Hawkins et al. 1997) before the 8-bit product, the
# legacy noise figures and the legacy Gaussian PSF (sigma 0.6 px of the render). A PSF scaled from
# the optics' FWHM (1.2 native px, OSIRIS NAC) to the render size gave sigma 0.35 px, and renders
# with more high-frequency power than the real frames (docs/scenes.md), so it is not used.
_CCD = dict(read_noise=20.0, full_well=20000.0, adc_bits=12)

PRESETS: dict[str, Preset] = {
    "legacy": Preset(
        "legacy",
        "the renderer of the standard datasets (sessions 1-8): lunar-Lambert, uniform albedo scale 0.05, one altitude spread",
    ),
    "bennu": Preset(
        "bennu",
        "B-type rubble pile: boulders of every size down to cm, dark (albedo 0.045) with bright clasts, few small craters",
        detail=dict(
            _RUBBLE_FINE,
            boulder_slope=2.9,  # DellaGiustina et al. 2019 (Nat. Astron. 3, 341): -2.9 +- 0.3, D >= 8 m
            boulder_density=1.6,
            crater_density=0.4,  # small craters depleted below ~2-3 m (Bierhaus et al. 2022): half the rubble default
            crater_depth=0.2,  # d/D 0.10 +- 0.03 (Daly et al. 2020): depth/radius 0.2
            # per-boulder log-normal albedo factor. Golish et al. 2021's ~25 % FWHM (sigma ~0.11) is of map
            # pixels that each average several boulders; single boulders spread wider (two boulder types
            # of distinct reflectance: DellaGiustina et al. 2020): 0.25 (assumed; session 12 sweep at the
            # TAG frames' geometry: 76.4 -> 74.1 %)
            boulder_albedo_sigma=0.25,
            bright_fraction=0.02,
            bright_factor=(2.2, 3.0),
            # bright boulders' cumulative slope -4.4 (Clark et al. 2019) against -2.9 for all: their
            # share grows by 2^1.5 per halving of size, capped at 10 % (assumed)
            bright_slope=1.5,
            bright_fraction_max=0.1,
            # the rubble default caps candidates at 2 per cell (cost), which truncates the -2.9 power law
            # from the 3rd octave down; 8 lets it run to the cm octaves (session 10: realism 84.0 -> 79.5 %)
            max_per_cell=8,
            # angular blocks with rough faces ("many fractured boulders": Walsh et al. 2019, Nat. Geosci.
            # 12, 242): ellipsoids cut by 7 random planes (assumed), one finer lumpiness octave at 0.3
            # (session 11 sweep at the TAG frames' geometry: 77.8 -> 74.3 %; texture 0.5: 81.6 %)
            boulder_facets=7,
            boulder_texture=0.3,
        ),
        # w solved for geometric albedo 0.045 (Takir et al. 2015); theta_bar: Eros' 28 deg (assumed); b, c assumed
        photometry=dict(model="hapke", w=0.0582, b=0.25, c=0.6, theta_bar_deg=28.0, **_DARK_SURGE),
        # exposure: the median lit pixel (> 8 DN) of the TAG training frames 0-17 sits at 0.153 of the
        # 8-bit range (the held-out frames 22-41 are not used)
        camera=dict(_CCD, exposure_percentile=50.0, exposure_target=0.153),
        campaign=_RUBBLE_CAMPAIGN,
        render=_FINE_SHADOWS,
        sources=(
            "DellaGiustina et al. 2019",
            "Clark et al. 2019",
            "Bierhaus et al. 2022",
            "Daly et al. 2020",
            "Golish et al. 2021",
            "DellaGiustina et al. 2020",
            "Takir et al. 2015",
            "Walsh et al. 2019",
        ),
    ),
    "itokawa": Preset(
        "itokawa",
        "S-type rubble pile: boulder fields beside smooth regolith 'seas', albedo 0.27",
        detail=dict(
            _RUBBLE_FINE,
            boulder_slope=3.1,  # Michikami et al. 2008 (EPS 60, 13): -3.1 +- 0.1, D > 5 m, ~1e3 km^-2
            boulder_density=1.0,
            crater_density=0.3,  # "severe paucity of all craters" (Michel et al. 2009)
            boulder_albedo_sigma=0.08,
        ),
        # w 0.57 (Tatsumi et al. 2018), theta_bar 26 deg (Kitazato et al. 2008), opposition amplitude < 1
        # (Kitazato): B0 = 1; c solved for geometric albedo 0.27 (Tatsumi et al. 2018); h assumed
        photometry=dict(model="hapke", w=0.57, b=0.25, c=0.269, B0=1.0, h=0.0573, theta_bar_deg=26.0),
        camera=dict(_CCD),  # Hayabusa AMICA: 1024 x 1000 px
        campaign=_RUBBLE_CAMPAIGN,
        render=_FINE_SHADOWS,
        sources=("Michikami et al. 2008", "Michel et al. 2009", "Tatsumi et al. 2018", "Kitazato et al. 2008"),
    ),
    "eros": Preset(
        "eros",
        "S-type, regolith-blanketed and crater-dominated (saturated above ~100 m, small craters rare); albedo 0.23",
        detail=dict(
            # saturated above ~100 m, craters < 10 m "extremely rare" (Chapman 2002): 4 crater octaves
            # (radii ~880 m down to ~110 m) instead of 6, at 3x the density
            crater_density=3.0,
            crater_slope=2.0,
            crater_octaves=4,
            # freshest d/D 0.1 instead of 0.2 (assumed; session 13 sweep at the labels' geometry: with the
            # relief below, 81.2 -> 78.4 %): the frames' craters at incidence ~55 deg cast no floor shadows
            crater_depth=0.2,
            # density assumed: 0.15 strewed the MSI-scale views with boulders far denser than the real
            # frames show; 0.02 (session 12 sweep at the frames' oblique geometry: 90.3 -> 85.3 %)
            boulder_density=0.02,
            boulder_slope=3.25,  # Michikami & Hagermann 2021 (Icarus 357, 114282): -3.25 +- 0.14
            boulder_octaves=4,
            # regolith-blanketed: gentler relief than the legacy 0.05 (0.03 until session 12; 0.02 assumed,
            # session 13 sweep: 81.2 -> 79.2 %)
            noise_amplitude=0.02,
            hurst=0.5,  # rougher at metre scales than the default 0.75 (assumed; session 12 sweep: 85.3 -> 82.6 %)
        ),
        # w 0.33, single-lobe g = -0.25, theta_bar 28 deg at 550 nm (Li et al. 2004); B0 solved for
        # geometric albedo 0.23 (Li et al. 2004) with h assumed
        photometry=dict(model="hapke", w=0.33, b=0.25, c=1.0, B0=1.389, h=0.0573, theta_bar_deg=28.0),
        # NEAR MSI: 537 x 244 px, 12-bit (Hawkins et al. 1997); its PSF was degraded by hydrazine
        # contamination after a failed burn (deblurred products: ISIS msi2isis docs; Murchie et al.
        # 1999): sigma 1.2 px, chosen by the realism measure (1.2 vs 1.5 px, session 10). Its CCD pixels
        # are 16 x 27 um (96 x 161 urad), noise < 150 e-/px (NSSDC NEAR experiment page): pixel_aspect
        # 27/16 (the square-pixel products are resampled from them) and read noise 150 e- (the bound)
        camera=dict(_CCD, psf_sigma=1.2, pixel_aspect=27.0 / 16.0, read_noise=150.0),
        campaign=_CRATERED_CAMPAIGN,
        sources=("Li et al. 2004", "Michikami & Hagermann 2021", "Chapman 2002", "Hawkins et al. 1997", "NSSDC NEAR MSI"),
    ),
    "phobos": Preset(
        "phobos",
        "dark, crater-dominated, grooved; albedo 0.068",
        detail=dict(crater_density=3.0, crater_slope=2.0, boulder_density=0.1, noise_octaves=9),
        # w 0.072, B0 2.28, h 0.0573 (Fornasier et al. 2024); b, c and theta_bar 22 deg assumed
        photometry=dict(model="hapke", w=0.072, b=0.25, c=0.6, theta_bar_deg=22.0, **_DARK_SURGE),
        camera=dict(_CCD),
        campaign=_CRATERED_CAMPAIGN,
        sources=("Fornasier et al. 2024", "Basilevsky et al. 2014"),
    ),
    "67p": Preset(
        "67p",
        "comet nucleus: smooth dust deposits, cliffs and boulder fields, one candidate impact crater; albedo 0.068",
        detail=dict(
            crater_density=0.1,  # one candidate impact crater (El-Maarry et al. 2015)
            boulder_density=0.6,
            boulder_slope=2.5,  # Cambianica et al. 2019: 2.3-2.7 in Imhotep / Hatmehit (1.2-1.7 in Hapi)
            boulder_radius_max=0.8,
            noise_amplitude=0.08,
        ),
        # w solved for geometric albedo 0.068 (Feller et al. 2016); opposition "similar to Phobos"
        # (Fornasier et al. 2024); b, c and theta_bar 15 deg assumed
        photometry=dict(model="hapke", w=0.0877, b=0.25, c=0.6, theta_bar_deg=15.0, **_DARK_SURGE),
        camera=dict(_CCD),  # Rosetta OSIRIS NAC: 2048 px, PSF ~1.2 px FWHM
        campaign=_CRATERED_CAMPAIGN,
        sources=("El-Maarry et al. 2015", "Cambianica et al. 2019", "Fornasier et al. 2024"),
    ),
    "generic": Preset(
        "generic",
        "any small body (a user's mesh): a dark rubble surface (albedo 0.10), survey to descent",
        detail=dict(_RUBBLE_FINE, boulder_density=1.0, crater_density=1.0),
        photometry=dict(model="hapke", w=0.1284, b=0.25, c=0.6, theta_bar_deg=25.0, **_DARK_SURGE),
        camera=dict(_CCD),
        campaign=_RUBBLE_CAMPAIGN,
        render=_FINE_SHADOWS,
    ),
}


def resolve_preset(name: str, body: str) -> Preset:
    """The preset ``name``; ``auto`` = the body's own preset, or ``generic`` for a mesh file."""
    if name == "auto":
        name = body if body in PRESETS else "generic"
    if name not in PRESETS:
        raise UserError(f"unknown preset {name!r}; valid: auto, {', '.join(PRESETS)}")
    return PRESETS[name]


def preset_conf(name: str, body: str = "", **overrides):
    """The :class:`~.render.RenderConf` of preset ``name`` (``auto``: by ``body``), ``overrides`` on top."""
    from .render import RenderConf

    p = resolve_preset(name, body)
    kw = dict(p.render) | dict(p.camera)
    if p.name != "legacy":
        kw.update(
            preset=p.name,
            photometry=dict(p.photometry) if p.photometry else None,
            campaign=tuple(p.campaign),
            detail_params=dict(p.detail),
        )
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return RenderConf(**kw)
