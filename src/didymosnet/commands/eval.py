"""``didymosnet eval``: the patch-matching (Table 1) and stereo-matching (Table 2) benchmarks."""

NAME = "eval"
HELP = "evaluate descriptors: FPR95 on patch files, AstroVision stereo benchmark on scenes"
EPILOG = """examples:
  didymosnet eval patches eros_c00_sift.h5 itokawa_c00_sift.h5 --models sift,didymosnet \\
      --weights-dir runs/weights --json patch.json --table patch.md
  didymosnet eval stereo scenes/bennu/c00 --features sift,orb,dog+didymosnet --n-features 500,1000 \\
      --weights-dir runs/weights --max-pairs 50 --json out/stereo.json --plots out/figures
"""


import argparse

from ..eval.conf import StereoConf
from ._args import angle_deg, default_of, nonneg_int, positive_int, unit_interval


def _csv(s):
    return [x for x in (p.strip() for p in s.split(",")) if x]


def _ints(s):
    """Comma-separated integers ≥ 1 (argparse reports a bad one as a usage error)."""
    v = [positive_int(x) for x in _csv(s)]
    if not v:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {s!r}")
    return v


def add_arguments(p):
    sub = p.add_subparsers(dest="eval_what", metavar="BENCHMARK")
    pp = sub.add_parser("patches", help="FPR95 on matching / non-matching patch pairs (paper Table 1)")
    pp.add_argument("datasets", nargs="+", metavar="DATASET.h5", help="patch files (didymosnet make-patches)")
    pp.add_argument("--models", type=_csv, default=["sift"], help="comma-separated: sift and/or zoo model names")
    g = pp.add_mutually_exclusive_group()
    g.add_argument("--weights", help="weights file or pretrained:NAME (one learned model only)")
    g.add_argument("--weights-dir", help="directory with <model>.pt (default: the shipped weights)")
    pp.add_argument("--train-body", help="training body of the weights (default: from the weights metadata)")
    pp.add_argument(
        "--n-pairs", type=positive_int, default=50_000, help="matching and as many non-matching pairs (default 50000)"
    )
    pp.add_argument("--seed", type=nonneg_int, default=0)
    pp.add_argument(
        "--max-perspective",
        type=angle_deg,
        default=None,
        help="perspective limit for matching pairs, deg (default: the dataset's own, 60)",
    )
    pp.add_argument("--all-bodies", action="store_true", help="also test learned models on their training body")
    pp.add_argument(
        "--backend",
        choices=["engine", "torch"],
        default=None,
        help="run learned nets in the deploy engine or in PyTorch (default: engine for nets with "
        "binary layers, torch otherwise; both give the same FPR95)",
    )
    pp.add_argument("--json", metavar="OUT", required=True)
    pp.add_argument("--table", metavar="OUT.md", help="also write the Table 1 layout as Markdown")

    sp = sub.add_parser("stereo", help="AstroVision stereo benchmark: P/R/A and pose AUC (paper Table 2)")
    sp.add_argument("scenes", nargs="+", metavar="SCENE_DIR")
    sp.add_argument("--features", type=_csv, default=["sift", "orb"], help="comma-separated feature names")
    sp.add_argument("--n-features", type=_ints, default=[500, 1000], help="comma-separated (default 500,1000)")
    sp.add_argument("--json", metavar="OUT", required=True, help="results JSON; the feature cache goes next to it")
    sp.add_argument("--table", metavar="OUT.md", help="Markdown table (default: OUT with .md)")
    sp.add_argument("--plots", metavar="DIR", help="write qualitative figures (Figures 3-4 style) here")
    sp.add_argument(
        "--weights-dir", help="directory with <model>.pt for dog+/fast+ features (default: the shipped Bennu-only files)"
    )
    sp.add_argument("--superpoint-weights", metavar="FILE", help="SuperPoint weights; without, SuperPoint is n/a")
    sp.add_argument(
        "--max-pairs",
        type=nonneg_int,
        default=default_of(StereoConf, "max_pairs"),
        help="pairs per scene, 0 = all (default %(default)s)",
    )
    sp.add_argument(
        "--cluster",
        metavar="SPEC",
        help="run on Dask: local:N (N worker processes) or tcp://HOST:PORT "
        "(a running scheduler; workers need the same paths); docs/cluster.md",
    )
    sp.add_argument(
        "--max-perspective", type=angle_deg, default=default_of(StereoConf, "max_perspective"), help="deg (default %(default)s)"
    )
    sp.add_argument(
        "--min-overlap",
        type=unit_interval,
        default=default_of(StereoConf, "min_overlap"),
        help="covisible fraction (default %(default)s)",
    )
    sp.add_argument(
        "--ransac-iters",
        type=positive_int,
        default=default_of(StereoConf, "ransac_iters"),
        help="RANSAC iteration cap (default %(default)s, OpenCV's)",
    )
    sp.add_argument("--seed", type=nonneg_int, default=default_of(StereoConf, "seed"))
    sp.add_argument("--cache", metavar="DIR", help="feature cache root (default: next to --json)")


def run(args) -> int:
    import sys
    from pathlib import Path

    from ..errors import UserError
    from ..outputs import check_not_input, check_writable

    def check_outputs(inputs, table):  # before the work: a bad output path fails now, not after the run
        outs = (args.json, table, getattr(args, "plots", None))
        weights = [getattr(args, "weights", None), getattr(args, "superpoint_weights", None)]
        wdir = getattr(args, "weights_dir", None)
        if wdir and Path(wdir).is_dir():
            weights += sorted(Path(wdir).glob("*.pt"))
        check_not_input(outs, [*inputs, *weights])
        for o, folder in zip(outs, (False, False, True)):
            if o is not None:
                check_writable(o, folder=folder)

    if args.eval_what == "patches":
        from ..eval import patches

        if args.n_pairs < 1:
            raise UserError("--n-pairs must be >= 1")
        check_outputs(args.datasets, args.table)
        res = patches.main(
            args.datasets,
            args.models,
            json_out=args.json,
            table_out=args.table,
            weights=args.weights,
            weights_dir=args.weights_dir,
            train_body=args.train_body,
            n_pairs=args.n_pairs,
            seed=args.seed,
            max_perspective=args.max_perspective,
            cross_body=not args.all_bodies,
            log=lambda m: print(m, file=sys.stderr),
            backend=args.backend,
        )
        print(patches.format_table(res), end="")
        return 0
    if args.eval_what == "stereo":
        from ..eval import stereo
        from ..eval.output import write_results

        if not args.n_features or min(args.n_features) < 1:
            raise UserError("--n-features must be positive")
        if not args.features:
            raise UserError("--features is empty")
        if args.weights_dir and not Path(args.weights_dir).is_dir():
            raise UserError(f"--weights-dir {args.weights_dir}: no such folder")
        if args.superpoint_weights and not Path(args.superpoint_weights).is_file():
            raise UserError(f"--superpoint-weights {args.superpoint_weights}: no such file")
        from ..scenes import scene_inputs

        check_outputs([p for s in args.scenes for p in scene_inputs(s)], args.table or str(Path(args.json).with_suffix(".md")))
        conf = stereo.StereoConf(
            max_perspective=args.max_perspective,
            min_overlap=args.min_overlap,
            max_pairs=args.max_pairs or None,
            seed=args.seed,
            ransac_iters=args.ransac_iters,
        )
        table = args.table or str(Path(args.json).with_suffix(".md"))
        res = stereo.evaluate_stereo(
            args.scenes,
            args.features,
            tuple(args.n_features),
            out_dir=Path(args.cache or Path(args.json).parent),
            conf=conf,
            weights_dir=args.weights_dir,
            superpoint_weights=args.superpoint_weights,
            figures=bool(args.plots),
            log=lambda m: print(m, file=sys.stderr),
            cluster=args.cluster,
        )
        shown = res.pop("figures", [])
        write_results(res, stereo.format_table, args.json, table)
        if shown:
            from ..tools.plots import plot_stereo

            for s in shown:
                out = Path(args.plots) / f"stereo_{s.scene}_{'binary' if s.binary else 'float'}.png"
                plot_stereo(out, s)
                print(f"wrote {out}", file=sys.stderr)
        print(stereo.format_table(res), end="")
        return 0
    raise UserError("choose a benchmark: didymosnet eval patches ... | didymosnet eval stereo ...")
