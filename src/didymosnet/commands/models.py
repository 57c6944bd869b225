"""``didymosnet models``: the model zoo with parameters, size and MFLOPs."""

NAME = "models"
HELP = "list the model zoo with parameter counts, size (KiB) and MFLOPs per descriptor"
EPILOG = """example:
  didymosnet models            # readable table
  didymosnet models --json     # JSON array, one object per model
"""


def add_arguments(p):
    p.add_argument("--json", action="store_true", help="print a JSON array instead of a table")
    p.add_argument("--full", action="store_true", help="with --json, include the MAC/FLOP breakdown")


def run(args) -> int:
    import json

    from ..complexity import format_table, to_records, zoo_complexity

    if args.full and not args.json:
        from ..errors import UserError

        raise UserError("--full adds the breakdown to the JSON: use it with --json")
    rows = zoo_complexity()
    if args.json:
        print(json.dumps(to_records(rows, full=args.full), indent=2))
    else:
        print(format_table(rows))
    return 0
