"""Real-image SfM check: the bundled OSIRIS-REx TAG frames through extract → match → to-colmap → pycolmap.

    python benchmarks/tag_colmap.py [--frames heldout|heldout_odd|demo|train] [--features sift,orb,dog+didymosnet@W.pt,...]
                                    [--masks tag,none] [--weights-dir DIR] [--n-features 2000] [--seeds 1]
                                    [--out benchmarks/results/tag_colmap.json]

Frames: ``heldout`` (default) = the 10 held-out frames 22, 24, …, 40 of the bundled TAG sequence
(``didymosnet.data.TAG_HELDOUT_FRAMES``; no shipped weights train on frames after 17, see
src/didymosnet/data/orex_tag_sequence/SOURCES.md); ``heldout_odd`` = the other 10 frames of that part,
23, 25, …, 41 (``TAG_HELDOUT_ODD_FRAMES``, a second held-out set); ``demo`` = the 9 demo frames 0, 5, …, 40
(``didymosnet.data.tag_frames``; frames 0–17 of them are training frames of the real-image weights);
``train`` = the training frames 0, 2, …, 16 (every other one of ``TAG_TRAIN_FRAMES``): the frames on which
to choose options (detector settings), so that the held-out halves stay held out.
A feature ``NAME@FILE`` uses that weights file (reported as ``NAME@<file name>``); a dog+/fast+ feature
without one loads the user tools' default (``didymosnet.defaults.tool_weights``), named in brackets.

For each feature and mask: `extract` (the library call of the command) on the 400×400
SamCam frames, exhaustive `match` with F-RANSAC verification
(5 px), `to-colmap`, then ``pycolmap.incremental_mapping`` with its default options (random seed
0, one thread, so that reruns give the same reconstruction). Reported:
mean putative matches and F-RANSAC inliers per pair (45 or 36 pairs), registered frames (of 10 or 9),
3-D points and mean track length of the largest reconstruction, and the wall time per feature.
``--masks tag`` masks the static TAGSAM arm (lower left); ``none`` shows what it does to the counts.
``--seeds N`` (N > 1) maps the same matches N times more cheaply than it extracts them, with pycolmap seeds
0 … N−1, and adds the median and range of registered frames and points over the seeds: one seed's point
count can swing 2× between nearly equal match sets (docs/evaluation.md, "Session 17"). The main columns
stay seed 0's.
A feature with no weights available (``--weights-dir`` without its file) is reported as such.
Writes JSON and a Markdown table next to it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

FEATURES = ["sift", "orb", "dog+didymosnet", "fast+didymosnet_pm", "fast+didymosnet_pmp"]


def frame_dir(which: str, work: Path) -> Path:
    """The folder of the frames to use: the bundled demo folder, or the held-out frames written as PNG."""
    from didymosnet.data import TAG_DIR, TAG_HELDOUT_FRAMES, TAG_HELDOUT_ODD_FRAMES, TAG_TRAIN_FRAMES, tag_sequence

    if which == "demo":
        return TAG_DIR
    import cv2

    frames = {"heldout": TAG_HELDOUT_FRAMES, "heldout_odd": TAG_HELDOUT_ODD_FRAMES, "train": TAG_TRAIN_FRAMES[::2]}[which]
    d = work / which
    d.mkdir(parents=True, exist_ok=True)
    for k, img in zip(frames, tag_sequence(frames)):
        cv2.imwrite(str(d / f"tag_{k:02d}.png"), img)
    return d


def remap(work: Path, images: Path, seed: int) -> tuple[int, int]:
    """Incremental mapping of ``work``'s database again with pycolmap seed ``seed``: (registered, points)
    of the model with the most registered frames (as ``reconstruct`` picks it)."""
    from didymosnet.tools.sfm_patches import incremental_map

    recs = incremental_map(work / "database.db", images, work / f"sparse_seed{seed}", seed)
    best = max(recs.values(), key=lambda r: r.num_reg_images(), default=None)
    return (0, 0) if best is None else (int(best.num_reg_images()), int(best.num_points3D()))


def run_one(feature: str, mask: str, n_features: int, weights, work: Path, images: Path, seeds: int = 1) -> dict:
    from didymosnet.tools.sfm_patches import reconstruct, resolve_conf

    t0 = time.perf_counter()
    conf = resolve_conf(feature=feature, n_features=n_features, ransac_px=5.0)
    best, _, st = reconstruct(images, work, conf, mask=None if mask == "none" else mask, weights=weights)
    extra = {}
    if seeds > 1:
        runs = [(0 if best is None else int(best.num_reg_images()), 0 if best is None else int(best.num_points3D()))]
        runs += [remap(work, images, s) for s in range(1, seeds)]
        reg, pts = np.array(runs).T
        extra = {
            "seeds": seeds,
            "registered_per_seed": reg.tolist(),
            "points_per_seed": pts.tolist(),
            "registered_median": float(np.median(reg)),
            "points_median": float(np.median(pts)),
        }
    return extra | {
        "feature": feature,
        "mask": mask,
        "n_features": n_features,
        "pairs": st["pairs"],
        "mean_putative": st["mean_putative"],
        "mean_inliers": st["mean_inliers"],
        "registered": 0 if best is None else int(best.num_reg_images()),
        "frames": len(list(images.glob("*.png"))),
        "points": 0 if best is None else int(best.num_points3D()),
        "mean_track_length": 0.0 if best is None or best.num_points3D() == 0 else float(best.compute_mean_track_length()),
        "n_models": st["n_models"],
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def table(rows: list[dict]) -> str:
    seeds = any("seeds" in r for r in rows)
    lines = [
        "| feature | mask | putative/pair | F-inliers/pair | registered | points | track length |"
        + (" registered, median [range] over seeds | points, median [range] over seeds |" if seeds else ""),
        "|---|---|---:|---:|---:|---:|---:|" + ("---:|---:|" if seeds else ""),
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['feature']} | {r['mask']} | n/a ({r['error']}) | | | | |")
            continue
        name = r["feature"] + (f" [{r['weights_file']}]" if r.get("weights_file") and "@" not in r["feature"] else "")
        lines.append(
            f"| {name} | {r['mask']} | {r['mean_putative']:.0f} | {r['mean_inliers']:.0f} | "
            f"{r['registered']}/{r['frames']} | {r['points']} | {r['mean_track_length']:.2f} |"
            + (
                f" {r['registered_median']:g} [{min(r['registered_per_seed'])}–{max(r['registered_per_seed'])}] |"
                f" {r['points_median']:g} [{min(r['points_per_seed'])}–{max(r['points_per_seed'])}] |"
                if "seeds" in r
                else (" | |" if seeds else "")
            )
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from didymosnet.errors import UserError
    from didymosnet.extractors import is_patch_net
    from didymosnet.machine import machine_description

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", choices=("heldout", "heldout_odd", "demo", "train"), default="heldout")
    ap.add_argument("--features", default=",".join(FEATURES))
    ap.add_argument("--masks", default="tag,none")
    ap.add_argument("--n-features", type=int, default=2000)
    ap.add_argument("--seeds", type=int, default=1, help="pycolmap seeds per feature (median and range reported)")
    ap.add_argument("--weights-dir", type=Path, help="<model>.pt for dog+/fast+ features (default: shipped)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "tag_colmap.json")
    a = ap.parse_args(argv)
    if a.n_features < 1 or a.seeds < 1:
        raise SystemExit("tag_colmap: --n-features and --seeds must be ≥ 1")
    rows = []
    frames_td = tempfile.TemporaryDirectory()
    images = frame_dir(a.frames, Path(frames_td.name))
    for spec in [f for f in a.features.split(",") if f]:
        feat, _, wfile = spec.partition("@")
        weights = Path(wfile) if wfile else None
        if weights is None and is_patch_net(feat) and a.weights_dir is not None:
            weights = a.weights_dir / f"{feat.split('+', 1)[1]}.pt"
        label = f"{feat}@{weights.name}" if wfile else feat
        used = None  # the weights file a dog+/fast+ feature loads (the user tools' default if none given)
        if is_patch_net(feat):
            from didymosnet.defaults import resolve_shipped, tool_weights

            used = (resolve_shipped(weights) if weights is not None else tool_weights(feat.split("+", 1)[1])).name
        for mask in [m for m in a.masks.split(",") if m]:
            with tempfile.TemporaryDirectory() as td:
                try:
                    r = run_one(feat, mask, a.n_features, weights, Path(td), images, a.seeds)
                except UserError as e:
                    r = {"feature": feat, "mask": mask, "error": str(e)}
            r["feature"] = label
            r["weights_file"] = used
            r["frames_set"] = a.frames
            rows.append(r)
            print(table([r]).splitlines()[-1], flush=True)
    res = {
        "rows": rows,
        "machine": machine_description(),
        "weights_dir": str(a.weights_dir or "shipped"),
        "command": "python benchmarks/tag_colmap.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    write_json(a.out, res)
    md = a.out.with_suffix(".md")
    frames_txt = {
        "heldout": "10 held-out frames 22, 24, …, 40, 45 pairs",
        "heldout_odd": "10 held-out frames 23, 25, …, 41, 45 pairs",
        "demo": "9 demo frames, 36 pairs",
        "train": "9 training frames 0, 2, …, 16, 36 pairs",
    }[a.frames]
    md.write_text(
        f"TAG frames ({frames_txt}), {a.n_features} features"
        + (f", pycolmap seeds 0–{a.seeds - 1}" if a.seeds > 1 else "")
        + f", weights: {res['weights_dir']} (a FEATURE@FILE row: FILE)\n\n"
        + table(rows)
    )
    frames_td.cleanup()
    print(f"wrote {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
