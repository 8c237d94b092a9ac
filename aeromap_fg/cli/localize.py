"""``aeromap-fg localize``: the front end over a flight, one measurement row per frame."""

from __future__ import annotations

import argparse

from aeromap_fg.cli import plugin_names
from aeromap_fg.plugins import ADAPTERS, MATCHERS, POSE_SOLVERS


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "localize",
        help="register every N-th frame of a flight against its site: a measurements CSV of body poses",
        description=(
            "Each frame's map tile is centred at a coarse prior: the flight's reference pose (gt.tum, or gnss.csv for an imported flight) at the "
            "frame time plus a seeded random horizontal error of --prior-sigma metres per axis and a heading "
            "error of --heading-sigma degrees. Failed frames keep their timestamp and give the reason in 'status' "
            "(an unreadable or truncated image: 'unreadable_image', with a warning; the flight goes on). "
            "Refused before any work: a sigma that is not a finite number >= 0, --every or --limit below 1. "
            "t_arrival = capture + --latency."
        ),
    )
    p.add_argument("--flight", required=True, metavar="FLIGHT", help="flight directory")
    p.add_argument("--site", metavar="SITE", help="site directory (default: the one named in flight.yaml)")
    p.add_argument("--config", default="default", metavar="PRESET|YAML", help="front-end preset (aeromap_fg/configs/frontend/) or a YAML file")
    p.add_argument("--matcher", metavar=plugin_names(MATCHERS), help="matcher (default: the preset's)")
    p.add_argument("--adapter", metavar=plugin_names(ADAPTERS), help="scale-yaw adapter (none: the prior heading)")
    p.add_argument("--no-osm-mask", action="store_true", help="keep matches on OSM buildings (the no-mask baseline)")
    p.add_argument("--pose-solver", "--baseline", dest="pose_solver", metavar=plugin_names(POSE_SOLVERS),
                   help="pose solver (default: the preset's, dem-pnp); homography and footprint-pnp are the single-frame baselines")
    p.add_argument("--prior-sigma", type=float, default=20.0, metavar="METRES", help="horizontal prior error per axis (default 20)")
    p.add_argument("--heading-sigma", type=float, default=5.0, metavar="DEG", help="prior heading error (default 5)")
    p.add_argument("--no-heading", action="store_true", help="withhold every heading: the adapter's yaw or north-up, then the yaw check")
    p.add_argument("--every", type=int, default=1, metavar="N", help="use every N-th camera frame (default 1)")
    p.add_argument("--limit", type=int, metavar="K", help="stop after K frames (K >= 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the prior errors (default 0)")
    p.add_argument("--latency", default="measured", help="'measured' (front-end wall time, default) or seconds capture -> arrival")
    p.add_argument("--out", required=True, metavar="measurements.csv", help="output CSV (a .yaml with the resolved config beside it)")
    p.set_defaults(handler=run)


def frontend_overrides(args: argparse.Namespace) -> dict:
    """Front-end config keys the command-line flags set."""
    overrides = {k: v for k, v in (("matcher", args.matcher), ("adapter", args.adapter), ("pose_solver", args.pose_solver)) if v}
    if args.no_osm_mask:
        overrides["osm_mask"] = False
    if args.no_heading:
        overrides["no_heading"] = True
    return overrides


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.io.measurements import read_measurements
    from aeromap_fg.stages import localize

    path = localize.main(args.site, args.flight, args.out, frontend=args.config, overrides=frontend_overrides(args),
                         prior_sigma_m=args.prior_sigma, heading_sigma_deg=args.heading_sigma, seed=args.seed,
                         every=args.every, limit=args.limit, latency=args.latency)
    rows = read_measurements(path, include_failed=True)
    statuses: dict[str, int] = {}
    for m in rows:
        statuses[m.status] = statuses.get(m.status, 0) + 1
    print(f"{statuses.get('ok', 0)}/{len(rows)} frames localized -> {path} ({', '.join(f'{k}: {v}' for k, v in sorted(statuses.items()))})")
    return 0
