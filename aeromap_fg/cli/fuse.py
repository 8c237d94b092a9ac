"""``aeromap-fg fuse``: fuse a measurements CSV with odometry through one estimator into a run directory."""

from __future__ import annotations

import argparse

from aeromap_fg.cli import plugin_names
from aeromap_fg.plugins import ESTIMATORS, ODOMETRY
from aeromap_fg.stages.fuse import INIT_CHOICES


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("fuse", help="fuse pose measurements and odometry (ekf, fixed-lag, isam2)")
    p.add_argument("--odometry", required=True, metavar=plugin_names(ODOMETRY), help="odometry source")
    p.add_argument("--gt", help="reference trajectory (TUM): ref-odom input; also initial pose and NEES")
    p.add_argument("--seed", type=int, default=0, help="ref-odom noise seed")
    p.add_argument("--rate", type=float, default=None, help="ref-odom / file: resample to this rate (Hz)")
    p.add_argument("--odom", help="odometry trajectory file (file source): TUM, KITTI or EuRoC")
    p.add_argument("--odom-format", default="auto", choices=["auto", "tum", "kitti", "euroc"])
    p.add_argument("--odom-times", help="times file for a KITTI odometry file")
    p.add_argument("--flight", help="flight directory (orb-vo; recorded in run.json)")
    p.add_argument("--measurements", required=True, help="measurements CSV (docs/formats.md)")
    p.add_argument("--estimator", required=True, metavar=plugin_names(ESTIMATORS), help="estimator")
    p.add_argument("--lag", type=float, default=None, help="fixed-lag window in seconds, finite and >= 0 (overrides the config)")
    p.add_argument("--config", default=None, help="backend preset name (aeromap_fg/configs/backend/) or YAML path")
    p.add_argument("--init", choices=INIT_CHOICES, default="auto",
                   help="initial pose: gt at the first odometry time, the odometry file's first pose, or the first measurement")
    p.add_argument("--out", required=True,
                   help="run directory to write; stats.json 'warnings' (also on stderr) says when no measurement lies "
                        "inside the odometry span or none was accepted (the run is odometry only)")
    p.add_argument("--force", action="store_true",
                   help="replace a non-empty --out (as a whole: no file of the earlier run survives)")
    p.set_defaults(handler=run)


#: The flag each built-in odometry source cannot do without.
NEEDS = {"ref-odom": "gt", "file": "odom", "orb-vo": "flight"}


def odometry_options(args: argparse.Namespace) -> dict:
    """The options of the chosen odometry source from the shared arguments."""
    from aeromap_fg.errors import InputError

    flag = NEEDS.get(args.odometry)
    if flag and not getattr(args, flag):
        raise InputError(f"--odometry {args.odometry} needs --{flag}")
    if args.odometry == "ref-odom":
        return {"gt": args.gt, "seed": args.seed, "rate": args.rate}
    if args.odometry == "file":
        return {"path": args.odom, "format": args.odom_format, "times": args.odom_times, "rate": args.rate}
    return {"flight": args.flight}


def run(args: argparse.Namespace) -> int:
    import logging
    import sys
    from pathlib import Path

    from aeromap_fg.stages import fuse, odometry

    odo = odometry.open_source(args.odometry, **odometry_options(args))
    out = fuse.main(args.estimator, args.measurements, odo.steps(), args.out, backend=args.config,
                    overrides={"fixed_lag": {"lag_s": args.lag}} if args.lag is not None else None, gt_path=args.gt,
                    init=args.init, first_pose=odo.first_pose, flight=Path(args.flight).name if args.flight else None,
                    inputs=odo.inputs, config_extra={"odometry": {"source": args.odometry, **odo.options}},
                    progress=sys.stderr.isatty(), force=args.force)
    logging.info("%s: wrote %s", args.estimator, out)
    return 0
