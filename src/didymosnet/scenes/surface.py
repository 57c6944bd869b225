"""Procedural multi-scale surface detail on top of a coarse shape model (numba kernels).

The coarse meshes have no relief below their facet size (25 m for Bennu, 260 m for Eros). The detail is
a height field ``h(X)`` of the **body-fixed 3D position** ``X`` (scene units), displaced along the normal
of the mesh facet a ray hits, so every view sees the same surface:

    surface = { X : (X - p0) . n_f = h(X) }   near facet f (point p0, outward unit normal n_f)

``h`` is the sum of (lengths in units of ``scale`` ~ bounding radius / 30)

* craters: simple-crater bowls with raised rims (depth/diameter 0.04-0.2, rim height 0.2 x depth, fresh
  ones deepest), centres drawn per cell of randomly rotated 3D grids, one grid per octave (radius from
  1.5 scale down by 2x per octave); equal expected count per cell gives a cumulative size-frequency
  distribution N(>D) ~ D^-2 (the equilibrium slope), steeper when ``crater_slope > 2``;
* boulders (rubble piles, Bennu / Itokawa; sparse elsewhere): lumpy ellipsoidal blocks combined by max,
  with a steeper power-law SFD (``boulder_slope``) and per-boulder albedo;
* fractal relief: fBm of 3D value noise (Hurst exponent ``hurst``).

Albedo varies with 3D low-frequency noise and per boulder. ``h`` and its exact gradient come from the
same kernel, so depth and shading come from the same surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import njit

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_K1 = np.uint64(0x9E3779B97F4A7C15)
_K2 = np.uint64(0xC2B2AE3D27D4EB4F)
_K3 = np.uint64(0x165667B19E3779F9)
_K4 = np.uint64(0xD6E8FEB86659FD93)
_S30, _S27, _S31, _S16 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(16)
_MASK16 = np.uint64(0xFFFF)
_OFF = 1 << 40
_INV16 = 1.0 / 65536.0
_BN = 0.35  # relative amplitude of the boulders' lumpiness
_BX = 0.4  # boulder profile h = H (1 - q^2)^_BX: steep sides, flattish top
_Q_RIM = 1.6  # crater influence ends at 1.6 radii (rim falloff)
_R_FRAC = (0.08, 0.5 / _Q_RIM)  # crater radius / cell size: influence <= half a cell -> 2x2x2 cells


@njit(inline="always")
def _mix(z):
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(inline="always")
def _cell(ix, iy, iz, salt):
    return _mix((np.uint64(ix + _OFF) * _K1) ^ (np.uint64(iy + _OFF) * _K2) ^ (np.uint64(iz + _OFF) * _K3) ^ salt)


@njit(inline="always")
def _u16(h, k):
    """k-th 16-bit uniform in [0, 1) of a 64-bit hash (k = 0..3)."""
    return (np.int64((h >> np.uint64(16 * k)) & _MASK16) + 0.5) * _INV16


@njit(inline="always")
def _rot(R, k, x, y, z, s):
    """(R[k] @ (x, y, z)) * s, indexing R (K, 3, 3) without creating views (no refcounting)."""
    return (
        (R[k, 0, 0] * x + R[k, 0, 1] * y + R[k, 0, 2] * z) * s,
        (R[k, 1, 0] * x + R[k, 1, 1] * y + R[k, 1, 2] * z) * s,
        (R[k, 2, 0] * x + R[k, 2, 1] * y + R[k, 2, 2] * z) * s,
    )


@njit(inline="always")
def _rot_t(R, k, x, y, z, s):
    return (
        (R[k, 0, 0] * x + R[k, 1, 0] * y + R[k, 2, 0] * z) * s,
        (R[k, 0, 1] * x + R[k, 1, 1] * y + R[k, 2, 1] * z) * s,
        (R[k, 0, 2] * x + R[k, 1, 2] * y + R[k, 2, 2] * z) * s,
    )


@njit(inline="always")
def _boulder_albedo(h2, al_bo, k):
    """Albedo factor of one boulder of octave ``k`` from its hash: uniform in [al_bo[0], al_bo[1]] when
    the log spread al_bo[2] is 0, else exp(al_bo[2]·N(0, 1)); a share of boulders ("bright clasts")
    is brighter by a factor uniform in [al_bo[4], al_bo[5]]: al_bo[3] in octave 0, times
    2^(al_bo[6]·k) (bright clasts with a steeper size-frequency slope), at most al_bo[7]. The shape
    entries follow: al_bo[8] facets, al_bo[9] their lowest cut, al_bo[10] texture (SurfaceDetail)."""
    if al_bo[2] > 0.0:
        h3 = _mix(h2 ^ _K3)
        u1 = max(_u16(h3, 0), 1e-6)
        a = math.exp(al_bo[2] * math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * _u16(h3, 1)))
    else:
        a = al_bo[0] + (al_bo[1] - al_bo[0]) * _u16(h2, 3)
    if al_bo[3] > 0.0:
        h4 = _mix(h2 ^ _K4)
        frac = al_bo[3] if al_bo[6] == 0.0 else min(al_bo[7], al_bo[3] * 2.0 ** (al_bo[6] * k))
        if _u16(h4, 0) < frac:
            a *= al_bo[4] + (al_bo[5] - al_bo[4]) * _u16(h4, 1)
    return a


@njit(inline="always")
def _fade(size, foot):
    """Weight of an octave of feature size ``size`` for a pixel footprint ``foot``: 1 above 1.5 px, 0 below 0.5."""
    if foot <= 0.0:
        return 1.0
    return min(1.0, max(0.0, size / foot - 0.5))


@njit(inline="always")
def _vnoise(x, y, z, salt):
    """3D value noise in [-1, 1] with quintic interpolation; returns (value, d/dx, d/dy, d/dz)."""
    fx, fy, fz = math.floor(x), math.floor(y), math.floor(z)
    ix, iy, iz = np.int64(fx), np.int64(fy), np.int64(fz)
    tx, ty, tz = x - fx, y - fy, z - fz
    ux = tx * tx * tx * (tx * (tx * 6.0 - 15.0) + 10.0)
    uy = ty * ty * ty * (ty * (ty * 6.0 - 15.0) + 10.0)
    uz = tz * tz * tz * (tz * (tz * 6.0 - 15.0) + 10.0)
    dux = 30.0 * tx * tx * (tx - 1.0) * (tx - 1.0)
    duy = 30.0 * ty * ty * (ty - 1.0) * (ty - 1.0)
    duz = 30.0 * tz * tz * (tz - 1.0) * (tz - 1.0)
    a = _u16(_cell(ix, iy, iz, salt), 0) * 2.0 - 1.0
    b = _u16(_cell(ix + 1, iy, iz, salt), 0) * 2.0 - 1.0
    c = _u16(_cell(ix, iy + 1, iz, salt), 0) * 2.0 - 1.0
    d = _u16(_cell(ix + 1, iy + 1, iz, salt), 0) * 2.0 - 1.0
    e = _u16(_cell(ix, iy, iz + 1, salt), 0) * 2.0 - 1.0
    f = _u16(_cell(ix + 1, iy, iz + 1, salt), 0) * 2.0 - 1.0
    g = _u16(_cell(ix, iy + 1, iz + 1, salt), 0) * 2.0 - 1.0
    h = _u16(_cell(ix + 1, iy + 1, iz + 1, salt), 0) * 2.0 - 1.0
    k1, k2, k3 = b - a, c - a, e - a
    k4, k5, k6 = a - b - c + d, a - c - e + g, a - b - e + f
    k7 = -a + b + c - d + e - f - g + h
    v = a + k1 * ux + k2 * uy + k3 * uz + k4 * ux * uy + k5 * uy * uz + k6 * uz * ux + k7 * ux * uy * uz
    gx = dux * (k1 + k4 * uy + k6 * uz + k7 * uy * uz)
    gy = duy * (k2 + k5 * uz + k4 * ux + k7 * uz * ux)
    gz = duz * (k3 + k5 * uy + k6 * ux + k7 * ux * uy)
    return v, gx, gy, gz


@njit(cache=True, fastmath=True)
def _height(
    x,
    y,
    z,
    cr_cell,
    cr_p,
    cr_rot,
    cr_salt,
    cr_depth,
    bo_cell,
    bo_p,
    bo_rot,
    bo_salt,
    bo_h,
    no_lam,
    no_amp,
    no_rot,
    no_salt,
    ncand,
    want_albedo,
    al_lam,
    al_amp,
    al_rot,
    al_salt,
    al_bo,
    foot,
):
    # foot: pixel footprint (scene units) for anti-aliasing the *gradient* only (h is never filtered):
    #   octaves whose features are below ~1 px fade out of grad h; foot <= 0 keeps all.
    # ncand: (Kc + Kb,) int64 candidates per cell of each crater then boulder octave
    """h(X) and grad h at one body-frame point; also the albedo factor if ``want_albedo``."""
    h = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    r_lo, r_hi = _R_FRAC
    # ---- craters: 2x2x2 nearest cells of each octave, ncand candidates per cell
    for k in range(cr_cell.shape[0]):
        c = cr_cell[k]
        R = cr_rot
        wk = _fade(0.2 * c, foot)
        px, py, pz = _rot(R, k, x, y, z, 1.0 / c)
        bx, by, bz = math.floor(px - 0.5), math.floor(py - 0.5), math.floor(pz - 0.5)
        for ci in range(8):
            ix = np.int64(bx) + (ci & 1)
            iy = np.int64(by) + ((ci >> 1) & 1)
            iz = np.int64(bz) + ((ci >> 2) & 1)
            hc = _cell(ix, iy, iz, cr_salt[k])
            for j in range(ncand[k]):
                h1 = _mix(hc + np.uint64(j + 1) * _K4)
                if _u16(h1, 0) >= cr_p[k]:
                    continue
                dx = px - (ix + _u16(h1, 1))
                dy = py - (iy + _u16(h1, 2))
                dz = pz - (iz + _u16(h1, 3))
                rho2 = dx * dx + dy * dy + dz * dz
                if rho2 >= 0.25:  # beyond the largest possible influence radius (half a cell)
                    continue
                h2 = _mix(h1 ^ _K1)
                r = r_lo * (r_hi / r_lo) ** _u16(h2, 0)  # radius / cell, log-uniform within the octave
                if rho2 >= (_Q_RIM * r) ** 2:
                    continue
                rho = math.sqrt(rho2)
                q = rho / r
                fresh = _u16(h2, 1)
                dep = cr_depth[k] * r * c * (0.2 + 0.8 * fresh * fresh)  # depth (scene units)
                rim = 0.2 * dep
                if q < 1.0:
                    hv = -dep + (dep + rim) * q * q
                    dh = 2.0 * (dep + rim) * q
                else:
                    s = (_Q_RIM - q) / (_Q_RIM - 1.0)
                    hv = rim * s * s * s
                    dh = -3.0 * rim * s * s / (_Q_RIM - 1.0)
                h += hv
                if rho > 1e-12:
                    w = wk * dh / (r * c * rho)  # dh/dq * dq/drho / rho, rho in cell units -> scene units
                    ex, ey, ez = _rot_t(R, k, dx, dy, dz, w)
                    gx += ex
                    gy += ey
                    gz += ez
    # ---- boulders: ellipsoidal domes, max-combined
    bmax = 0.0
    bgx = 0.0
    bgy = 0.0
    bgz = 0.0
    balb = 1.0
    for k in range(bo_cell.shape[0]):
        c = bo_cell[k]
        R = bo_rot
        wk = _fade(0.25 * c, foot)
        px, py, pz = _rot(R, k, x, y, z, 1.0 / c)
        bx, by, bz = math.floor(px - 0.5), math.floor(py - 0.5), math.floor(pz - 0.5)
        for ci in range(8):
            ix = np.int64(bx) + (ci & 1)
            iy = np.int64(by) + ((ci >> 1) & 1)
            iz = np.int64(bz) + ((ci >> 2) & 1)
            hc = _cell(ix, iy, iz, bo_salt[k])
            for j in range(ncand[cr_cell.shape[0] + k]):
                h1 = _mix(hc + np.uint64(j + 1) * _K4)
                if _u16(h1, 0) >= bo_p[k]:
                    continue
                ox = px - (ix + _u16(h1, 1))
                oy = py - (iy + _u16(h1, 2))
                oz = pz - (iz + _u16(h1, 3))
                if ox * ox + oy * oy + oz * oz >= 0.2025:  # beyond the largest boulder (0.45 cell)
                    continue
                h2 = _mix(h1 ^ _K2)
                r = 0.1 * (0.45 / 0.1) ** _u16(h2, 0)  # radius / cell
                sx = r * (0.55 + 0.45 * _u16(h2, 1))
                sy = r * (0.55 + 0.45 * _u16(h2, 2))
                sz = r
                dx = ox / sx
                dy = oy / sy
                dz = oz / sz
                q2 = dx * dx + dy * dy + dz * dz
                if q2 >= 1.0:
                    continue
                # half of d(q2)/d(dx, dy, dz): the ellipsoid's, or the cutting facet's
                hx, hy, hz = dx, dy, dz
                nf = np.int64(al_bo[8])
                if nf > 0:  # angular blocks: the ellipsoid cut by nf random planes at t in [cut, 1]
                    qm = math.sqrt(q2)
                    for i in range(nf):
                        hf = _mix(h2 + np.uint64(i + 1) * _K3)
                        fz = 2.0 * _u16(hf, 0) - 1.0
                        fp = 2.0 * math.pi * _u16(hf, 1)
                        fr = math.sqrt(max(0.0, 1.0 - fz * fz))
                        ft = al_bo[9] + (1.0 - al_bo[9]) * _u16(hf, 2)
                        fx, fy, fz = fr * math.cos(fp) / ft, fr * math.sin(fp) / ft, fz / ft
                        qf = dx * fx + dy * fy + dz * fz
                        if qf > qm:
                            qm = qf
                            hx, hy, hz = qm * fx, qm * fy, qm * fz
                    if qm >= 1.0:
                        continue
                    q2 = qm * qm
                H = bo_h[k] * r * c
                base = max(1.0 - q2, 1e-3)
                # lumpy, angular blocks: the dome is modulated by value noise in the boulder's frame
                nv, nx, ny, nz = _vnoise(ox * 3.0 / r + 17.0 * _u16(h2, 3), oy * 3.0 / r, oz * 3.0 / r, h2)
                mod = 1.0 + _BN * nv
                tex = al_bo[10]
                if tex > 0.0:  # fine texture of the block's surface: one more octave, 3x finer
                    tv, tx, ty, tz = _vnoise(ox * 9.0 / r, oy * 9.0 / r + 29.0 * _u16(h2, 3), oz * 9.0 / r, h2 ^ _K1)
                    mod += tex * tv
                bb = base**_BX
                hv = H * bb * mod
                if hv > bmax:
                    bmax = hv
                    w1 = -2.0 * _BX * H * bb / base * mod  # d(H base^BX)/d(q2) * dq2/dp factor
                    w2 = H * bb * _BN * 3.0 / r
                    ux, uy, uz = w1 * hx / sx + w2 * nx, w1 * hy / sy + w2 * ny, w1 * hz / sz + w2 * nz
                    if tex > 0.0:
                        w3 = H * bb * tex * 9.0 / r
                        ux, uy, uz = ux + w3 * tx, uy + w3 * ty, uz + w3 * tz
                    bgx, bgy, bgz = _rot_t(R, k, ux, uy, uz, wk / c)
                    balb = _boulder_albedo(h2, al_bo, k)
    h += bmax
    gx += bgx
    gy += bgy
    gz += bgz
    # ---- fractal relief
    for k in range(no_lam.shape[0]):
        R = no_rot
        px, py, pz = _rot(R, k, x, y, z, 1.0 / no_lam[k])
        v, nx, ny, nz = _vnoise(px, py, pz, no_salt[k])
        a = no_amp[k]
        h += a * v
        ex, ey, ez = _rot_t(R, k, nx, ny, nz, a / no_lam[k] * _fade(0.25 * no_lam[k], foot))
        gx += ex
        gy += ey
        gz += ez
    alb = 1.0
    if want_albedo:
        alb = balb
        for k in range(al_lam.shape[0]):
            px, py, pz = _rot(al_rot, k, x, y, z, 1.0 / al_lam[k])
            # the grain octaves (k >= 3) fade out below a wavelength of ~3 pixel footprints (gone at 1); the
            # coarse three never fade (every earlier render)
            wk = _fade(0.5 * al_lam[k], foot) if k >= 3 else 1.0
            alb += al_amp[k] * wk * _vnoise(px, py, pz, al_salt[k])[0]
        alb = max(alb, 0.2)
    return h, gx, gy, gz, alb


@dataclass
class SurfaceDetail:
    """Parameters of the procedural detail; lengths relative to ``scale`` (scene units, ~radius/30).

    ``scale`` is in scene units; ``seed`` fixes the surface (not the views).
    """

    scale: float
    seed: int = 0
    crater_octaves: int = 6
    crater_radius_max: float = 1.5  # largest crater radius / scale
    crater_density: float = 2.5  # expected crater centres per cell of the largest octave
    crater_slope: float = 2.0  # cumulative SFD exponent b, N(>D) ~ D^-b
    crater_depth: float = 0.4  # depth / radius of the freshest craters (d/D = 0.2)
    boulder_octaves: int = 4
    boulder_radius_max: float = 0.5  # largest boulder radius / scale
    boulder_density: float = 0.0  # expected boulder centres per cell of the largest octave
    boulder_slope: float = 3.0  # boulder SFD exponent (steep, as measured on Bennu/Itokawa)
    boulder_height: float = 0.8  # dome height / radius
    noise_octaves: int = 7
    noise_wavelength: float = 2.0  # longest noise wavelength / scale
    noise_amplitude: float = 0.05  # amplitude of the longest octave / scale
    hurst: float = 0.75
    albedo_variation: float = 0.12
    albedo_grain: float = 0.0  # > 0: amplitude of each albedo octave finer than the three of albedo_variation
    albedo_grain_octaves: int = 8  # ... wavelengths 0.25·scale, 0.125·scale, ... (halving); faded below ~3 px
    boulder_albedo: tuple = (0.7, 1.1)  # per-boulder albedo factor, uniform in this range (when the sigma is 0)
    boulder_albedo_sigma: float = 0.0  # > 0: per-boulder factor log-normal, exp(sigma·N(0, 1)), instead
    bright_fraction: float = 0.0  # share of boulders that are bright clasts
    bright_factor: tuple = (1.0, 1.0)  # their extra albedo factor, uniform in this range
    bright_slope: float = 0.0  # > 0: their share grows by 2^bright_slope per (halving) octave: SFD slope excess
    bright_fraction_max: float = 1.0  # cap on that share
    max_per_cell: int = 3  # cap on candidates per cell (cost)
    boulder_facets: int = 0  # > 0: angular blocks, each ellipsoid cut by this many random planes; 0: smooth domes
    boulder_facet_cut: float = 0.6  # the planes' distances from the centre, uniform in [cut, 1] (ellipsoid radii)
    boulder_texture: float = 0.0  # > 0: relative amplitude of a finer lumpiness octave on every boulder
    tables: dict = field(default=None, repr=False)

    @classmethod
    def for_body(cls, name: str, radius: float, seed: int = 0, **kw) -> "SurfaceDetail":
        """Defaults for a body of bounding ``radius`` (scene units): ``scale = radius / 30``; rubble
        piles (Bennu, Itokawa) get dense boulders and fewer craters, 67P sparse craters and rougher
        relief. ``kw`` overrides any field."""
        from .shapes import RUBBLE_PILES

        if name in RUBBLE_PILES:
            base = dict(
                crater_density=0.8,
                crater_depth=0.3,
                boulder_density=1.2,
                boulder_radius_max=1.5,
                boulder_height=0.45,
                boulder_octaves=4,
                max_per_cell=2,
            )
            if name == "bennu":  # Golish et al. 2021 (Icarus 357, 113724): median normal albedo 0.046, a
                # distribution ~25 % FWHM with a long bright tail, sparse boulders above 0.10 (> 2.2x median)
                base.update(boulder_albedo_sigma=0.11, bright_fraction=0.02, bright_factor=(2.2, 3.0))
        elif name == "67p":
            base = dict(crater_density=0.5, boulder_density=0.5, boulder_radius_max=0.8, noise_amplitude=0.08)
        else:
            base = dict(boulder_density=0.1, boulder_octaves=3, boulder_radius_max=0.4)
        base.update(kw)
        return cls(scale=radius / 30.0, seed=seed, **base)

    def __post_init__(self):
        from scipy.spatial.transform import Rotation

        rng = np.random.default_rng([self.seed, 9157])
        L = self.scale

        def rots(n):
            return Rotation.random(n, random_state=rng).as_matrix() if n else np.zeros((0, 3, 3))

        def salts(n):
            return rng.integers(0, 2**63, size=n, dtype=np.uint64)

        def counts(lam0, slope, k):
            lam = np.minimum(lam0 * 2.0 ** ((slope - 2.0) * k), self.max_per_cell)
            nc = np.ceil(lam).astype(np.int64)
            return np.where(nc > 0, lam / np.maximum(nc, 1), 0.0), nc

        kc = np.arange(self.crater_octaves if self.crater_density > 0 else 0)
        cr_cell = L * self.crater_radius_max / _R_FRAC[1] * 0.5**kc
        cr_p, cr_n = counts(self.crater_density, self.crater_slope, kc)
        kb = np.arange(self.boulder_octaves if self.boulder_density > 0 else 0)
        bo_cell = L * self.boulder_radius_max / 0.45 * 0.5**kb
        bo_p, bo_n = counts(self.boulder_density, self.boulder_slope, kb)
        kn = np.arange(self.noise_octaves)
        no_lam = L * self.noise_wavelength * 0.5**kn
        no_amp = L * self.noise_amplitude * 0.5 ** (self.hurst * kn)
        al_lam = L * np.array([8.0, 2.0, 0.5])
        al_amp = self.albedo_variation * np.array([0.6, 0.3, 0.2])
        self.tables = dict(
            cr_cell=cr_cell,
            cr_p=cr_p,
            cr_rot=rots(len(kc)),
            cr_salt=salts(len(kc)),
            cr_depth=np.full(len(kc), self.crater_depth),
            bo_cell=bo_cell,
            bo_p=bo_p,
            bo_rot=rots(len(kb)),
            bo_salt=salts(len(kb)),
            bo_h=np.full(len(kb), self.boulder_height),
            no_lam=no_lam,
            no_amp=no_amp,
            no_rot=rots(len(kn)),
            no_salt=salts(len(kn)),
            ncand=np.concatenate([cr_n, bo_n]).astype(np.int64),
            al_lam=al_lam,
            al_amp=al_amp,
            al_rot=rots(3),
            al_salt=salts(3),
            al_bo=np.array(
                [
                    *self.boulder_albedo,
                    self.boulder_albedo_sigma,
                    self.bright_fraction,
                    *self.bright_factor,
                    self.bright_slope,
                    self.bright_fraction_max,
                    self.boulder_facets,
                    self.boulder_facet_cut,
                    self.boulder_texture,
                ],
                np.float64,
            ),
        )
        if self.albedo_grain > 0 and self.albedo_grain_octaves > 0:
            # a regolith grain at pixel scale (docs/scenes.md, "Session 21"), drawn from its own stream
            # after the others, so every render without it stays bit for bit
            t, kg = self.tables, np.arange(1, self.albedo_grain_octaves + 1)
            rg = np.random.default_rng([self.seed, 9158])
            t["al_lam"] = np.concatenate([al_lam, L * 0.5 * 0.5**kg])
            t["al_amp"] = np.concatenate([al_amp, np.full(len(kg), self.albedo_grain)])
            t["al_rot"] = np.concatenate([t["al_rot"], Rotation.random(len(kg), random_state=rg).as_matrix()])
            t["al_salt"] = np.concatenate([t["al_salt"], rg.integers(0, 2**63, size=len(kg), dtype=np.uint64)])
        # bounds of h for the ray march: from h at random points of a plane patch, with margin
        # (an occasional higher peak is cut: its rays miss)
        P = np.random.default_rng([self.seed, 77]).uniform(-50 * L, 50 * L, (20000, 3))
        hs = self.height(P)[0]
        self.h_max = float(hs.max() * 1.3 + 1e-3 * L)
        self.h_min = float(hs.min() * 1.3 - 1e-3 * L)

    @property
    def args(self):
        t = self.tables
        return (
            t["cr_cell"],
            t["cr_p"],
            t["cr_rot"],
            t["cr_salt"],
            t["cr_depth"],
            t["bo_cell"],
            t["bo_p"],
            t["bo_rot"],
            t["bo_salt"],
            t["bo_h"],
            t["no_lam"],
            t["no_amp"],
            t["no_rot"],
            t["no_salt"],
            t["ncand"],
        )

    @property
    def albedo_args(self):
        t = self.tables
        return t["al_lam"], t["al_amp"], t["al_rot"], t["al_salt"], t["al_bo"]

    def height(self, X, albedo: bool = False):
        """h (N,), grad h (N, 3) [and albedo factor (N,)] at body-frame points X (N, 3)."""
        X = np.ascontiguousarray(np.asarray(X, np.float64).reshape(-1, 3))
        h, g, a = _height_many(X, *self.args, albedo, *self.albedo_args)
        return (h, g, a) if albedo else (h, g)


@njit(cache=True)
def _height_many(
    X,
    cr_cell,
    cr_p,
    cr_rot,
    cr_salt,
    cr_depth,
    bo_cell,
    bo_p,
    bo_rot,
    bo_salt,
    bo_h,
    no_lam,
    no_amp,
    no_rot,
    no_salt,
    ncand,
    want_albedo,
    al_lam,
    al_amp,
    al_rot,
    al_salt,
    al_bo,
):
    n = X.shape[0]
    h = np.empty(n)
    g = np.empty((n, 3))
    a = np.empty(n)
    for i in range(n):
        h[i], g[i, 0], g[i, 1], g[i, 2], a[i] = _height(
            X[i, 0],
            X[i, 1],
            X[i, 2],
            cr_cell,
            cr_p,
            cr_rot,
            cr_salt,
            cr_depth,
            bo_cell,
            bo_p,
            bo_rot,
            bo_salt,
            bo_h,
            no_lam,
            no_amp,
            no_rot,
            no_salt,
            ncand,
            want_albedo,
            al_lam,
            al_amp,
            al_rot,
            al_salt,
            al_bo,
            0.0,
        )
    return h, g, a


@njit(cache=True)
def _intersect(
    C,
    D,
    s0,
    N,
    h_max,
    h_min,
    n_march,
    n_refine,
    pix_angle,
    cr_cell,
    cr_p,
    cr_rot,
    cr_salt,
    cr_depth,
    bo_cell,
    bo_p,
    bo_rot,
    bo_salt,
    bo_h,
    no_lam,
    no_amp,
    no_rot,
    no_salt,
    ncand,
    al_lam,
    al_amp,
    al_rot,
    al_salt,
    al_bo,
):
    """First crossing of rays ``C + s D`` (D (N, 3) unit) with the displaced surface of the facet hit
    at range ``s0`` with normal ``N``. Returns s (NaN: none), grad h, albedo factor, height at root.

    g(s) = (s0 - s) |D.n| - h(C + s D) is positive above the surface; it is sampled at ``n_march``
    heights from h_max down to h_min (stopping at the first sign change), refined by ``n_refine``
    Illinois (regula falsi) steps and a final secant step. ``pix_angle`` (rad/px) sets the footprint
    used to fade sub-pixel octaves out of the returned gradient.
    """
    n = D.shape[0]
    out_s = np.full(n, np.nan)
    out_g = np.zeros((n, 3))
    out_a = np.ones(n)
    out_hh = np.zeros(n)
    for i in range(n):
        dn = -(D[i, 0] * N[i, 0] + D[i, 1] * N[i, 1] + D[i, 2] * N[i, 2])
        if not (dn > 1e-3) or not (s0[i] > 0):
            continue
        # along-ray parameter for a height above the facet plane: s = s0 - height / dn
        s_a = s0[i] - h_max / dn
        if s_a < 0.0:
            s_a = 0.0
        # g at the top of the relief layer is h_max - h(top) >= 0 by construction of h_max (the rare
        # higher peak is clipped); h(top) ~ 0 is assumed, which only affects the secant's first step
        g_a = (s0[i] - s_a) * dn
        found = False
        s_b = s_a
        g_b = g_a
        ds = (h_max - h_min) / dn / n_march
        for k in range(n_march):
            s_b = s_a + ds
            x = C[0] + s_b * D[i, 0]
            y = C[1] + s_b * D[i, 1]
            z = C[2] + s_b * D[i, 2]
            hv = _height(
                x,
                y,
                z,
                cr_cell,
                cr_p,
                cr_rot,
                cr_salt,
                cr_depth,
                bo_cell,
                bo_p,
                bo_rot,
                bo_salt,
                bo_h,
                no_lam,
                no_amp,
                no_rot,
                no_salt,
                ncand,
                False,
                al_lam,
                al_amp,
                al_rot,
                al_salt,
                al_bo,
                0.0,
            )[0]
            g_b = (s0[i] - s_b) * dn - hv
            if g_b <= 0.0:
                found = True
                break
            s_a = s_b
            g_a = g_b
        if not found:
            continue
        side = 0
        s = s_b
        for k in range(n_refine + 1):
            s = (s_a * g_b - s_b * g_a) / (g_b - g_a)
            x = C[0] + s * D[i, 0]
            y = C[1] + s * D[i, 1]
            z = C[2] + s * D[i, 2]
            last = k == n_refine
            hv, gx, gy, gz, alb = _height(
                x,
                y,
                z,
                cr_cell,
                cr_p,
                cr_rot,
                cr_salt,
                cr_depth,
                bo_cell,
                bo_p,
                bo_rot,
                bo_salt,
                bo_h,
                no_lam,
                no_amp,
                no_rot,
                no_salt,
                ncand,
                last,
                al_lam,
                al_amp,
                al_rot,
                al_salt,
                al_bo,
                s * pix_angle if last else 0.0,
            )
            if last:
                break
            g_m = (s0[i] - s) * dn - hv
            if g_m > 0.0:
                s_a, g_a = s, g_m
                if side == 1:
                    g_b *= 0.5
                side = 1
            else:
                s_b, g_b = s, g_m
                if side == -1:
                    g_a *= 0.5
                side = -1
        out_s[i] = s
        out_g[i, 0], out_g[i, 1], out_g[i, 2] = gx, gy, gz
        out_a[i] = alb
        out_hh[i] = hv
    return out_s, out_g, out_a, out_hh


@njit(cache=True)
def _horizon(
    X,
    N,
    H0,
    S,
    h_max,
    steps,
    cr_cell,
    cr_p,
    cr_rot,
    cr_salt,
    cr_depth,
    bo_cell,
    bo_p,
    bo_rot,
    bo_salt,
    bo_h,
    no_lam,
    no_amp,
    no_rot,
    no_salt,
    ncand,
    al_lam,
    al_amp,
    al_rot,
    al_salt,
    al_bo,
):
    """Self-shadow of the relief: march from surface points X (N, 3) towards the Sun S (3,) at
    distances ``steps`` and report True where the relief rises above the sun ray. ``N`` are the facet
    normals, ``H0`` (N,) the heights of X above them (= h(X) on the surface)."""
    n = X.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        sn = S[0] * N[i, 0] + S[1] * N[i, 1] + S[2] * N[i, 2]
        h0 = H0[i]
        for k in range(steps.shape[0]):
            t = steps[k]
            ray_h = h0 + t * sn
            if ray_h > h_max:
                break
            x = X[i, 0] + t * S[0]
            y = X[i, 1] + t * S[1]
            z = X[i, 2] + t * S[2]
            hv = _height(
                x,
                y,
                z,
                cr_cell,
                cr_p,
                cr_rot,
                cr_salt,
                cr_depth,
                bo_cell,
                bo_p,
                bo_rot,
                bo_salt,
                bo_h,
                no_lam,
                no_amp,
                no_rot,
                no_salt,
                ncand,
                False,
                al_lam,
                al_amp,
                al_rot,
                al_salt,
                al_bo,
                0.0,
            )[0]
            if hv > ray_h:
                out[i] = True
                break
    return out


def intersect(detail: SurfaceDetail, C, D, s0, N, n_march: int = 8, n_refine: int = 3, pix_angle: float = 0.0):
    """Vectorised wrapper of :func:`_intersect` (see there). ``pix_angle`` (rad per pixel) fades
    sub-pixel octaves out of the returned gradient (shading anti-aliasing); ranges are unaffected."""
    return _intersect(
        np.asarray(C, np.float64),
        np.ascontiguousarray(D, np.float64),
        np.ascontiguousarray(s0, np.float64),
        np.ascontiguousarray(N, np.float64),
        detail.h_max,
        detail.h_min,
        n_march,
        n_refine,
        pix_angle,
        *detail.args,
        *detail.albedo_args,
    )


def horizon_shadow(detail: SurfaceDetail, X, N, H0, S, n_steps: int = 6, foot=None):
    """True where the relief around surface points X (N, 3) (heights H0 above facets of normal N)
    blocks the Sun direction S (3,): local self-shadowing, marched out to 2 x ``scale``. The march
    starts at the pixel footprint ``foot`` (scene units, e.g. range / fx), so sub-pixel pits do not
    speckle the image."""
    lo = detail.tables["cr_cell"][-1] * 0.05 if len(detail.tables["cr_cell"]) else detail.scale * 0.01
    if foot is not None:
        lo = max(lo, float(foot))
    steps = np.geomspace(min(lo, detail.scale), 2.0 * detail.scale, n_steps)
    return _horizon(
        np.ascontiguousarray(X, np.float64),
        np.ascontiguousarray(N, np.float64),
        np.ascontiguousarray(H0, np.float64),
        np.asarray(S, np.float64),
        detail.h_max,
        steps,
        *detail.args,
        *detail.albedo_args,
    )


def set_threads(n: int) -> None:
    """Limit numba's thread pool (the renderer parallelises over processes instead)."""
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))


from ..jitcache import fast_cache_loads  # noqa: E402

fast_cache_loads(globals())  # cache hits without numba's registry refresh (didymosnet.jitcache)
