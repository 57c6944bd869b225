"""Realism of the renders against the bundled real frames: a domain classifier on keypoint patches.

    python benchmarks/realism.py [--images 16] [--size 384] [--seed 0] [--presets legacy,auto]
                                 [--scenes BODY=DIR ...] [--geometry preset|matched]
                                 [--out benchmarks/results/realism.json] [--figure docs/figures/realism.png]

Real: Bennu = the 42 OSIRIS-REx SamCam TAG frames (arm masked; ``didymosnet data tag_gif``), Eros =
the 2 NEAR MSI frames. Rendered: ``--images`` images of each body rendered now with each render preset of
``--presets`` (``legacy`` = the standard datasets' renderer, ``auto`` = the body's preset; seed
``--seed``), or existing scene folders (``--scenes bennu=DIR``, instead of the first preset).
``--geometry matched`` renders every preset at the real frames' documented GSD and phase angle
(``REAL_GEOMETRY``) instead of its own campaign, so that the measure compares renderers, not campaigns.
Measure (:mod:`didymosnet.eval.realism`): held-out accuracy of a logistic-regression domain
classifier on 18 statistics of the 32×32 SIFT patches (50 % = indistinguishable), and which
statistics differ most. The figure puts real and rendered frames, patches and radial power
spectra side by side.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def real_images(body: str):
    from didymosnet.data import near_msi_frames, tag_sequence
    from didymosnet.features.io import read_gray
    from didymosnet.features.masks import tag_mask

    if body == "bennu":
        fr = tag_sequence()
        return fr, [tag_mask(f.shape) for f in fr], "OSIRIS-REx SamCam TAG (42 frames)"
    if body == "eros":
        fr = [msi_square_pixels(read_gray(p), p.with_suffix(".lbl")) for p in near_msi_frames()]
        return fr, None, "NEAR MSI (2 frames, square pixels)"
    raise SystemExit(f"no bundled real frames of {body}")


def msi_square_pixels(img: np.ndarray, label: Path) -> np.ndarray:
    """A raw NEAR MSI frame resampled to square pixels. MSI's CCD has 537 × 244 pixels of 27 × 16 µm
    (Hawkins et al. 1997), so the label's VERTICAL_PIXEL_SCALE is 1.69× its HORIZONTAL one; a 244-line
    frame (``_iof``) is stretched to ``244 · V / H`` lines, as the ``_gbl`` product already is (412)."""
    import re

    import cv2

    txt = label.read_text(errors="replace")
    h_km, v_km = (float(re.search(rf"{k}_PIXEL_SCALE\s*=\s*([0-9.]+)", txt).group(1)) for k in ("HORIZONTAL", "VERTICAL"))
    if img.shape[0] != 244 or v_km <= h_km * 1.05:
        return img
    return cv2.resize(img, (img.shape[1], round(244 * v_km / h_km)), interpolation=cv2.INTER_CUBIC)


# The bundled real frames' imaging geometry (their sources): ground sample distance per pixel of the
# frame as read (m), Sun phase angle (deg), and whether the frames look at one site from a descent.
#   Bennu: the 42 SamCam frames of the Matchpoint rehearsal, 128 m down to 44 m above Nightingale
#     (asteroidmission.org caption; src/didymosnet/data/orex_tag_sequence/SOURCES.md), SamCam's
#     20.8 deg field over the 400 px frames: 4.0-11.8 cm/px; phase not published with them: the
#     preset's descent range 25-70 deg (assumed).
#   Eros: the 2 NEAR MSI frames' labels (src/didymosnet/data/near_msi_eros/SOURCES.md), at the frame
#     centre: 34.6 and 3.47 m/px in square pixels (the labels' vertical scales, 58.4 and 5.86 m, are of
#     MSI's 1.69x taller CCD pixels: msi_square_pixels), phase 96.5 and 98.9 deg, emission 35.7 and
#     45.3 deg, incidence 68.7 and 53.8 deg. The sampler puts the Sun in the plane of the normal and the
#     view (incidence = phase - emission: 60.8 and 53.6 deg); emission +-5 deg, GSD +-8 % around the
#     labels' values (the range across MSI's 2.93 deg field of an oblique view; assumed).
#     (Session 12 read the 1.69x ratio of the two pixel scales as a spread across the field and assumed
#     emission 50-75 deg; it is the pixels' aspect.)
REAL_GEOMETRY = {
    "bennu": [dict(gsd_m=(0.040, 0.118), phase_deg=(25.0, 70.0), site=True, cone_deg=25.0)],
    "eros": [
        dict(gsd_m=(31.8, 37.4), phase_deg=(94.5, 98.5), emission_deg=(30.7, 40.7)),
        dict(gsd_m=(3.19, 3.75), phase_deg=(96.9, 100.9), emission_deg=(40.3, 50.3)),
    ],
}


def matched_campaign(body: str, size: int, fov_deg: float = 20.0) -> tuple:
    """Campaign phases whose renders have the real frames' GSD and phase (``REAL_GEOMETRY``): altitude in
    body radii = GSD · size / (2 tan(fov / 2)) / radius (the range along the optical axis: the altitude of
    a nadir view, the slant range of an oblique one)."""
    import math

    from didymosnet.scenes.shapes import load_shape
    from didymosnet.scenes.viewpoints import Phase

    if body not in REAL_GEOMETRY:
        raise SystemExit(f"realism: no documented real-frame geometry for {body}")
    radius_m = load_shape(body).radius * 1000.0  # shape models are in km
    per_m = size / (2.0 * math.tan(math.radians(fov_deg) / 2.0)) / radius_m
    geo = REAL_GEOMETRY[body]
    return tuple(
        Phase(
            f"real {i}",
            1.0 / len(geo),
            (g["gsd_m"][0] * per_m, g["gsd_m"][1] * per_m),
            g["phase_deg"],
            g.get("site", False),
            g.get("cone_deg", 0.0),
            g.get("emission_deg"),
            g.get("camera"),
        )
        for i, g in enumerate(geo)
    )


def rendered_images(
    body: str, scene_dir, n: int, size: int, seed: int, work: Path, preset: str = "legacy", campaign: tuple | None = None
):
    """``n`` renders of ``body`` with ``preset`` (or an existing scene); ``campaign`` replaces the preset's."""
    from didymosnet.features.io import to_uint8
    from didymosnet.scenes import load_scene
    from didymosnet.scenes.presets import preset_conf
    from didymosnet.scenes.render import render_scene

    if scene_dir is None:
        scene_dir = work / f"{body}_{preset}"
        conf = preset_conf(preset, body, size=size, campaign=campaign)
        render_scene(body, scene_dir, n, seed=seed, conf=conf, progress=False)
    sc = load_scene(scene_dir)
    ids = list(sc.image_ids)[:n]
    return [to_uint8(sc.load_image(i)) for i in ids], [sc.load_mask(i).astype(np.uint8) * 255 for i in ids], str(scene_dir)


def figure(data: dict, out: Path) -> None:
    """Per body: two real frames, one render per preset, and the radial power spectra of all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from didymosnet.eval.realism import radial_spectrum

    bodies = list(data)
    presets = list(data[bodies[0]]["rend"])
    ncol = 3 + len(presets)
    fig, axes = plt.subplots(len(bodies), ncol, figsize=(3 * ncol, 3.2 * len(bodies)), squeeze=False)
    colours = ["tab:red", "tab:blue", "tab:green", "tab:orange"]
    for r, b in enumerate(bodies):
        d = data[b]
        panels = [(d["real"][0], f"{b}: real"), (d["real"][-1], f"{b}: real")]
        panels += [(d["rend"][p][len(d["rend"][p]) // 2], f"{b}: {p} ({d['accuracy'][p]:.1f} %)") for p in presets]
        for c, (img, title) in enumerate(panels):
            ax = axes[r, c]
            ax.imshow(img, cmap="gray", vmin=0, vmax=255)
            ax.set_title(title, fontsize=9)
            ax.axis("off")
        ax = axes[r, ncol - 1]
        series = [(d["real"], "real", "k")] + [(d["rend"][p], p, colours[i % 4]) for i, p in enumerate(presets)]
        for imgs, lab, col in series:
            curves = [radial_spectrum(i) for i in imgs[:12]]
            f = curves[0][0]
            ax.plot(f, np.mean([c[1] for c in curves], 0), color=col, label=lab)
        ax.set_xlabel("cycles / px")
        ax.set_ylabel("log10 power (unit-variance image)")
        ax.set_title(f"{b}: radial power; domain classifier, % (50 = same)", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    # patches, real above rendered
    fig, axes = plt.subplots(1, len(bodies), figsize=(6 * len(bodies), 6.4), squeeze=False)
    for c, b in enumerate(bodies):
        d = data[b]
        rng = np.random.default_rng(0)
        pr = d["real_patches"][rng.choice(len(d["real_patches"]), 32, replace=False)]
        last = presets[-1]
        pe = d["rend_patches"][last][rng.choice(len(d["rend_patches"][last]), 32, replace=False)]
        grid = np.vstack(
            [np.hstack(list(pr[i * 8 : (i + 1) * 8])) for i in range(4)]
            + [np.full((4, 256), 255, np.uint8)]
            + [np.hstack(list(pe[i * 8 : (i + 1) * 8])) for i in range(4)]
        )
        axes[0, c].imshow(grid, cmap="gray", vmin=0, vmax=255)
        axes[0, c].set_title(f"{b}: real patches (top 4 rows), rendered with {last} (bottom 4)", fontsize=9)
        axes[0, c].axis("off")
    fig.tight_layout()
    fig.savefig(out.with_name(out.stem + "_patches.png"), dpi=80)
    plt.close(fig)


def main(argv=None) -> int:
    from didymosnet.eval.realism import domain_gap, keypoint_patches
    from didymosnet.machine import machine_description

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", default="bennu,eros")
    ap.add_argument("--images", type=int, default=16, help="rendered images per body")
    ap.add_argument("--size", type=int, default=384)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--presets", default="legacy,auto", help="render presets to compare (docs/scenes.md)")
    ap.add_argument("--scenes", nargs="*", default=[], metavar="BODY=DIR", help="use existing scenes instead")
    ap.add_argument(
        "--geometry",
        choices=("preset", "matched"),
        default="preset",
        help="preset: each preset's own campaign (sessions 9-10); matched: every preset rendered at the real "
        "frames' GSD and phase (REAL_GEOMETRY), so only the renderer differs",
    )
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "realism.json")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "realism.png")
    a = ap.parse_args(argv)
    given = dict(s.split("=", 1) for s in a.scenes)
    rows, data = [], {}
    with tempfile.TemporaryDirectory() as td:
        for b in [x for x in a.bodies.split(",") if x]:
            real, rmask, rsrc = real_images(b)
            pr = keypoint_patches(real, 600, rmask)
            data[b] = {"real": real, "real_patches": pr, "rend": {}, "rend_patches": {}, "accuracy": {}}
            for k, preset in enumerate([x for x in a.presets.split(",") if x]):
                scene = given.get(b) if k == 0 else None
                camp = matched_campaign(b, a.size) if a.geometry == "matched" else None
                rend, emask, esrc = rendered_images(b, scene, a.images, a.size, a.seed, Path(td), preset, camp)
                pe = keypoint_patches(rend, 600, emask)
                g = domain_gap(pr, pe, seed=a.seed)
                top = sorted(g["smd_rendered_minus_real"].items(), key=lambda kv: -abs(kv[1]))[:5]
                rows.append(
                    {
                        "body": b,
                        "preset": preset,
                        "geometry": a.geometry,
                        "real": rsrc,
                        "rendered": esrc,
                        "real_patches": len(pr),
                        "rendered_patches": len(pe),
                        **g,
                        "largest_differences": top,
                    }
                )
                data[b]["rend"][preset] = rend
                data[b]["rend_patches"][preset] = pe
                data[b]["accuracy"][preset] = g["accuracy"]
                print(
                    f"{b} [{preset}]: domain classifier {g['accuracy']:.1f} % ({g['n_per_class']} patches a class); "
                    "largest standardised differences (rendered − real): " + ", ".join(f"{k} {v:+.2f}" for k, v in top),
                    flush=True,
                )
        figure(data, a.figure)
    res = {
        "rows": rows,
        "machine": machine_description(),
        "figure": str(a.figure),
        "command": "python benchmarks/realism.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    write_json(a.out, res)
    print(f"wrote {a.out} and {a.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
