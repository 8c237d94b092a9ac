"""``aeromap-fg odometry``: write an odometry source's increments (TUM + covariance sidecar)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("odometry", help="generate odometry (ref-odom from a reference, orb-vo on a flight)")
    p.add_argument("source", choices=["ref-odom", "orb-vo"], help="odometry source")
    p.add_argument("--gt", help="reference trajectory (TUM) for ref-odom")
    p.add_argument("--seed", type=int, default=0, help="noise seed (ref-odom)")
    p.add_argument("--rate", type=float, default=None, help="resample the reference to this rate (Hz) first")
    p.add_argument("--alpha", type=float, nargs=4, default=None, metavar=("A1", "A2", "A3", "A4"),
                   help="noise coefficients a1 rad/rad, a2 rad/m, a3 m/m, a4 m/rad (default: the paper's)")
    p.add_argument("--beta-p", type=float, default=None, help="position noise floor per step, m (default 0.05)")
    p.add_argument("--beta-r-deg", type=float, default=None, help="rotation noise floor per step, deg (default 0.5)")
    p.add_argument("--flight", help="flight directory (orb-vo)")
    p.add_argument("--out", required=True, help="output TUM file; covariances go to <stem>.cov.csv beside it")
    p.set_defaults(handler=run)


def build_source(args: argparse.Namespace):
    """The odometry source the arguments describe."""
    from aeromap_fg.errors import InputError
    from aeromap_fg.odometry import make_odometry

    if args.source == "ref-odom":
        if not args.gt:
            raise InputError("ref-odom needs --gt (the reference trajectory)")
        cfg = {"gt": args.gt, "seed": args.seed, "rate": args.rate}
        if getattr(args, "alpha", None):
            cfg["alpha"] = tuple(args.alpha)
        if getattr(args, "beta_p", None) is not None:
            cfg["beta_p"] = args.beta_p
        if getattr(args, "beta_r_deg", None) is not None:
            cfg["beta_R_deg"] = args.beta_r_deg
        return make_odometry("ref-odom", **cfg), cfg
    if not args.flight:
        raise InputError("orb-vo needs --flight (a flight directory)")
    cfg = {"flight": args.flight}
    return make_odometry("orb-vo", **cfg), cfg


def run(args: argparse.Namespace) -> int:
    import logging

    import numpy as np

    from aeromap_fg.odometry import write_odometry

    source, cfg = build_source(args)
    steps = source.steps()
    if args.source == "ref-odom":
        T0 = source.reference.poses[0]
    else:
        T0 = source.first_pose
    header = f"aeromap-fg odometry {args.source} " + " ".join(f"{k}={v}" for k, v in cfg.items())
    tum, side = write_odometry(args.out, steps, np.asarray(T0), header=header)
    logging.info("wrote %d increments: %s (+ %s)", len(steps), tum, side)
    return 0
