"""``didymosnet match-images``: match two images and report putative / RANSAC inlier counts."""

from __future__ import annotations

from pathlib import Path

NAME = "match-images"
HELP = "match two images: keypoints, putative matches, fundamental-matrix RANSAC inliers"
DESCRIPTION = """\
Extract features in both images, match them (mutual NN, optional ratio test) and verify with a
fundamental-matrix RANSAC (threshold --ransac-px, default 5 px). Prints the counts; --plot draws the
images side by side with inliers green and outliers red; --json writes n_keypoints0, n_keypoints1,
n_putative, n_inliers, inlier_ratio (plus feature, ms_per_image)."""
EPILOG = """\
example:
  d=$(didymosnet data tag)
  didymosnet match-images $d/tag_00.png $d/tag_05.png --features sift --mask tag --plot pair.png --json pair.json"""

from ..defaults import N_FEATURES, RANSAC_PX
from ._args import MASK_HELP, WEIGHTS_HELP, positive_float, positive_int, ratio, resolve_mask


def add_arguments(p):
    p.add_argument("image0", type=Path)
    p.add_argument("image1", type=Path)
    p.add_argument("--features", default="sift", help="feature name (default sift)")
    p.add_argument("--n-features", type=positive_int, default=N_FEATURES, help="default %(default)s")
    p.add_argument(
        "--weights",
        type=Path,
        help=WEIGHTS_HELP,
    )
    p.add_argument("--ratio", type=ratio, help="Lowe ratio threshold in (0, 1] (default: none)")
    p.add_argument("--ransac-px", type=positive_float, default=RANSAC_PX, help="RANSAC threshold, px (default %(default)s)")
    p.add_argument("--mask", help=MASK_HELP)
    p.add_argument("--plot", type=Path, metavar="PNG", help="draw both images side by side: inliers green, outliers red")
    p.add_argument("--json", type=Path, metavar="OUT", help="write the counts as JSON")


def run(args) -> int:
    import json

    from ..outputs import check_not_input, check_writable, write_text
    from ..tools.matching import match_image_pair

    check_not_input((args.plot, args.json), (args.image0, args.image1, args.weights, args.mask))
    for out in (args.plot, args.json):
        if out is not None:
            check_writable(out)  # a folder, a file as parent, no write access: one line, before the work
    r = match_image_pair(
        args.image0,
        args.image1,
        args.features,
        args.n_features,
        args.weights,
        args.ratio,
        args.ransac_px,
        resolve_mask(args.mask, [args.image0, args.image1]),
    )
    res = {
        "feature": r.feature,
        "n_keypoints0": len(r.kp0),
        "n_keypoints1": len(r.kp1),
        "n_putative": r.pair.n_putative,
        "n_inliers": r.pair.n_inliers,
        "inlier_ratio": r.pair.n_inliers / r.pair.n_putative if r.pair.n_putative else 0.0,
        "ms_per_image": round(r.ms_extract, 1),
    }
    print(
        f"{r.feature}: keypoints {res['n_keypoints0']} / {res['n_keypoints1']}, putative {res['n_putative']}, "
        f"inliers {res['n_inliers']} ({100 * res['inlier_ratio']:.0f} %), {res['ms_per_image']:.0f} ms/image"
    )
    if args.plot:
        from ..tools.plots import plot_matches

        plot_matches(
            args.plot,
            r.img0,
            r.img1,
            r.kp0,
            r.kp1,
            r.pair.matches,
            r.pair.inliers,
            f"{r.feature}: {res['n_inliers']} inliers / {res['n_putative']} putative (F-RANSAC {args.ransac_px:g} px)",
        )
        print(f"plot: {args.plot}")
    if args.json:
        write_text(args.json, json.dumps(res, indent=2) + "\n")
    return 0
