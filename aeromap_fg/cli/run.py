"""``aeromap-fg run``: the online loop on one flight (the estimator's prediction centres each tile)."""

from __future__ import annotations

import argparse

from aeromap_fg.cli import plugin_names
from aeromap_fg.plugins import ADAPTERS, ESTIMATORS, MATCHERS, ODOMETRY


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("run", help="online localization: estimator-predicted tiles, delayed measurements, one estimator")
    p.add_argument("--flight", required=True, help="flight directory")
    p.add_argument("--site", help="site directory (default: the one named in flight.yaml)")
    p.add_argument("--estimator", default="ekf", metavar=plugin_names(ESTIMATORS), help="estimator")
    p.add_argument("--lag", type=float, help="fixed-lag window in seconds (finite, >= 0)")
    p.add_argument("--backend", default="paper", help="backend preset (aeromap_fg/configs/backend/) or YAML")
    p.add_argument("--frontend", default="default", help="front-end preset (aeromap_fg/configs/frontend/) or YAML")
    p.add_argument("--matcher", metavar=plugin_names(MATCHERS), help="override the matcher")
    p.add_argument("--adapter", metavar=plugin_names(ADAPTERS), help="override the scale-yaw adapter")
    p.add_argument("--odometry", default="ref-odom", metavar=plugin_names(ODOMETRY, exclude=("file",)), help="odometry source")
    p.add_argument("--odometry-seed", type=int, default=0)
    p.add_argument("--latency", default="measured", help="'measured' (front-end wall time) or seconds capture -> arrival")
    p.add_argument("--every", type=int, default=1, help="localize every N-th map-update frame (N >= 1); an unreadable image is an unreadable_image row")
    p.add_argument("--wide-search", action="store_true",
                   help="lost mode: when the estimator is lost, a failed frame is searched up to 1 km wide "
                        "(retrieval candidates, then DEM-PnP; docs/online_frontend.md)")
    p.add_argument("--out", required=True, help="run directory to write")
    p.add_argument("--force", action="store_true",
                   help="replace a non-empty --out (as a whole: no file of the earlier run survives)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.errors import InputError
    from aeromap_fg.pipeline.online import OnlineConfig, WideSearchConfig, run_flight_online

    if args.latency == "measured":
        latency = None
    else:
        try:
            latency = float(args.latency)
        except ValueError:
            raise InputError(f"--latency must be 'measured' or seconds, not {args.latency!r}") from None
        if latency < 0:
            raise InputError("--latency must be >= 0")
    front = {k: v for k, v in (("matcher", args.matcher), ("adapter", args.adapter)) if v}
    out = run_flight_online(args.site, args.flight, args.out, estimator=args.estimator, backend=args.backend,
                            backend_overrides={"fixed_lag": {"lag_s": args.lag}} if args.lag is not None else None,
                            frontend=args.frontend, frontend_overrides=front, odometry=args.odometry,
                            odometry_seed=args.odometry_seed, config=OnlineConfig(latency_s=latency, every=args.every,
                                                                                wide=WideSearchConfig(enabled=args.wide_search)),
                            force=args.force)
    print(f"online run written to {out}")
    return 0
