"""A tiny analytic scene for tests and examples: a textured unit sphere.

Ranges are exact (ray–sphere intersection), so ground-truth correspondences can be
checked to floating-point precision. The albedo is a sum of 3-D Gaussian blobs on the
surface (crater-like spots at several sizes) under Lambertian light plus ambient. Written
with :class:`didymosnet.scenes.writer.SceneWriter` in the standard scene layout.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _look_at(C: np.ndarray, roll: float) -> tuple[np.ndarray, np.ndarray]:
    """Body→camera (R, t) for a camera at C looking at the origin, rolled by ``roll`` rad."""
    z = -C / np.linalg.norm(C)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: camera axes in the body frame
    c, s = np.cos(roll), np.sin(roll)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ R
    return R, -R @ C


def sphere_albedo(X: np.ndarray, seed: int = 0, n_blobs: int = 500) -> np.ndarray:
    """Albedo in [0, 1] at unit-sphere points X (N, 3)."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(n_blobs, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    w = np.exp(rng.uniform(np.log(0.015), np.log(0.12), n_blobs))
    amp = rng.uniform(-0.5, 0.5, n_blobs)
    out = np.full(len(X), 0.5)
    for k0 in range(0, n_blobs, 64):
        sl = slice(k0, k0 + 64)
        d2 = np.sum((X[:, None, :] - c[None, sl, :]) ** 2, axis=2)
        out += np.sum(amp[sl] * np.exp(-d2 / (2 * w[sl] ** 2)), axis=1)
    return np.clip(out, 0.02, 1.0)


def render_sphere_view(cam, R, t, sun, seed: int = 0, ambient: float = 0.15):
    """(image uint8, range float32 with NaN off the sphere, mask bool) for one view."""
    from ..scenes.geometry import backproject, pixel_grid, pixel_rays

    uv = pixel_grid(cam.width, cam.height)
    C = -R.T @ t
    d = pixel_rays(cam, uv) @ R  # body-frame unit rays
    b = d @ C
    disc = b * b - (C @ C - 1.0)
    hit = disc > 0
    rng = np.where(hit, -b - np.sqrt(np.maximum(disc, 0)), np.nan)
    hit &= rng > 0
    rng[~hit] = np.nan
    img = np.zeros(len(uv))
    X = backproject(cam, R, t, uv[hit], rng[hit])
    n = X / np.linalg.norm(X, axis=1, keepdims=True)
    shade = ambient + (1 - ambient) * np.clip(n @ sun, 0, None)
    img[hit] = sphere_albedo(n, seed) * shade
    H, W = cam.height, cam.width
    image = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8).reshape(H, W)
    return image, rng.astype(np.float32).reshape(H, W), hit.reshape(H, W)


def write_sphere_scene(
    out,
    n_images: int = 6,
    size: int = 192,
    seed: int = 0,
    spread_deg: float = 25.0,
    distance=(3.2, 4.2),
    with_depth: bool = True,
    roll_deg: float = 20.0,
) -> Path:
    """Write a sphere scene folder with ``n_images`` views of ``size``² pixels.

    Cameras look at the centre from directions within ``spread_deg`` of +x, at distances
    drawn from ``distance`` (sphere radii), rolled by up to ±``roll_deg``; the Sun sits
    near the mean viewing direction. Returns the folder.
    """
    from ..scenes.scene import Camera
    from ..scenes.writer import SceneWriter

    rng = np.random.default_rng(seed)
    f = size * 1.1
    cam = Camera(size, size, f, f, size / 2, size / 2)
    w = SceneWriter(out, body="sphere", unit="radius", meta={"synthetic": True, "seed": seed})
    sun = np.array([1.0, 0.3, 0.4])
    sun /= np.linalg.norm(sun)
    base = np.array([1.0, 0.0, 0.0])
    for i in range(n_images):
        ang = np.radians(spread_deg) * np.sqrt(rng.random())
        az = rng.uniform(0, 2 * np.pi)
        dirn = np.array([np.cos(ang), np.sin(ang) * np.cos(az), np.sin(ang) * np.sin(az)])
        dirn = dirn if base @ dirn > 0 else -dirn
        C = dirn * rng.uniform(*distance)
        R, t = _look_at(C, np.radians(rng.uniform(-roll_deg, roll_deg)))
        image, depth, mask = render_sphere_view(cam, R, t, sun, seed)
        w.add_image(
            i + 1,
            f"{i:06d}.png",
            cam,
            R,
            t,
            image=image,
            depth=depth if with_depth else None,
            mask=mask if with_depth else None,
            sun=sun,
        )
    w.close(ext=".txt")  # text model: small, and readable when debugging
    return Path(out)
