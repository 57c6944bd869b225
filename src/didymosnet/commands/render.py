"""``didymosnet render``: synthetic posed scenes of real shape models, or depth for a real scene."""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError

NAME = "render"
HELP = "render a posed scene (images, range maps, masks, COLMAP model) of a real shape model"
DESCRIPTION = """\
Render a synthetic AstroVision-format scene of a bundled body (bennu, eros, itokawa, 67p, phobos) or
any OBJ/PLY mesh, with procedural craters/boulders/fractal relief, cast shadows and camera noise.
--preset auto picks the body's surface, Hapke photometry, camera and imaging campaign (survey to
descent) from published measurements; the default, legacy, is the renderer of the standard datasets.
With --scene DIR --mesh FILE --depth-only, render range maps and masks for the posed images of an
existing scene instead (its images and COLMAP model are not touched)."""
EPILOG = """\
examples:
  didymosnet render --body bennu --n-images 20 --size 512 --out scenes/bennu --seed 0
  didymosnet render --body eros --n-images 8 --out scenes/eros --contact-sheet eros.png
  didymosnet render --body bennu --preset auto --n-images 20 --out scenes/bennu_descent   # Bennu's preset
  didymosnet render --scene astrovision/orex_bennu/seg1 --mesh bennu.obj --depth-only
  didymosnet render --scene scenes/bennu --contact-sheet bennu.png   # sheet of an existing scene"""


from ._args import fov_deg, image_size, nonneg_int, positive_int

SHEET_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")  # what PIL writes


def add_arguments(p):
    g = p.add_argument_group("synthetic scene")
    g.add_argument("--body", help="bundled body name or mesh file (OBJ/PLY)")
    g.add_argument(
        "--preset",
        default="legacy",
        help="surface, photometry, camera and campaign preset (docs/scenes.md, 'Presets'): legacy (default: the "
        "renderer of the standard datasets), auto (the body's own preset, generic for a mesh file), bennu, itokawa, "
        "eros, phobos, 67p, generic",
    )
    g.add_argument("--n-images", type=positive_int, default=10)
    g.add_argument("--size", type=image_size, default=512, help="image width = height in pixels (default 512)")
    g.add_argument("--out", type=Path, help="output scene folder")
    g.add_argument("--seed", type=nonneg_int, default=0, help="same seed -> identical files")
    g.add_argument("--fov", type=fov_deg, default=20.0, help="field of view, degrees (default 20)")
    g.add_argument("--bits", type=int, choices=(8, 16), default=8)
    g.add_argument("--no-detail", action="store_true", help="plain mesh, no procedural relief")
    g.add_argument("--no-shadows", action="store_true")
    g.add_argument("--points-per-image", type=positive_int, default=200, help="landmarks seeded per image")
    g.add_argument("--overwrite", action="store_true", help="replace an existing scene in --out")
    p.add_argument(
        "--contact-sheet",
        type=Path,
        metavar="PNG",
        help="also write a contact sheet (images above range maps); with --scene alone: only that",
    )
    d = p.add_argument_group("depth for an existing scene")
    d.add_argument("--scene", type=Path, help="existing posed scene folder")
    d.add_argument("--mesh", help="mesh file or body name for --depth-only")
    d.add_argument("--depth-only", action="store_true")
    p.add_argument("--workers", type=positive_int, default=None, help="processes (default: up to 2 cores)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted render (same options, same --out): finished images are kept",
    )
    p.add_argument(
        "--cluster",
        metavar="SPEC",
        help="run on Dask: local:N (N worker processes) or tcp://HOST:PORT "
        "(a running scheduler; workers need the same paths); docs/cluster.md",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..outputs import check_not_input, check_writable
    from ..scenes.render import render_depth_only, render_scene

    if args.contact_sheet:  # before any rendering, so that a bad sheet path replaces no scene
        if Path(args.contact_sheet).suffix.lower() not in SHEET_SUFFIXES:
            raise UserError(f"--contact-sheet {args.contact_sheet}: give an image file name ({', '.join(SHEET_SUFFIXES)})")
        from ..scenes import scene_inputs

        scenes = [p for d in (args.scene, args.out) if d is not None for p in scene_inputs(d)[1:]]  # not the root
        check_not_input((args.contact_sheet,), (*scenes, args.mesh))
        check_writable(args.contact_sheet)

    if args.scene and not args.depth_only:
        if not args.contact_sheet:
            raise UserError("--scene DIR needs --depth-only --mesh FILE, or --contact-sheet PNG")
        root = args.scene  # only a contact sheet of an existing scene
    elif args.depth_only:
        if not (args.scene and args.mesh):
            raise UserError("--depth-only needs --scene DIR and --mesh FILE")
        root = render_depth_only(
            args.scene,
            args.mesh,
            workers=args.workers,
            progress=not args.quiet,
            cluster=args.cluster,
            shadows=not args.no_shadows,
            resume=args.resume,
        )
    else:
        if not args.body or not args.out:
            raise UserError("give --body NAME|MESH and --out DIR (or --scene DIR --mesh FILE --depth-only)")
        if args.overwrite:  # the scene folder is replaced as a whole: a mesh file inside it would go too
            check_not_input((args.out,), (args.body,), replaced_folders=True)
        from ..scenes.presets import preset_conf
        from ..scenes.shapes import BODIES

        conf = preset_conf(
            args.preset,
            body=args.body if args.body in BODIES else "",
            size=args.size,
            fov_deg=args.fov,
            bits=args.bits,
            detail=not args.no_detail,
            shadows=not args.no_shadows,
            points_per_image=args.points_per_image,
        )
        root = render_scene(
            args.body,
            args.out,
            args.n_images,
            seed=args.seed,
            conf=conf,
            workers=args.workers,
            overwrite=args.overwrite,
            progress=not args.quiet,
            cluster=args.cluster,
            resume=args.resume,
        )
    if args.contact_sheet:
        from ..scenes.contact import contact_sheet

        contact_sheet(root, args.contact_sheet)
    print(root)
    return 0
