"""``didymosnet make-patches``: ground-truth patch dataset (HDF5) from posed scenes."""

NAME = "make-patches"
HELP = "build a 32x32 patch dataset with ground-truth tracks from rendered/posed scenes"
DESCRIPTION = """Detect keypoints (SIFT, or FAST for the binary models) in every image of each
scene, find ground-truth correspondences between image pairs within --max-perspective
degrees from the poses and range maps (3 px, bijective, 25 % scale check), group them
into tracks and write 32x32 patches (16 eta SIFT / 31 eta FAST) to one HDF5 file.
Prints the number of keypoints rejected for each reason.

With --homographic the inputs are unposed real images instead (files, folders, globs, .txt
lists, animated GIF/TIFF frames, FITS): each image and --views - 1 random homographies of it
(with photometric changes) give exact correspondences; same file layout, same tests
(docs/patches.md, "Real images: the homographic source").

With --sfm the inputs are the frames of one real sequence: pycolmap reconstructs it from
--sfm-feature matches, and the observations of its well-measured 3-D points (--min-track,
--max-error) are cut as patch tracks (docs/patches.md, "Real sequences: the SfM source")."""
EPILOG = """example:
  didymosnet render --body bennu --n-images 40 --size 512 --out scenes/bennu --seed 0
  didymosnet make-patches scenes/bennu --out bennu_sift.h5 --seed 0
  didymosnet make-patches scenes/bennu --out bennu_fast.h5 --detector fast
  didymosnet make-patches scenes/bennu --out bennu_sift.h5 --resume   # after an interruption
  didymosnet make-patches --homographic "$(didymosnet data tag_gif)" --frames 0-17 --mask tag \
      --body bennu --out tag_train_sift.h5          # real SamCam frames (the training split)
  didymosnet make-patches --sfm "$(didymosnet data tag_gif)" --frames 0-17 --mask tag \
      --body bennu --out tag_train_sfm.h5           # SfM tracks of the same frames
"""


from ..defaults import N_FEATURES
from ._args import angle_deg, nonneg_int, positive_float, positive_int


def add_arguments(p):
    p.add_argument(
        "scenes", nargs="+", metavar="SCENE_DIR", help="scene folders (didymosnet render output); with --homographic: real images"
    )
    p.add_argument("--out", required=True, metavar="FILE.h5", help="output patch file")
    p.add_argument(
        "--detector",
        choices=("sift", "fast"),
        default="sift",
        help="keypoints: sift (16 eta patches) or fast (ORB pyramid, 31 eta patches)",
    )
    p.add_argument("--n-features", type=positive_int, default=N_FEATURES, help="keypoints per image (default %(default)s)")
    p.add_argument(
        "--contrast-threshold", type=positive_float, default=0.04, help="SIFT DoG contrast threshold (default 0.04, Lowe/OpenCV)"
    )
    p.add_argument(
        "--max-perspective",
        type=angle_deg,
        default=60.0,
        help="largest relative rotation between paired images, degrees (default 60)",
    )
    p.add_argument("--max-pairs", type=positive_int, default=None, help="random subset of pairs per scene")
    p.add_argument("--max-px", type=positive_float, default=3.0, help="correspondence tolerance, pixels (default 3)")
    p.add_argument(
        "--angle-tol",
        type=float,
        default=None,
        metavar="DEG",
        help="reject correspondences whose detected orientation differs from the ground-truth "
        "one by more than DEG degrees (default: no check, as the paper)",
    )
    g = p.add_argument_group("real images (--homographic, --sfm)")
    g.add_argument(
        "--homographic", action="store_true", help="inputs are unposed real images: correspondences from random homographies"
    )
    g.add_argument("--sfm", action="store_true", help="inputs are the frames of one real sequence: SfM (pycolmap) tracks")
    g.add_argument("--sfm-feature", default="sift", help="feature of the SfM matches, e.g. sift or dog+didymosnet (default sift)")
    g.add_argument("--min-track", type=positive_int, default=3, help="--sfm: observations per kept 3-D point (default 3)")
    g.add_argument(
        "--max-error", type=positive_float, default=1.0, help="--sfm: mean reprojection error of a kept point, px (default 1)"
    )
    g.add_argument("--views", type=positive_int, default=6, help="views per image, the image included (default 6)")
    g.add_argument("--frames", metavar="A-B", help="frames of multi-frame files to use, 0-based, e.g. 0-17 or 0,2,4")
    g.add_argument("--mask", help="mask image (nonzero = use) or 'tag' (TAGSAM arm), for every image")
    g.add_argument("--body", default="real", help="body name recorded in the file (default 'real')")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed for pair subsets and reference patches")
    p.add_argument("--workers", type=positive_int, default=2, help="processes (default 2)")
    p.add_argument(
        "--cluster",
        metavar="SPEC",
        help="run on Dask: local:N (N worker processes) or tcp://HOST:PORT "
        "(a running scheduler; workers need the same paths); docs/cluster.md",
    )
    p.add_argument("--resume", action="store_true", help="continue an interrupted build (FILE.h5.partial)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args) -> int:
    import json
    import sys
    from pathlib import Path

    from ..errors import UserError
    from ..patches.build import format_stats, make_patches

    from ..outputs import check_not_input

    ins = list(args.scenes)
    if args.homographic or args.sfm:  # the images of .txt lists too
        from ..tools.images import listed_images

        ins += listed_images(args.scenes)
    else:  # the scenes' model files, images, depth and masks
        from ..scenes import scene_inputs

        ins += [p for s in args.scenes for p in scene_inputs(s)]
    if args.mask is not None and Path(args.mask).is_file():
        ins.append(args.mask)
    check_not_input((args.out,), ins)  # with --overwrite the patch file would replace an input
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    common = {
        "detector": args.detector,
        "n_features": args.n_features,
        "contrast_threshold": args.contrast_threshold,
        "max_px": args.max_px,
        "seed": args.seed,
        "angle_tol": args.angle_tol,
    }
    if args.sfm:
        from ..tools.sfm_patches import make_sfm_patches

        if args.homographic or args.resume or args.max_pairs is not None or args.cluster or args.angle_tol is not None:
            raise UserError("--sfm takes neither --homographic, --resume, --max-pairs, --cluster nor --angle-tol")
        if args.detector != "sift":
            raise UserError("with --sfm the keypoints are those of --sfm-feature (e.g. --sfm-feature orb for FAST patches)")
        stats = make_sfm_patches(
            args.scenes,
            args.out,
            {
                "feature": args.sfm_feature,
                "n_features": args.n_features,
                "min_track": args.min_track,
                "max_error": args.max_error,
                "seed": args.seed,
            },
            frames=args.frames,
            mask=args.mask,
            body=args.body,
            overwrite=args.overwrite,
            progress=not args.quiet,
            log=log,
        )
        text = ", ".join(f"{k} {v}" for k, v in stats.items())  # SfM stats have their own keys
    elif args.homographic:
        from ..patches.homographic import make_homographic_patches

        if args.resume or args.max_perspective != 60.0 or args.max_pairs is not None or args.cluster:
            raise UserError("--resume, --max-perspective, --max-pairs and --cluster are for posed scenes, not --homographic")
        if args.views < 2:
            raise UserError("--views must be at least 2 (the image and one warp)")
        stats = make_homographic_patches(
            args.scenes,
            args.out,
            {**common, "views": args.views},
            frames=args.frames,
            mask=args.mask,
            body=args.body,
            overwrite=args.overwrite,
            workers=args.workers,
            progress=not args.quiet,
            log=log,
        )
    else:
        if args.frames or args.mask or args.views != 6 or args.body != "real":
            raise UserError("--frames, --mask, --views and --body need --homographic or --sfm")
        conf = {**common, "max_perspective": args.max_perspective, "max_pairs": args.max_pairs}
        stats = make_patches(
            args.scenes,
            args.out,
            conf,
            resume=args.resume,
            overwrite=args.overwrite,
            workers=args.workers,
            progress=not args.quiet,
            log=log,
            cluster=args.cluster,
        )
    if not args.sfm:
        text = format_stats(stats)
    if args.json:
        print(json.dumps(stats, indent=1))
    else:
        print(text)
        print(f"wrote {args.out}")
    return 0
