"""``aeromap-fg bench NAME [ARGS...]``: run a benchmark of ``aeromap_fg.benchmarks`` (tables + JSON)."""

from __future__ import annotations

import argparse


def benchmark_names() -> list[str]:
    """Modules of ``aeromap_fg.benchmarks`` (each has ``main(argv) -> int``)."""
    import pkgutil

    import aeromap_fg.benchmarks as pkg

    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="run a benchmark (prints a table, writes JSON); --list names them")
    p.add_argument("name", nargs="?", metavar="NAME", help="benchmark (aeromap-fg bench --list)")
    p.add_argument("args", nargs=argparse.REMAINDER, help="the benchmark's own arguments (NAME --help)")
    p.add_argument("--list", action="store_true", help="list the benchmarks")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import importlib

    from aeromap_fg.errors import InputError

    names = benchmark_names()
    if args.list or not args.name:
        print("\n".join(names))
        return 0
    if args.name not in names:
        raise InputError(f"unknown benchmark {args.name!r}; known: {', '.join(names)}")
    module = importlib.import_module(f"aeromap_fg.benchmarks.{args.name}")
    return int(module.main(args.args) or 0)
