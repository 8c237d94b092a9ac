"""The ``aeromap-fg`` command line: a thin layer that parses arguments and calls the library.

Every module in this package that defines ``register(subparsers)`` contributes one
sub-command; heavy imports happen inside the command's handler so ``--help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from typing import Callable

from aeromap_fg import __version__
from aeromap_fg.errors import AeromapError


def plugin_names(registry, exclude: tuple[str, ...] = ()) -> str:
    """``{a,b,c}``: a registry's names for an argument's metavar.

    The names are shown, not enforced by argparse: the registry itself refuses an unknown
    name with one line naming the known ones (and a plug-in installed later just works).
    """
    return "{" + ",".join(n for n in registry.names() if n not in exclude) + "}"


def build_parser() -> argparse.ArgumentParser:
    """Assemble the parser from every command module in ``aeromap_fg.cli``."""
    parser = argparse.ArgumentParser(prog="aeromap-fg", description="Map-anchored GNSS-denied UAV localization.")
    parser.add_argument("--version", action="version", version=f"aeromap-fg {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging and full tracebacks")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s: %(message)s")
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    return report_errors(f"aeromap-fg {args.command}", lambda: args.handler(args), verbose=args.verbose)


def report_errors(prog: str, run: Callable[[], int | None], verbose: bool = False) -> int:
    """``run()``'s exit code; an AeromapError or OSError (an unwritable output, a full disk) becomes
    one line ``PROG: error: ...`` on stderr and exit 1 (``verbose``: raised, with its traceback)."""
    try:
        result = run()
    except AeromapError as exc:
        if verbose:
            raise
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        if verbose:
            raise
        what = f"{exc.filename}: {exc.strerror}" if exc.filename and exc.strerror else str(exc) or type(exc).__name__
        print(f"{prog}: error: {what}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
