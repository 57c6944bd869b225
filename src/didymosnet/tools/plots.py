"""Figures: matches side by side, tracks over frames (matplotlib, Agg backend)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError

GOOD, BAD, NEUTRAL = "#2ecc40", "#ff4136", "#ffdc00"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_matches(ax, img0, img1, kp0, kp1, matches, correct=None, title="", max_lines=400, gap=10, wrong_as_dots=False):
    """Two images side by side on ``ax`` with match lines.

    ``correct``: (M,) bool → green (True) / red (False); None → all yellow; ``wrong_as_dots``: wrong
    matches as red keypoint dots only, every correct one as a line (for mostly-wrong sets). Keypoints in
    OpenCV pixels (top-left pixel centre (0, 0)); imshow's default extent puts pixel centres
    at integers, so no shift is needed.
    """
    h = max(img0.shape[0], img1.shape[0])
    w0 = img0.shape[1]
    canvas = np.zeros((h, w0 + gap + img1.shape[1]), np.uint8)
    canvas[: img0.shape[0], :w0] = img0
    canvas[: img1.shape[0], w0 + gap :] = img1
    ax.imshow(canvas, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    ax.set_axis_off()
    m = np.asarray(matches).reshape(-1, 2)
    if len(m) and wrong_as_dots and correct is not None:
        ok = np.asarray(correct, bool)
        for a, b in zip(np.asarray(kp0)[m[ok, 0]], np.asarray(kp1)[m[ok, 1]]):
            ax.plot([a[0], b[0] + w0 + gap], [a[1], b[1]], "-", color=GOOD, lw=0.7)
        bad = m[~ok]
        ax.scatter(np.asarray(kp0)[bad[:, 0], 0], np.asarray(kp0)[bad[:, 0], 1], s=2, c=BAD)
        ax.scatter(np.asarray(kp1)[bad[:, 1], 0] + w0 + gap, np.asarray(kp1)[bad[:, 1], 1], s=2, c=BAD)
    elif len(m):
        rng = np.random.default_rng(0)
        sel = np.arange(len(m)) if len(m) <= max_lines else np.sort(rng.choice(len(m), max_lines, replace=False))
        # draw wrong matches last so they are visible
        col = np.array([NEUTRAL] * len(m), object) if correct is None else np.where(correct, GOOD, BAD)
        order = sel if correct is None else sel[np.argsort(np.asarray(correct)[sel], kind="stable")[::-1]]
        p0, p1 = np.asarray(kp0)[m[order, 0]], np.asarray(kp1)[m[order, 1]]
        for a, b, c in zip(p0, p1, col[order]):
            ax.plot([a[0], b[0] + w0 + gap], [a[1], b[1]], "-", color=c, lw=0.6, alpha=0.8)
        ax.scatter(p0[:, 0], p0[:, 1], s=2, c=list(col[order]))
        ax.scatter(p1[:, 0] + w0 + gap, p1[:, 1], s=2, c=list(col[order]))
    ax.set_xlim(-0.5, canvas.shape[1] - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    if title:
        ax.set_title(title, fontsize=9)


def plot_matches(path, img0, img1, kp0, kp1, matches, correct=None, title="", legend="inlier / outlier (RANSAC)"):
    """One side-by-side match figure → ``path`` (PNG)."""
    plt = _plt()
    h = max(img0.shape[0], img1.shape[0])
    w = img0.shape[1] + img1.shape[1]
    fig, ax = plt.subplots(figsize=(10, 10 * h / w + 0.6), dpi=110)
    draw_matches(ax, img0, img1, kp0, kp1, matches, correct, title)
    if correct is not None:
        ax.text(0.0, -0.01, f"green/red: {legend}", transform=ax.transAxes, fontsize=8, va="top")
    _save(plt, fig, path)


def _save(plt, fig, path, suptitle: str = "", colors: int | None = None) -> None:
    """Optional figure title, tight layout, write ``path`` (folders created; ``colors``: a
    palette PNG of that many colours), close."""
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
        h = fig.get_size_inches()[1]
        fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / h))  # room for the title above the first panel
    else:
        fig.tight_layout()
    from ..outputs import atomic_output

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    try:
        with atomic_output(path, overwrite=True) as tmp:
            fig.savefig(tmp, format=fmt)
            if colors and fmt == "png":
                from PIL import Image

                with Image.open(tmp) as im:
                    q = im.convert("RGB").quantize(colors=colors)
                q.save(tmp, format="PNG", optimize=True)
    except ValueError as e:  # matplotlib: unknown format
        raise UserError(f"cannot write plot {path}: {str(e).splitlines()[0]}") from None
    finally:
        plt.close(fig)


@dataclass
class MatchPanel:
    """One panel of :func:`plot_match_grid`: two uint8 images, keypoints (N, 2) OpenCV pixels,
    matches (M, 2) index pairs, ``correct`` (M,) bool (None: all yellow), a title."""

    img0: np.ndarray
    img1: np.ndarray
    kp0: np.ndarray
    kp1: np.ndarray
    matches: np.ndarray
    correct: np.ndarray | None = None
    title: str = ""


def plot_match_grid(
    path,
    panels: list[MatchPanel],
    suptitle="",
    colors: int | None = None,
    width: float = 10.0,
    dpi: int = 100,
    wrong_as_dots: bool = False,
):
    """Several match panels stacked → ``path`` (PNG), ``width`` inches at ``dpi``; ``colors``: re-save
    with an adaptive palette of that many colours (gray images and a few line colours lose nothing
    visible); ``wrong_as_dots``: see :func:`draw_matches`."""
    plt = _plt()
    img0, img1 = panels[0].img0, panels[0].img1
    aspect = max(img0.shape[0], img1.shape[0]) / (img0.shape[1] + img1.shape[1])
    fig, axes = plt.subplots(len(panels), 1, figsize=(width, len(panels) * (width * aspect + 0.4) + 0.5), dpi=dpi, squeeze=False)
    for ax, p in zip(axes[:, 0], panels):
        draw_matches(ax, p.img0, p.img1, p.kp0, p.kp1, p.matches, p.correct, p.title, wrong_as_dots=wrong_as_dots)
    _save(plt, fig, path, suptitle, colors)


def plot_tracks(path, tracks, frames, n_panels=4, min_length=5, tail=8, mask=None, title="", max_tracks=250):
    """Tracks drawn over ``n_panels`` frames spread over the sequence, plus a track-length histogram.

    Each panel shows, for tracks alive in that frame and at least ``min_length`` long, the
    trail of their last ``tail`` positions (colour = track id) ending at a dot; at most
    ``max_tracks`` per panel (a fixed random subset) so the trails stay readable. The mask
    outline (excluded region) is drawn in cyan.
    """
    plt = _plt()
    nf = len(frames)
    idx = np.unique(np.linspace(min(nf - 1, tail), nf - 1, n_panels).round().astype(int))
    lens = tracks.lengths()
    tid_all, fr_all, xy_all = tracks.observations(min_length)
    cmap = plt.get_cmap("hsv")
    rng = np.random.default_rng(0)
    fig, axes = plt.subplots(
        1, len(idx) + 1, figsize=(4.2 * (len(idx) + 1), 4.6), dpi=100, gridspec_kw={"width_ratios": [1] * len(idx) + [0.9]}
    )
    for ax, f in zip(axes[:-1], idx):
        ax.imshow(frames[f], cmap="gray", vmin=0, vmax=255, interpolation="nearest")
        if mask is not None:
            ax.contour(mask == 0, levels=[0.5], colors="cyan", linewidths=0.6)
        alive = np.unique(tracks.track_ids[f][lens[tracks.track_ids[f]] >= min_length])
        shown = alive if len(alive) <= max_tracks else rng.choice(alive, max_tracks, replace=False)
        sel = (fr_all <= f) & (fr_all > f - tail) & np.isin(tid_all, shown)
        t, xy = tid_all[sel], xy_all[sel]
        if len(t):
            starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]])
            ends = np.r_[starts[1:], len(t)]
            for s, e in zip(starts, ends):
                c = cmap((t[s] * 0.618) % 1.0)
                ax.plot(xy[s:e, 0], xy[s:e, 1], "-", color=c, lw=0.8)
                ax.plot(xy[e - 1, 0], xy[e - 1, 1], ".", color=c, ms=2)
        ax.set_title(
            f"{tracks.frame_names[f]}: {len(alive)} tracks ≥ {min_length} frames"
            + (f" ({len(shown)} drawn)" if len(shown) < len(alive) else ""),
            fontsize=9,
        )
        ax.set_axis_off()
    ax = axes[-1]
    long = lens[lens >= 2]
    if len(long):
        ax.hist(long, bins=np.arange(2, long.max() + 2) - 0.5, color="#4477aa")
    ax.set_xlabel("track length (frames)")
    ax.set_ylabel("tracks")
    ax.set_yscale("log")
    ax.set_title(
        f"{len(long)} tracks ≥ 2 frames: mean {long.mean() if len(long) else 0:.1f}, max {long.max() if len(long) else 0}",
        fontsize=9,
    )
    _save(plt, fig, path, title)


def plot_stereo(path, shown) -> Path:
    """Figures 3–4 of the paper: one :class:`didymosnet.eval.stereo.ShownPair`, a row per feature,
    every correct match (by ground truth) a green line, the keypoints of wrong ones red dots → ``path``
    (palette PNG)."""
    from ..scenes.views import SceneData

    sd = SceneData(shown.scene_dir)
    ia, ib = (sd.scene.load_image(i) for i in shown.ids)
    panels = [
        MatchPanel(
            ia,
            ib,
            r.kp_a,
            r.kp_b,
            r.matches,
            r.correct,
            f"{r.feature}: {int(np.sum(r.correct))} correct / {len(r.matches)} matches, pose err {r.pose_error:.1f}°",
        )
        for r in shown.rows
    ]
    plot_match_grid(
        path,
        panels,
        f"{shown.scene}: {shown.names[0]} ↔ {shown.names[1]}; green = correct, red dots = wrong matches",
        colors=64,
        width=6.4,
        dpi=80,
        wrong_as_dots=True,
    )
    return Path(path)
