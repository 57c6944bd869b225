"""``didymosnet to-colmap``: features + matches → COLMAP database."""

from __future__ import annotations

from pathlib import Path

NAME = "to-colmap"
HELP = "write features and matches into a COLMAP database (keypoints shifted +0.5 px)"
DESCRIPTION = """\
Create a COLMAP database with pycolmap: one camera per image (SIMPLE_RADIAL guess f = 1.2 max(W, H),
or PINHOLE from --camera / --fx --fy --cx --cy), keypoints shifted by +0.5 px (COLMAP puts the
top-left pixel centre at (0.5, 0.5)), raw matches for every pair and two-view geometries (inliers)
for pairs verified by `didymosnet match --verify`. Then e.g. `colmap mapper --database_path db.db
--image_path IMAGES --output_path sparse`."""
EPILOG = """\
example:
  didymosnet to-colmap feats.h5 matches.h5 --database db.db"""


def add_arguments(p):
    p.add_argument("features", type=Path)
    p.add_argument("matches", type=Path)
    p.add_argument("--database", type=Path, required=True, help="COLMAP .db file to create")
    p.add_argument("--camera", type=Path, metavar="COLMAP_DIR", help="COLMAP model with intrinsics")
    for k in ("fx", "fy", "cx", "cy"):
        p.add_argument(f"--{k}", type=float, help="pinhole intrinsics, px (our convention; shifted +0.5)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing database")


def run(args) -> int:
    from ..tools.colmap_export import export_colmap
    from ..tools.matching import read_intrinsics

    if args.camera is not None:  # its model files are inputs too
        from ..outputs import check_not_input
        from ..scenes import scene_inputs

        check_not_input((args.database,), scene_inputs(args.camera))
    K = read_intrinsics(args.camera, args.fx, args.fy, args.cx, args.cy)
    n = export_colmap(args.features, args.matches, args.database, K, args.overwrite)
    print(
        f"{args.database}: {n['images']} images, {n['keypoints']} keypoints, {n['matched_pairs']} matched pairs, "
        f"{n['verified_pairs']} verified"
    )
    return 0
