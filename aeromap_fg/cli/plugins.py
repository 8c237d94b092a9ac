"""``aeromap-fg plugins``: every plug-in family with its names, and which plug-ins fail to load."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("plugins", help="list matchers, adapters, odometry sources and estimators (built-in and installed)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.plugins import FAMILIES

    for family, registry in FAMILIES.items():
        status = registry.describe()
        print(f"{family} ({registry.group}): {', '.join(n for n, s in status.items() if s == 'ok')}")
        for name, message in status.items():
            if message != "ok":
                print(f"  skipped {name}: {message}")
    return 0
