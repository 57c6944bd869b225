"""Contact sheets: image thumbnails with their range maps below, one pair of rows per scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .scene import Scene, load_scene


def _thumb(a: np.ndarray, size: int) -> Image.Image:
    im = Image.fromarray(a)
    im.thumbnail((size, size), Image.LANCZOS if a.ndim == 3 or a.dtype == np.uint8 else Image.NEAREST)
    canvas = Image.new("RGB", (size, size))
    canvas.paste(im.convert("RGB"), ((size - im.width) // 2, (size - im.height) // 2))
    return canvas


def _depth_rgb(depth: np.ndarray) -> np.ndarray:
    from matplotlib import colormaps

    d = depth.astype(np.float64)
    ok = np.isfinite(d)
    rgb = np.zeros(d.shape + (3,), np.uint8)
    if ok.any():
        lo, hi = np.percentile(d[ok], [1, 99])
        x = np.clip((d - lo) / max(hi - lo, 1e-12), 0, 1)
        rgb[ok] = (colormaps["viridis"](x[ok])[:, :3] * 255).astype(np.uint8)
    return rgb


def contact_sheet(scenes, out, n_per_scene: int = 4, thumb: int = 256, depth: bool = True, palette: bool = False) -> Path:
    """Write a PNG with up to ``n_per_scene`` images of each scene (paths or Scene objects) and, below
    each, its range map (viridis, near = dark). Returns the output path."""
    scenes = [scenes] if isinstance(scenes, (str, Path, Scene)) else scenes
    scenes = [s if isinstance(s, Scene) else load_scene(s) for s in scenes]
    rows = []
    for sc in scenes:
        ids = sc.image_ids[:: max(1, len(sc.image_ids) // n_per_scene)][:n_per_scene]
        imgs = []
        for i in ids:
            a = sc.load_image(i)
            if a.dtype == np.uint16:
                a = (a >> 8).astype(np.uint8)
            imgs.append(_thumb(a, thumb))
        rows.append((sc.body, imgs))
        if depth and sc.has_depth:
            rows.append((None, [_thumb(_depth_rgb(sc.load_depth(i)), thumb) for i in ids]))
    ncol = max(len(r[1]) for r in rows)
    sheet = Image.new("RGB", (ncol * (thumb + 4) + 4, len(rows) * (thumb + 4) + 4), (40, 40, 40))
    draw = ImageDraw.Draw(sheet)
    for r, (label, ims) in enumerate(rows):
        for c, im in enumerate(ims):
            sheet.paste(im, (4 + c * (thumb + 4), 4 + r * (thumb + 4)))
        if label:
            draw.text((8, 8 + r * (thumb + 4)), label, fill=(255, 200, 0))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if palette:  # 256-colour palette: ~3x smaller files, visually identical for gray + viridis
        sheet = sheet.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    sheet.save(out, optimize=True)
    return out
