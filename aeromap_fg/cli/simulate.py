"""``aeromap-fg simulate``: write synthetic sites and flights from a preset (aeromap_fg/configs/sim/) or YAML."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate synthetic sites and UAV flights with exact ground truth",
        description="Writes OUT/sites/NAME/ (site directories + truth/) and OUT/flights/NAME/ (flight directories).",
    )
    p.add_argument("--config", default="default", help="preset name (tiny, default, terra3d, naip_nd, lowalt: aeromap_fg/configs/sim/) or a YAML file")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--seed", type=int, default=None, help="random seed (overrides the config's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.sim import simulate

    result = simulate(args.config, args.out, seed=args.seed, progress=not args.no_progress)
    for name, path in result.sites.items():
        print(f"site   {name}: {path}")
    for name, path in result.flights.items():
        s = result.stats.get(name, {})
        print(f"flight {name}: {path}  ({s.get('length_m', 0):.0f} m, {s.get('n_frames', 0)} frames, "
              f"{s.get('n_vo_frames', 0)} vo frames)")
    return 0
