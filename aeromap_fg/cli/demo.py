"""``aeromap-fg demo``: the end-to-end demo on the embedded synthetic site."""

from __future__ import annotations

import argparse

from aeromap_fg.errors import AeromapError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="simulate, localize, fuse and evaluate the embedded synthetic site")
    p.add_argument("--out", default="runs/demo", help="output run directory")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    raise AeromapError("the end-to-end demo is not built yet (issue: end to end); see README for what works")
