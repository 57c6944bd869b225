"""``didymosnet extract``: images → hloc-style features file."""

from __future__ import annotations

from pathlib import Path

NAME = "extract"
HELP = "extract keypoints + descriptors of images into an hloc-style .h5 file"
DESCRIPTION = """\
Detect and describe every input image (a folder, glob, .txt list, image files, an animated GIF or a
video; PNG/JPEG/TIFF 8/16-bit, FITS with a 0.1-99.9 % percentile stretch) into one h5 group per
image, keyed by the path relative to the image root. Keypoints are in original pixels, OpenCV
convention (centre of the top-left pixel = (0, 0)); images larger than --max-side are downscaled
for detection. Images already in the file are skipped (resume), unless --overwrite. Layout: docs/cli.md.
Exit status: 0 all images written, 1 some images failed (each reported in one line, the others
written), 2 bad usage or input."""
EPILOG = """\
examples:
  didymosnet extract "$(didymosnet data tag)" --features sift --n-features 2000 --out feats.h5
  didymosnet extract 'frames/*.png' --features dog+didymosnet --weights model.pt --out feats.h5
  didymosnet extract "$(didymosnet data near_msi)" --features fast+didymosnet_pm --out eros.h5
(`didymosnet data` prints the folders of the bundled real frames.)"""


from ..defaults import MAX_SIDE, N_FEATURES
from ._args import MASK_HELP, WEIGHTS_HELP, max_side, positive_int, resolve_mask


def add_arguments(p):
    p.add_argument("inputs", nargs="+", metavar="IMAGE_DIR|IMAGES", help="folder, glob, .txt list, files, GIF")
    p.add_argument(
        "--features",
        default="dog+didymosnet",
        help="feature name (default dog+didymosnet); "
        "sift, orb, xfeat, dog+hynet, dog+didymosnet, dogf+didymosnet, dog0+didymosnet, dog+sift, fast+didymosnet_pm, "
        "fast+didymosnet_pmp, fasto+didymosnet_pm, superpoint, or any dog+MODEL / dogf+MODEL / dog0+MODEL / doga+MODEL / "
        "fast+MODEL / fasto+MODEL",
    )
    p.add_argument("--n-features", type=positive_int, default=N_FEATURES, help="max keypoints per image (default %(default)s)")
    p.add_argument("--out", type=Path, required=True, help="features .h5 file")
    p.add_argument(
        "--weights",
        type=Path,
        help=WEIGHTS_HELP,
    )
    p.add_argument("--superpoint-weights", type=Path, help="SuperPoint weights (superpoint_v1.pth)")
    p.add_argument("--mask", help=MASK_HELP)
    p.add_argument(
        "--max-side", type=max_side, default=MAX_SIDE, help="downscale larger images to this side, px (default %(default)s)"
    )
    p.add_argument(
        "--overwrite", action="store_true", help="re-extract images already in the file, or replace a file of another feature"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def run(args) -> int:
    from ..tools.extract import extract_features

    r = extract_features(
        args.inputs,
        args.out,
        args.features,
        args.n_features,
        args.weights,
        args.superpoint_weights,
        args.overwrite,
        progress=not args.quiet,
        max_side=args.max_side,
        mask=resolve_mask(args.mask, args.inputs),
    )
    if not args.quiet:
        kp = list(r.n_keypoints.values())
        mean = f", {sum(kp) / len(kp):.0f} keypoints/image" if kp else ""
        if r.written or r.skipped:
            print(f"{args.out}: {len(r.written)} written{mean}, {len(r.skipped)} already there, {len(r.failed)} failed")
        else:
            print(f"{args.out}: not written: all {len(r.failed)} images failed")
    return 1 if r.failed else 0
