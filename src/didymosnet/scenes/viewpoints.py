"""Sample camera sequences around a body: GSD spread, perspective change and Sun phase.

Cameras sit in a cone (half-angle ``cone_deg``) of directions around a random axis, so pairwise
perspective changes run from 0 to ~2 x cone (plus roll jitter); altitudes are log-uniform over a factor
``gsd_spread`` (GSD spread), from "whole body in view" down; far cameras look at the body centre, near
ones at the surface below them, shifted toward the Sun at high phase so the view is lit. The Sun
direction of each image is drawn for a phase angle uniform in ``phase_deg``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def look_at(C, target, up) -> tuple[np.ndarray, np.ndarray]:
    """Body->camera (R, t) for a camera at C looking at target; image 'up' roughly along ``up``."""
    z = target - C
    z = z / np.linalg.norm(z)
    x = np.cross(z, -up)  # camera y points down, i.e. along -up
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ C


def _rotate(v, axis, ang):
    """Rodrigues rotation of v about unit axis by ang (rad)."""
    axis = axis / np.linalg.norm(axis)
    return v * np.cos(ang) + np.cross(axis, v) * np.sin(ang) + axis * (axis @ v) * (1 - np.cos(ang))


def _unit(rng, n=None):
    v = rng.normal(size=(3,) if n is None else (n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Phase:
    """One phase of an imaging campaign: share of the views, altitude range (body radii above the
    surface point below the camera) and Sun phase-angle range (degrees)."""

    name: str
    weight: float
    altitude: tuple  # (lo, hi), body radii
    phase_deg: tuple  # (lo, hi), degrees
    site: bool = False  # True: every view of the phase looks at one site (a descent), from a cone about it
    cone_deg: float = 0.0  # > 0: this phase's cone half-angle of camera directions (else the sampler's)
    # (lo, hi) degrees: oblique views. The camera looks at its surface point from this far off the mesh
    # normal there, away from the Sun: incidence = phase - emission from that normal; altitude is then
    # the slant range (else: near-nadir views)
    emission_deg: tuple | None = None
    # RenderConf camera fields for this phase's views only (e.g. {"deblur": 0.003}: a ground product's PSF
    # correction that one mission phase's frames had), kept as sorted (name, value) pairs so that the
    # phase stays hashable; None: the preset's camera
    camera: tuple | None = None

    def __post_init__(self):
        from ..errors import UserError

        if self.camera is not None:  # a mapping or (name, value) pairs (scene.json) -> sorted hashable pairs
            items = self.camera.items() if hasattr(self.camera, "items") else self.camera
            pairs = tuple(sorted((str(k), tuple(v) if isinstance(v, list) else v) for k, v in items))
            object.__setattr__(self, "camera", pairs or None)
        e = self.emission_deg
        if e is not None and not (len(e) == 2 and 0.0 <= e[0] <= e[1] < 90.0):
            raise UserError(f"Phase {self.name!r}: emission_deg must be (lo, hi) with 0 <= lo <= hi < 90, got {e}")


@dataclass
class View:
    R: np.ndarray
    t: np.ndarray
    sun: np.ndarray  # unit, body frame, towards the Sun
    info: dict


def sample_views(
    shape,
    n: int,
    rng,
    fov_deg: float = 20.0,
    cone_deg: float = 35.0,
    gsd_spread: float = 4.0,
    phase_deg=(0.0, 120.0),
    roll_deg: float = 25.0,
    intersector=None,
    campaign: tuple = (),
    min_altitude: float = 0.0,
) -> list[View]:
    """``n`` views of ``shape`` (a ShapeModel); ``fov_deg`` is the narrower field of view.

    ``campaign``: :class:`Phase` tuples (or dicts of their fields); empty = the altitude spread
    ``gsd_spread`` and ``phase_deg`` for every view. ``min_altitude`` (scene units): a campaign's
    lowest camera height above the mesh (the relief's top, so a camera never sits inside a boulder)."""
    from ..errors import optional_import

    RayMeshIntersector = optional_import("trimesh.ray.ray_pyembree", "render").RayMeshIntersector

    isect = intersector or RayMeshIntersector(shape.trimesh)
    Rb = shape.radius
    v0 = _unit(rng)
    w_seq = _unit(rng)
    w_seq -= v0 * (v0 @ w_seq)
    up_seq = np.cross(v0, w_seq)

    def surface_hit(direction):
        """(point, outward face normal) where the ray from far out along ``direction`` meets the mesh."""
        o = direction * 3.0 * Rb
        tri = isect.intersects_first(o[None], -direction[None])[0]
        if tri < 0:
            return direction * 0.5 * Rb, direction
        f = shape.faces[tri]
        n_f = shape.face_normals[tri]
        p0 = shape.vertices[f[0]]
        s = ((p0 - o) @ n_f) / (-direction @ n_f)
        return o - s * direction, (n_f if n_f @ direction > 0 else -n_f)

    def surface_point(direction):
        return surface_hit(direction)[0]

    r_far = Rb / np.sin(np.radians(fov_deg) / 2.0) * 1.05
    views = []
    cos_c = np.cos(np.radians(cone_deg))
    phases = [p if isinstance(p, Phase) else Phase(**p) for p in campaign]
    if phases:
        wts = np.array([p.weight for p in phases], float)
        wts = wts / wts.sum()
    site = surface_point(v0)  # the descent site of a campaign: below the cone's axis
    for i in range(n):
        ph = phases[int(rng.choice(len(phases), p=wts))] if phases else None
        ct = rng.uniform(np.cos(np.radians(ph.cone_deg)) if ph is not None and ph.cone_deg > 0 else cos_c, 1.0)
        phi = rng.uniform(0, 2 * np.pi)
        a = _unit(rng)
        a -= v0 * (v0 @ a)
        a /= np.linalg.norm(a)
        b = np.cross(v0, a)
        v = ct * v0 + np.sqrt(1 - ct * ct) * (np.cos(phi) * a + np.sin(phi) * b)
        P, nv = (site, None) if ph is not None and ph.site else surface_hit(v)  # nv: outward mesh normal at P
        a_far = r_far - np.linalg.norm(P)
        if ph is not None:
            lo, hi = ph.altitude
            alt = max(Rb * lo * (hi / lo) ** rng.uniform(0.0, 1.0), min_altitude)
            u = float(np.clip(np.log(a_far / alt) / np.log(gsd_spread), 0.0, 1.0)) if alt < a_far else 0.0
            alpha = np.radians(rng.uniform(*ph.phase_deg))
        else:
            u = rng.uniform(0.0, 1.0)  # 0: far (whole body), 1: near (a_far / gsd_spread)
            alt = a_far * gsd_spread ** (-u)
            alpha = np.radians(rng.uniform(*phase_deg))
        C = P + v * alt
        k = np.cross(v, w_seq) + 0.2 * _unit(rng)
        sun = _rotate(v, k, alpha)
        if ph is not None and ph.emission_deg is not None and not ph.site:
            # oblique: camera and Sun on either side of the mesh normal nv at P, in a plane through it
            # (the Sun's plane, orthogonal to k, tilted onto nv): emission e, incidence alpha - e, their
            # angle alpha; slant range alt
            s_perp = np.cross(k, nv)
            s_perp /= np.linalg.norm(s_perp)
            e_ang = np.radians(rng.uniform(*ph.emission_deg))
            C = P + (np.cos(e_ang) * nv - np.sin(e_ang) * s_perp) * alt
            sun = np.cos(alpha - e_ang) * nv + np.sin(alpha - e_ang) * s_perp
            T = P
        elif ph is not None and ph.site:
            # a descent looks at its site, lit at incidence <= 60 deg (TAG-like local morning / afternoon)
            for _ in range(50):
                if sun @ v0 >= np.cos(np.radians(60.0)):
                    break
                k = np.cross(v, w_seq) + 0.2 * _unit(rng)
                sun = _rotate(v, k if rng.uniform() < 0.5 else -k, alpha)
            T = site
        else:
            # near views look at the surface below, tilted toward the Sun by up to alpha/2 (a
            # campaign's low views by less: the tilt of a camera at altitude << radius is small)
            tilt = 0.5 * alpha * u * 0.6 * (min(1.0, alt / Rb) if ph is not None else 1.0)
            P_look = surface_point(_rotate(v, k, tilt))
            T = u * P_look
        up = _rotate(up_seq, v, np.radians(rng.uniform(-roll_deg, roll_deg)))
        R, t = look_at(C, T, up)
        e = (C - T) / np.linalg.norm(C - T)
        views.append(
            View(
                R,
                t,
                sun / np.linalg.norm(sun),
                dict(altitude=float(alt), phase_deg=float(np.degrees(np.arccos(np.clip(e @ sun, -1, 1)))), near=float(u))
                | ({"campaign_phase": ph.name} if ph is not None else {}),
            )
        )
    return views
