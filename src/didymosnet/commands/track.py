"""``didymosnet track``: frame-to-frame tracking with persistent track ids."""

from __future__ import annotations

from pathlib import Path

NAME = "track"
HELP = "track features through an image sequence, GIF or video (persistent track ids)"
DESCRIPTION = """\
Match each frame to the previous one (mutual NN + optional ratio test), keep the fundamental-matrix
RANSAC inliers and chain them into tracks with persistent ids. Prints track-length statistics
(tracks seen in >= 2 frames: count, mean / median / max length in frames) and writes them with all
keypoints and track ids to --out (layout: docs/cli.md). --mask excludes part of the view (nonzero =
use): 'tag' is the built-in mask of the OSIRIS-REx TAGSAM arm (lower left of the SamCam TAG frames),
used by default for the bundled TAG data; --mask none disables it. An unreadable frame is reported in
one line and left out (exit 1); the others are tracked."""
EPILOG = """\
example (the bundled TAG descent frames; an animated GIF or a video works too):
  didymosnet track "$(didymosnet data tag)" --features sift --out tag_tracks.h5 --plot tag_plots"""


from ..defaults import N_FEATURES, RANSAC_PX
from ._args import MASK_HELP, WEIGHTS_HELP, positive_float, positive_int, ratio, resolve_mask


def add_arguments(p):
    p.add_argument("inputs", nargs="+", metavar="SEQUENCE_DIR|VIDEO|GIF")
    p.add_argument("--features", default="sift", help="feature name (default sift)")
    p.add_argument("--n-features", type=positive_int, default=N_FEATURES, help="default %(default)s")
    p.add_argument(
        "--weights",
        type=Path,
        help=WEIGHTS_HELP,
    )
    p.add_argument("--out", type=Path, required=True, help="tracks .h5 file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--plot", type=Path, metavar="DIR", help="write DIR/tracks.png")
    p.add_argument("--mask", help=MASK_HELP)
    p.add_argument("--ratio", type=ratio, help="Lowe ratio threshold in (0, 1] (default: none)")
    p.add_argument("--ransac-px", type=positive_float, default=RANSAC_PX, help="RANSAC threshold, px (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bars (the statistics are still printed)")


def run(args) -> int:
    from ..extractors import make_extractor
    from ..features.masks import load_mask
    from ..tools.tracking import track_sequence, track_stats, write_tracks

    from ..errors import UserError
    from ..outputs import check_not_input, check_output

    from ..tools.images import listed_images

    frames_in = listed_images(args.inputs)
    if args.plot is not None and Path(args.plot).resolve() == Path(args.out).resolve():
        raise UserError("--plot DIR and --out FILE are the same path; give two")
    reads = [*args.inputs, *frames_in, args.weights, args.mask]
    check_not_input((args.out, args.plot), reads)
    check_output(args.out, args.overwrite)  # before the long part (also: writable); written atomically at the end
    if args.plot:
        check_not_input((Path(args.plot) / "tracks.png",), reads)
        check_output(Path(args.plot) / "tracks.png", True)
    mask = resolve_mask(args.mask, args.inputs)
    ext = make_extractor(args.features, args.n_features, args.weights)
    skipped = []
    tr, frames = track_sequence(args.inputs, ext, mask, args.ratio, args.ransac_px, progress=not args.quiet, skipped=skipped)
    write_tracks(tr, args.out, overwrite=args.overwrite)
    s = track_stats(tr)
    print(
        f"{args.features}: {s['n_frames']} frames, {s['mean_keypoints']:.0f} keypoints/frame, "
        f"{s['mean_inliers']:.0f} inliers/frame pair; {s['n_tracks']} tracks (>= 2 frames): length mean "
        f"{s['mean_length']:.1f}, median {s['median_length']:.0f}, max {s['max_length']}; "
        f"{s['n_tracks_ge5']} tracks >= 5 frames" + (f"; mask: {mask}" if mask else "")
    )
    if args.plot:
        from ..tools.plots import plot_tracks

        out = Path(args.plot) / "tracks.png"
        plot_tracks(
            out,
            tr,
            frames,
            mask=load_mask(mask, frames[0].shape) if mask else None,
            title=f"{args.features} tracks, {s['n_frames']} frames",
        )
        print(f"plot: {out}")
    return 1 if skipped else 0
