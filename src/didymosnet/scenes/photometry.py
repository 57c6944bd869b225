"""Photometry and camera model.

Reflectance, either model (``RenderConf.photometry``):

Hapke (Hapke 1984, Icarus 59, 41; 1993 book; 2002, Icarus 157, 523), per body from published fits
(:mod:`.presets`): ``I/F = π r`` with

    r = w/(4π) · μ0e/(μ0e + μe) · [(1 + B(g)) P(g) + H(μ0e) H(μe) − 1] · S(i, e, g)

B(g) = B0 / (1 + tan(g/2)/h) the shadow-hiding opposition surge, P the double Henyey-Greenstein
phase function (b, c; Hapke 2012 convention, c > 0 backward), H the Hapke (2002) approximation of
Chandrasekhar's H function, and μ0e, μe, S the macroscopic-roughness correction of Hapke (1984)
with mean slope angle θ̄.

Lunar-Lambert (McEwen 1991, Icarus 92, 298-311),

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


def _hg2(cos_g, b, c):
    """Double Henyey-Greenstein phase function of the phase angle g; c > 0: backward lobe dominates."""
    b2 = b * b
    back = (1.0 - b2) / np.power(1.0 - 2.0 * b * cos_g + b2, 1.5)
    fwd = (1.0 - b2) / np.power(1.0 + 2.0 * b * cos_g + b2, 1.5)
    return 0.5 * (1.0 + c) * back + 0.5 * (1.0 - c) * fwd


def _h_function(x, w):
    """Hapke (2002) approximation of Chandrasekhar's H function (error < 1 %)."""
    gam = np.sqrt(1.0 - w)
    r0 = (1.0 - gam) / (1.0 + gam)
    x = np.maximum(x, 1e-9)
    return 1.0 / (1.0 - w * x * (r0 + 0.5 * (1.0 - 2.0 * r0 * x) * np.log((1.0 + x) / x)))


def _roughness(mu0, mu, cos_g, theta_bar):
    """Hapke (1984) macroscopic roughness: (μ0e, μe, S) for incidence/emission cosines and mean slope θ̄ (rad)."""
    tan_t = np.tan(theta_bar)
    chi = 1.0 / np.sqrt(1.0 + np.pi * tan_t**2)
    cot_t = 1.0 / tan_t
    i = np.arccos(np.clip(mu0, 0.0, 1.0))
    e = np.arccos(np.clip(mu, 0.0, 1.0))
    si, se = np.sin(i), np.sin(e)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_psi = np.where(si * se > 1e-9, (cos_g - mu0 * mu) / np.maximum(si * se, 1e-12), 1.0)
    psi = np.arccos(np.clip(cos_psi, -1.0, 1.0))
    f = np.exp(-2.0 * np.tan(np.minimum(psi, np.pi - 1e-6) / 2.0))
    s2 = np.sin(psi / 2.0) ** 2

    def cot(y):
        return np.cos(y) / np.maximum(np.sin(y), 1e-9)

    def E1(y):
        return np.exp(-2.0 / np.pi * cot_t * cot(y))

    def E2(y):
        return np.exp(-1.0 / np.pi * cot_t**2 * cot(y) ** 2)

    def eta(y):
        return chi * (np.cos(y) + np.sin(y) * tan_t * E2(y) / (2.0 - E1(y)))

    E1i, E1e, E2i, E2e = E1(i), E1(e), E2(i), E2(e)
    ie = i <= e  # case i <= e, else e < i
    den_a = 2.0 - E1e - psi / np.pi * E1i
    den_b = 2.0 - E1i - psi / np.pi * E1e
    mu0e = chi * np.where(
        ie,
        mu0 + si * tan_t * (cos_psi * E2e + s2 * E2i) / den_a,
        mu0 + si * tan_t * (E2i - s2 * E2e) / den_b,
    )
    mue = chi * np.where(
        ie,
        mu + se * tan_t * (E2e - s2 * E2i) / den_a,
        mu + se * tan_t * (cos_psi * E2i + s2 * E2e) / den_b,
    )
    eta_i, eta_e = eta(i), eta(e)
    base = mue / eta_e * mu0 / eta_i * chi
    S = np.where(ie, base / (1.0 - f + f * chi * mu0 / eta_i), base / (1.0 - f + f * chi * mu / eta_e))
    return mu0e, mue, S


def hapke(mu0, mu, phase_rad, w, b=0.3, c=0.5, B0=1.0, h=0.05, theta_bar_deg=20.0, albedo=1.0):
    """I/F (= π r) of the Hapke model; arrays broadcast; 0 where mu0 <= 0 or mu <= 0.

    ``w`` single-scattering albedo (times the local ``albedo`` factor, the relief's albedo map),
    ``b, c`` double Henyey-Greenstein, ``B0, h`` opposition surge, ``theta_bar_deg`` mean slope angle.
    """
    mu0 = np.asarray(mu0, np.float64)
    mu = np.asarray(mu, np.float64)
    g = np.asarray(phase_rad, np.float64)
    lit = (mu0 > 0) & (mu > 0)
    m0 = np.where(lit, mu0, 1.0)
    m = np.where(lit, mu, 1.0)
    cos_g = np.cos(g)
    if theta_bar_deg > 1e-3:
        m0e, me, S = _roughness(m0, m, cos_g, np.radians(theta_bar_deg))
    else:
        m0e, me, S = m0, m, 1.0
    ww = np.clip(w * np.asarray(albedo, np.float64), 0.0, 0.999)
    B = B0 / (1.0 + np.tan(g / 2.0) / h) if h > 0 else 0.0
    multiple = _h_function(m0e, ww) * _h_function(me, ww) - 1.0
    r = ww / (4.0 * np.pi) * m0e / (m0e + me) * ((1.0 + B) * _hg2(cos_g, b, c) + multiple) * S
    return np.where(lit, np.pi * np.maximum(r, 0.0), 0.0)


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
    adc_bits: int = 0,
    pixel_aspect: float = 1.0,
    deblur: float = 0.0,
    stray_light: tuple = (0.0, 0.0),
):
    """Turn an H x W radiance (I/F) image into DN (uint8 or uint16) with noise.

    Exposure maps the ``percentile`` of the radiance over ``valid`` pixels to ``target`` x full well,
    times a random factor drawn from ``exposure_jitter``; signal above the full well saturates.
    ``adc_bits`` > 0: the camera's ADC first quantises to that depth, and the output keeps the top
    ``bits`` of it (an 8-bit product of a 12/14-bit camera). ``pixel_aspect`` > 1: the detector's pixels
    are that many times taller than wide (NEAR MSI: 27 × 16 µm), so the blurred radiance is area-averaged
    onto round(H / aspect) rows, exposed there, and the DN resampled back to H rows (bicubic), as a
    square-pixel product of such a camera is. ``deblur`` > 0: the ground product's PSF correction, a
    Wiener deconvolution of the ``psf_sigma`` Gaussian with that noise-to-signal ratio, applied to the
    noisy signal before quantisation, in the detector's grid (NEAR MSI's ``_gbl`` products: Golish's FFT
    correction of the post-contamination blur, in float), which sharpens the image and amplifies its
    noise. ``stray_light`` = (fraction, sigma px): that share of the light is spread by a wide Gaussian
    (scattered light in contaminated optics; NEAR MSI after its December 1998 thruster event; Icarus
    155, 229-243, 2002). Returns (image, exposure electrons per I/F).
    """
    from ..errors import UserError

    if not pixel_aspect >= 1.0:
        raise UserError(f"pixel_aspect must be >= 1 (pixel height / width), got {pixel_aspect}")
    if not (0.0 <= stray_light[0] < 1.0 and (stray_light[0] == 0.0 or stray_light[1] > 0.0)):
        raise UserError(f"stray_light must be (fraction in [0, 1), sigma > 0 px), got {tuple(stray_light)}")
    if not deblur >= 0.0:
        raise UserError(f"deblur (a noise-to-signal ratio) must be >= 0, got {deblur}")
    rad = np.nan_to_num(radiance.astype(np.float64), nan=0.0)
    if psf_sigma > 0:
        rad = cv2.GaussianBlur(rad, (0, 0), psf_sigma, borderType=cv2.BORDER_REFLECT)
    if stray_light[0] > 0:
        f, s = stray_light
        rad = (1.0 - f) * rad + f * cv2.GaussianBlur(rad, (0, 0), s, borderType=cv2.BORDER_REFLECT)
    ref = rad[valid] if valid is not None and valid.any() else rad.ravel()
    ref = ref[ref > 0]
    level = float(np.percentile(ref, percentile)) if ref.size else 1.0
    gain = target * full_well / max(level, 1e-6) * rng.uniform(*exposure_jitter)
    H = rad.shape[0]
    if pixel_aspect > 1.0:
        rad = cv2.resize(rad, (rad.shape[1], max(1, round(H / pixel_aspect))), interpolation=cv2.INTER_AREA)
    electrons = rng.poisson(np.clip(rad * gain, 0, 10 * full_well)).astype(np.float64)
    electrons += rng.normal(0.0, read_noise, electrons.shape)
    if deblur > 0 and psf_sigma > 0:  # on the signal before quantisation (the products are float), in the
        # detector's grid, where the PSF is psf_sigma / aspect tall
        electrons = wiener_gaussian(electrons, (psf_sigma * electrons.shape[0] / H, psf_sigma), deblur)
    dmax = 2**bits - 1
    if adc_bits > 0:
        amax = 2**adc_bits - 1
        adc = np.clip(np.rint(electrons / full_well * amax), 0, amax)
        dn = np.clip(np.floor(adc / 2 ** (adc_bits - bits)), 0, dmax) if adc_bits > bits else adc * (dmax / amax)
        dn = np.rint(dn)
    else:
        dn = np.clip(np.rint(electrons / full_well * dmax), 0, dmax)
    if dn.shape[0] != H:
        dn = np.clip(np.rint(cv2.resize(dn, (dn.shape[1], H), interpolation=cv2.INTER_CUBIC)), 0, dmax)
    return dn.astype(np.uint8 if bits == 8 else np.uint16), gain


def wiener_gaussian(img: np.ndarray, sigma: tuple, nsr: float) -> np.ndarray:
    """Wiener deconvolution of an H x W image blurred by a Gaussian of ``sigma`` = (rows, columns) px,
    noise-to-signal power ratio ``nsr`` (flat), with reflected borders; float64 out, same shape."""
    H, W = img.shape
    sy, sx = sigma
    x = np.pad(np.asarray(img, np.float64), ((0, H), (0, W)), mode="symmetric")  # no wrap-around edges
    fy, fx = np.fft.fftfreq(x.shape[0])[:, None], np.fft.rfftfreq(x.shape[1])[None, :]
    G = np.exp(-2.0 * np.pi**2 * ((sx * fx) ** 2 + (sy * fy) ** 2))
    out = np.fft.irfft2(np.fft.rfft2(x) * G / (G**2 + nsr), s=x.shape)
    return out[:H, :W]
