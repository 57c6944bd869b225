"""``didymosnet demo``: offline comparison of SIFT and DidymosNet on bundled real frames."""

from __future__ import annotations

from pathlib import Path

NAME = "demo"
HELP = "offline demo: SIFT vs DidymosNet on bundled OSIRIS-REx TAG frames (table + figures)"
DESCRIPTION = """\
Extract SIFT and DidymosNet features (the TAGSAM arm masked) on the 9 bundled OSIRIS-REx SamCam TAG
frames of Bennu, match consecutive frames (mutual NN), verify with a fundamental-matrix RANSAC (5 px)
and print keypoints, putative matches, inliers, inlier ratio and extraction time per image. Writes
demo_matches.png, demo_tracks.png and results.json to --out. Then renders a 2-image Bennu scene (256 px)
and scores the matches by ground truth (demo_matches_gt.png, lines green = correct); --no-render skips it.
DidymosNet rows use the shipped weights (the universal DidymosNet); without them they are skipped with a message (or use
--weights FILE). Times are warm (one untimed extraction first). No network access needed."""
EPILOG = """\
examples:
  didymosnet demo
  didymosnet demo --out /tmp/demo --weights runs/didymosnet/model.pt"""


from ..defaults import DEMO_N_FEATURES
from ._args import positive_int


def add_arguments(p):
    p.add_argument("--out", type=Path, default=Path("didymosnet-demo"), help="output folder (default ./didymosnet-demo)")
    p.add_argument(
        "--weights", type=Path, help="DidymosNet weights for dog+didymosnet (default: pretrained:didymosnet_universal_v6)"
    )
    p.add_argument("--n-features", type=positive_int, default=DEMO_N_FEATURES, help="keypoints per image (default %(default)s)")
    p.add_argument("--fast", action="store_true", help="3 frames, 500 keypoints (CI smoke test)")
    p.add_argument(
        "--random-weights",
        action="store_true",
        help="run DidymosNet rows with UNTRAINED weights when none are shipped (pipeline test only)",
    )
    p.add_argument("--no-render", action="store_true", help="skip the rendered Bennu pair with ground truth")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args) -> int:
    import time

    from ..demo import format_table, run_demo

    t = time.perf_counter()
    r = run_demo(
        args.out,
        args.fast,
        args.weights,
        args.random_weights,
        args.n_features,
        progress=not args.quiet,
        render=not args.no_render,
    )
    print(
        f"OSIRIS-REx SamCam TAG frames ({'3' if args.fast else '9'} frames, TAGSAM arm masked), "
        "consecutive pairs, mutual NN + F-RANSAC 5 px:"
    )
    print(format_table(r["rows"]))
    if r["gt_rows"]:
        from ..demo import RENDER, format_gt_table

        print(f"\nrendered {RENDER['body']} pair ({RENDER['size']} px, ground truth from range maps, correct = 3 px):")
        print(format_gt_table(r["gt_rows"]))
    for n in r["notes"]:
        print(f"note: {n}")
    label, s = r["tracks"]
    print(
        f"tracks ({label}): {s['n_tracks']} tracks >= 2 frames, mean length {s['mean_length']:.1f}, "
        f"max {s['max_length']} of {s['n_frames']} frames"
    )
    print("wrote " + ", ".join(str(f) for f in r["files"]) + f"  ({time.perf_counter() - t:.0f} s)")
    return 0
