"""How far renders are from real images, as the descriptor nets see them: 32×32 keypoint patches.

Both image sets go through the same front end as training data: SIFT (DoG) keypoints, patches cut
at 16η and oriented (:func:`didymosnet.features.cut.cut_keypoints`). Each patch is described by
:func:`patch_statistics` (18 numbers: brightness and contrast, gradient-magnitude quantiles,
shadow and highlight fractions, skewness and kurtosis, and the radial power spectrum in 6 bands,
all of the zero-mean, unit-variance patch except the first two). The measure is the held-out
accuracy of a logistic-regression **domain classifier** on those statistics (5-fold
cross-validation on balanced classes): 50 % means the patch statistics cannot tell renders from
real images, 100 % that they always can. Per-statistic standardised mean differences say where
the gap is.
"""

from __future__ import annotations

import numpy as np

STAT_NAMES = (
    ["log_mean", "log_contrast", "grad_p50", "grad_p90", "grad_p99", "grad_mean", "dark_frac", "bright_frac", "skew", "kurtosis"]
    + [f"psd_band{k}" for k in range(6)]
    + ["grad_anisotropy", "laplacian_energy"]
)


def patch_statistics(patches: np.ndarray) -> np.ndarray:
    """(N, 32, 32) uint8 → (N, 18) float64 statistics (names: :data:`STAT_NAMES`)."""
    x = np.asarray(patches, np.float64)
    n = len(x)
    mean = x.reshape(n, -1).mean(1)
    std = x.reshape(n, -1).std(1)
    z = (x - mean[:, None, None]) / np.maximum(std, 1e-6)[:, None, None]
    gy, gx = np.gradient(z, axis=(1, 2))
    g = np.hypot(gx, gy).reshape(n, -1)
    q = np.percentile(g, [50, 90, 99], axis=1).T
    zf = z.reshape(n, -1)
    skew = (zf**3).mean(1)
    kurt = (zf**4).mean(1)
    F = np.abs(np.fft.fftshift(np.fft.fft2(z), axes=(1, 2))) ** 2
    S = z.shape[1]
    yy, xx = np.mgrid[:S, :S] - S // 2
    r = np.hypot(yy, xx)
    edges = [1, 2, 3, 5, 8, 11, 16.5]
    psd = np.stack([np.log(F[:, (r >= lo) & (r < hi)].mean(1) + 1e-9) for lo, hi in zip(edges[:-1], edges[1:])], 1)
    jxx, jyy, jxy = (gx**2).mean((1, 2)), (gy**2).mean((1, 2)), (gx * gy).mean((1, 2))
    tr, det = jxx + jyy, jxx * jyy - jxy**2
    aniso = np.sqrt(np.maximum(tr**2 - 4 * det, 0)) / np.maximum(tr, 1e-9)
    lap = np.gradient(gx, axis=2) + np.gradient(gy, axis=1)
    return np.column_stack(
        [
            np.log(mean + 1),
            np.log(std / np.maximum(mean, 1) + 1e-3),
            q,
            g.mean(1),
            (zf < -1.5).mean(1),
            (zf > 1.5).mean(1),
            skew,
            np.log(kurt),
            psd,
            aniso,
            np.log((lap**2).mean((1, 2)) + 1e-6),
        ]
    )


def _fit_logreg(X, y, l2: float = 1e-2):
    from scipy.optimize import minimize

    Xb = np.c_[X, np.ones(len(X))]

    def f(w):
        s = Xb @ w
        loss = np.mean(np.logaddexp(0, s) - y * s) + l2 * np.sum(w[:-1] ** 2)
        p = 1 / (1 + np.exp(-s))
        return loss, Xb.T @ (p - y) / len(y) + 2 * l2 * np.r_[w[:-1], 0]

    return minimize(f, np.zeros(Xb.shape[1]), jac=True, method="L-BFGS-B").x


def domain_gap(real: np.ndarray, rendered: np.ndarray, n_max: int = 4000, folds: int = 5, seed: int = 0) -> dict:
    """Domain-classifier accuracy (percent, held out) and per-statistic standardised differences.

    ``real``, ``rendered``: (N, 32, 32) uint8 patches. Classes are balanced by random subsampling
    to min(N_real, N_rendered, ``n_max``) each."""
    rng = np.random.default_rng(seed)
    n = min(len(real), len(rendered), n_max)
    if n < 2 * folds:
        raise ValueError(f"too few patches for a {folds}-fold estimate: {n}")
    a = patch_statistics(real[rng.choice(len(real), n, replace=False)])
    b = patch_statistics(rendered[rng.choice(len(rendered), n, replace=False)])
    X = np.r_[a, b]
    y = np.r_[np.ones(n), np.zeros(n)]
    perm = rng.permutation(len(X))
    X, y = X[perm], y[perm]
    fold = np.arange(len(X)) % folds
    correct = 0
    for k in range(folds):
        tr, te = fold != k, fold == k
        mu, sd = X[tr].mean(0), X[tr].std(0) + 1e-9
        w = _fit_logreg((X[tr] - mu) / sd, y[tr])
        s = np.c_[(X[te] - mu) / sd, np.ones(te.sum())] @ w
        correct += int(((s > 0) == (y[te] > 0.5)).sum())
    pooled = np.sqrt((a.var(0) + b.var(0)) / 2) + 1e-9
    smd = (b.mean(0) - a.mean(0)) / pooled
    return {
        "accuracy": 100.0 * correct / len(X),
        "n_per_class": int(n),
        "smd_rendered_minus_real": dict(zip(STAT_NAMES, np.round(smd, 3).tolist())),
        "real_mean": dict(zip(STAT_NAMES, np.round(a.mean(0), 4).tolist())),
        "rendered_mean": dict(zip(STAT_NAMES, np.round(b.mean(0), 4).tolist())),
    }


def keypoint_patches(images, n_per_image: int = 400, masks=None) -> np.ndarray:
    """SIFT keypoint patches (16η, oriented, 32×32 uint8) of uint8 images, as the training data cuts them."""
    from ..features.cut import cut_keypoints
    from ..features.detect import detect_sift
    from ..patches.build import patch_inside

    out = []
    for k, img in enumerate(images):
        m = None if masks is None else masks[k]
        kp = detect_sift(img, n_per_image, mask=m)
        kp = kp.select(patch_inside(kp, img.shape))
        if len(kp):
            out.append(cut_keypoints(img, kp))
    return np.concatenate(out) if out else np.zeros((0, 32, 32), np.uint8)


def radial_spectrum(img: np.ndarray, n_bins: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """(frequency cycles/px (n_bins,), mean log10 power) of a zero-mean, unit-variance gray image."""
    z = (img.astype(np.float64) - img.mean()) / (img.std() + 1e-9)
    H, W = z.shape
    win = np.outer(np.hanning(H), np.hanning(W))
    F = np.abs(np.fft.fftshift(np.fft.fft2(z * win))) ** 2
    fy, fx = np.meshgrid(np.fft.fftshift(np.fft.fftfreq(H)), np.fft.fftshift(np.fft.fftfreq(W)), indexing="ij")
    r = np.hypot(fx, fy)
    bins = np.linspace(0, 0.5, n_bins + 1)
    idx = np.digitize(r.ravel(), bins) - 1
    p = np.bincount(idx, F.ravel(), n_bins + 2)[:n_bins] / np.maximum(np.bincount(idx, None, n_bins + 2)[:n_bins], 1)
    return (bins[:-1] + bins[1:]) / 2, np.log10(p + 1e-12)
