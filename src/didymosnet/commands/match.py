"""``didymosnet match``: features file + pairs → hloc-style matches file."""

from __future__ import annotations

from pathlib import Path

NAME = "match"
HELP = "match image pairs of a features file (mutual NN, ratio test, RANSAC) into an .h5 file"
DESCRIPTION = """\
Mutual-nearest-neighbour matching (Hamming for binary, L2 for float descriptors), optional Lowe
ratio test, optional OpenCV RANSAC verification (fundamental matrix, or essential matrix with
intrinsics). Pairs come from an hloc pairs file (one 'name0 name1' per line), --sequential K (each
image with the next K in name order) or --exhaustive. Each pair is a group name0/name1 with matches0
(-1 = unmatched) and matching_scores0 (alias scores0); with --verify only inliers are kept. A pair
naming an image not in the features file is reported in one line and skipped (exit 1); the others
are matched. Layout: docs/cli.md."""
EPILOG = """\
examples:
  didymosnet match feats.h5 --sequential 2 --verify fundamental --out matches.h5
  didymosnet match feats.h5 --pairs pairs.txt --ratio 0.9 --out matches.h5
  didymosnet match feats.h5 --exhaustive --verify essential --fx 1500 --cx 512 --cy 512 --out m.h5"""


from ..defaults import RANSAC_PX
from ._args import positive_float, positive_int, ratio


def add_arguments(p):
    p.add_argument("features", type=Path, help="features .h5 from `didymosnet extract`")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--pairs", type=Path, help="hloc pairs file")
    g.add_argument("--sequential", type=positive_int, metavar="K", help="match each image with the next K")
    g.add_argument("--exhaustive", action="store_true", help="all pairs")
    p.add_argument("--out", type=Path, required=True, help="matches .h5 file")
    p.add_argument("--ratio", type=ratio, help="Lowe ratio test threshold in (0, 1] (default: none)")
    p.add_argument("--verify", choices=("fundamental", "essential"), help="RANSAC model (default: no verification)")
    p.add_argument("--ransac-px", type=positive_float, help=f"RANSAC threshold in pixels, with --verify (default {RANSAC_PX})")
    p.add_argument("--camera", type=Path, metavar="COLMAP_DIR", help="COLMAP model with intrinsics (per image)")
    for k in ("fx", "fy", "cx", "cy"):
        p.add_argument(f"--{k}", type=float, help="pinhole intrinsics in pixels (fy defaults to fx)")
    p.add_argument("--overwrite", action="store_true", help="rematch pairs already in the file")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary line")


def run(args) -> int:
    from ..errors import UserError
    from ..tools.matching import match_features, read_intrinsics

    if args.sequential is not None and args.sequential < 1:
        raise UserError("--sequential K needs K >= 1")
    if args.ratio is not None and not 0 < args.ratio <= 1:
        raise UserError(f"--ratio must be in (0, 1], got {args.ratio}")
    if args.verify is None and args.ransac_px is not None:
        raise UserError("--ransac-px is the RANSAC threshold: it needs --verify fundamental|essential")
    has_k = args.camera is not None or any(getattr(args, k) is not None for k in ("fx", "fy", "cx", "cy"))
    if has_k and args.verify != "essential":
        raise UserError("intrinsics (--camera, --fx …) are used only by --verify essential")
    if args.camera is not None:  # its model files are inputs too
        from ..outputs import check_not_input
        from ..scenes import scene_inputs

        check_not_input((args.out,), scene_inputs(args.camera))
    K = read_intrinsics(args.camera, args.fx, args.fy, args.cx, args.cy)
    r = match_features(
        args.features,
        args.out,
        args.pairs,
        args.sequential,
        args.exhaustive,
        args.ratio,
        args.verify,
        RANSAC_PX if args.ransac_px is None else args.ransac_px,
        K,
        args.overwrite,
        progress=not args.quiet,
    )
    if not args.quiet:
        st = list(r.stats.values())
        msg = f"{args.out}: {len(r.written)} pairs written, {len(r.skipped)} already there, {len(r.failed)} failed"
        if st:
            msg += f"; mean putative {sum(s[0] for s in st) / len(st):.0f}"
            if args.verify:
                msg += f", mean inliers {sum(s[1] for s in st) / len(st):.0f}"
        print(msg)
    return 1 if r.failed else 0
