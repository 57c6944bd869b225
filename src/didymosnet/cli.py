"""The ``didymosnet`` command line: a thin wrapper over library calls.

Sub-commands live in :mod:`didymosnet.commands`, one module each. User errors
(:class:`didymosnet.errors.UserError`, missing files) are printed as one line
``didymosnet <cmd>: error: ...`` with exit status 2; a traceback means a bug.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import __version__, commands
from .errors import UserError


def _command_modules():
    mods = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{commands.__name__}.{info.name}"))
    return mods


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="didymosnet",
        description="Learned binary feature description and tracking for small bodies.",
    )
    parser.add_argument("--version", action="version", version=f"didymosnet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _command_modules():
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP,
            description=getattr(mod, "DESCRIPTION", mod.HELP),
            epilog=getattr(mod, "EPILOG", None),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _name=mod.NAME)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    from . import outputs

    outputs.forget_created_folders()  # only this command's folders
    rc = 1
    try:
        rc = int(args._run(args) or 0)
    except (UserError, FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError, PermissionError) as e:
        msg = str(e) if isinstance(e, UserError) else f"{e.strerror or e}: {e.filename}"
        print(f"didymosnet {args._name}: error: {msg}", file=sys.stderr)
        rc = 2
    except KeyboardInterrupt:
        print(f"didymosnet {args._name}: interrupted", file=sys.stderr)
        rc = 130
    finally:
        if rc == 0:
            outputs.forget_created_folders()
        else:
            outputs.remove_created_folders()  # a failed command leaves no empty output folder
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
