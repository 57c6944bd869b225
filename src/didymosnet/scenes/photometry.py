"""Photometry and camera model.

Reflectance: lunar-Lambert (McEwen 1991, Icarus 92, 298-311),

    I/F = A * [ 2 L(a) mu0 / (mu0 + mu) + (1 - L(a)) mu0 ]

with mu0 = cos(incidence), mu = cos(emission), phase angle a, and the phase function L(a) = exp(-a / 60 deg)
used for small bodies by Gaskell et al. (2008, MAPS 43, 1049) in stereophotoclinometry.
Camera: exposure so that a high percentile of the lit signal reaches a fraction of full well, a
Gaussian PSF, Poisson shot noise, Gaussian read noise, quantisation to 8 or 16 bits.
"""

from __future__ import annotations

import cv2
import numpy as np


def lunar_lambert(mu0, mu, phase_rad, albedo):
    """I/F of the lunar-Lambert model; arrays broadcast; 0 where mu0 <= 0."""
    L = np.exp(-np.degrees(phase_rad) / 60.0)
    mu0 = np.maximum(mu0, 0.0)
    mu = np.maximum(mu, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ll = np.where(mu0 + mu > 0, 2.0 * L * mu0 / (mu0 + mu), 0.0)
    return albedo * (ll + (1.0 - L) * mu0)


def expose(
    radiance,
    rng,
    bits: int = 8,
    full_well: float = 20000.0,
    read_noise: float = 20.0,
    psf_sigma: float = 0.6,
    target: float = 0.8,
    percentile: float = 99.5,
    exposure_jitter=(0.8, 1.1),
    valid=None,
):
    """Turn an H x W radiance (I/F) image into DN (uint8 or uint16) with noise.

    Exposure maps the ``percentile`` of the radiance over ``valid`` pixels to ``target`` x full well,
    times a random factor drawn from ``exposure_jitter``. Returns (image, exposure electrons per I/F).
    """
    rad = np.nan_to_num(radiance.astype(np.float64), nan=0.0)
    if psf_sigma > 0:
        rad = cv2.GaussianBlur(rad, (0, 0), psf_sigma, borderType=cv2.BORDER_REFLECT)
    ref = rad[valid] if valid is not None and valid.any() else rad.ravel()
    ref = ref[ref > 0]
    level = float(np.percentile(ref, percentile)) if ref.size else 1.0
    gain = target * full_well / max(level, 1e-6) * rng.uniform(*exposure_jitter)
    electrons = rng.poisson(np.clip(rad * gain, 0, 10 * full_well)).astype(np.float64)
    electrons += rng.normal(0.0, read_noise, electrons.shape)
    dmax = 2**bits - 1
    dn = np.clip(np.rint(electrons / full_well * dmax), 0, dmax)
    return dn.astype(np.uint8 if bits == 8 else np.uint16), gain
