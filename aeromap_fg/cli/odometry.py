"""``aeromap-fg odometry``: write an odometry source's increments (TUM + covariance sidecar)."""

from __future__ import annotations

import argparse

from aeromap_fg.cli import plugin_names
from aeromap_fg.plugins import ODOMETRY


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("odometry", help="generate odometry (ref-odom from a reference, orb-vo on a flight)")
    p.add_argument("source", metavar=plugin_names(ODOMETRY, exclude=("file",)), help="odometry source")
    p.add_argument("--gt", help="reference trajectory (TUM) for ref-odom")
    p.add_argument("--seed", type=int, default=None, help="noise seed (ref-odom, default 0)")
    p.add_argument("--rate", type=float, default=None, help="resample the reference to this rate (Hz) first")
    p.add_argument("--alpha", type=float, nargs=4, default=None, metavar=("A1", "A2", "A3", "A4"),
                   help="noise coefficients a1 rad/rad, a2 rad/m, a3 m/m, a4 m/rad (default: the paper's)")
    p.add_argument("--beta-p", type=float, default=None,
                   help="position noise floor, m (default 0.05; per sqrt(s) under ref-odom's density model, else per step)")
    p.add_argument("--beta-r-deg", type=float, default=None,
                   help="rotation noise floor, deg (default 0.5; per sqrt(s) or per step, as --beta-p)")
    p.add_argument("--flight", help="flight directory (orb-vo)")
    p.add_argument("--out", required=True, help="output TUM file; covariances go to <stem>.cov.csv beside it")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import logging

    from aeromap_fg.stages import odometry

    if args.source == "ref-odom":
        options = {"gt": args.gt, "seed": args.seed if args.seed is not None else 0, "rate": args.rate, "beta_p": args.beta_p,
                   "beta_R_deg": args.beta_r_deg, "alpha": tuple(args.alpha) if args.alpha else None}
    else:
        options = {"flight": args.flight}
    tum, side = odometry.main(args.source, args.out, **options)
    logging.info("wrote %s (+ %s)", tum, side)
    return 0
