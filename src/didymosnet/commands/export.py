"""``didymosnet export``: write a zoo model as a compact ``.dnet`` file for the torch-free engine."""

NAME = "export"
HELP = "export a binary zoo model to a .dnet deploy file for the bit-packed engine"
EPILOG = """example:
  didymosnet export didymosnet_pmp --weights runs/pmp/best.pt --out pmp.dnet
  didymosnet export didymosnet --out bench.dnet      # random weights (benchmarking only)
"""


def add_arguments(p):
    p.add_argument("model", help="zoo model name (didymosnet, didymosnet_pm, didymosnet_pmp, didymosnet_scale_*)")
    p.add_argument("--weights", help="weights file (didymosnet weights format); omitted: random init, with a warning")
    p.add_argument("--out", required=True, help="output .dnet file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")


def run(args) -> int:
    import os
    import warnings

    from ..engine.export import export
    from ..engine.format import read
    from ..outputs import check_not_input, check_output

    check_not_input((args.out,), (args.weights,))  # --overwrite would replace the weights it reads
    check_output(args.out, args.overwrite)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = export(args.model, args.out, weights=args.weights)
    for w in caught:
        print(f"didymosnet export: warning: {w.message}")
    header, _ = read(path)
    n_bin = sum(1 for ly in header["layers"] if ly.get("binary"))
    print(
        f"wrote {path} ({os.path.getsize(path) / 1024:.1f} KiB, model {header['model']}, "
        f"{len(header['layers'])} layers, {n_bin} binary)"
    )
    return 0
