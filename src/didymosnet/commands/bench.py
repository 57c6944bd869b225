"""``didymosnet bench``: the runtime table (paper Table 3) on this machine."""

NAME = "bench"
HELP = "time detection, patch extraction, description and matching (paper Table 3)"
EPILOG = """example:
  didymosnet bench --threads 1 --repeats 5 --json runtime-1t.json
  didymosnet bench --rows dog+hynet dog+didymosnet --ns 500 1000
"""


from ._args import positive_int


def add_arguments(p):
    p.add_argument("--json", metavar="OUT", help="also write the results as JSON to OUT")
    p.add_argument("--threads", type=int, choices=(1, 2), default=1, help="threads for every library (default 1)")
    p.add_argument("--repeats", type=positive_int, default=5, help="timed runs per figure, median reported (default 5)")
    p.add_argument("--ns", type=positive_int, nargs="+", default=None, help="feature counts (default 500 1000 5000)")
    p.add_argument("--rows", nargs="+", default=None, help="only these rows (default: all)")
    p.add_argument("--image", default=None, help="image file (default: the bundled NEAR MSI Eros frame, resized to 1024²)")


def run(args) -> int:
    import json
    import sys

    from ..eval.runtime import NS, ROWS, format_markdown, ratios, run_benchmark
    from ..errors import UserError

    if args.repeats < 5:
        print("didymosnet bench: warning: fewer than 5 repeats; medians are noisy", file=sys.stderr)
    if args.repeats < 1:
        raise UserError("--repeats must be >= 1")
    names = [r[0] for r in ROWS]
    bad = [r for r in (args.rows or []) if r not in names]
    if bad:
        raise UserError(f"unknown row(s) {bad}; valid: {', '.join(names)}")
    if args.ns and min(args.ns) < 1:
        raise UserError("--ns must be positive")
    if args.json:  # before the benchmark, not after it
        from ..outputs import check_not_input, check_writable

        check_not_input((args.json,), (args.image,))
        check_writable(args.json)
    res = run_benchmark(
        threads=args.threads,
        repeats=args.repeats,
        ns=tuple(args.ns or NS),
        image=args.image,
        rows=args.rows,
        log=lambda m: print(m, file=sys.stderr),
    )
    res["ratios"] = ratios(res)
    from ..engine._kernels import kernel_target

    kt = kernel_target()
    print(
        f"machine: {res['machine']}\nimage: {res['image']}\nengine kernels: numba target {kt['cpu_name']!r}"
        f"{' (forced)' if kt['forced'] else ''}, popcount: {kt['popcount']}; GEMM tile: {kt['gemm_tile']}"
        + (f"\nwarning: {kt['warning']}" if kt.get("warning") else "")
        + "\n"
    )
    print(format_markdown(res))
    print("\n" + "\n".join(f"{k}: {v}" for k, v in res["ratios"].items()))
    if args.json:
        from ..outputs import write_text

        write_text(args.json, json.dumps(res, indent=2))
    return 0
