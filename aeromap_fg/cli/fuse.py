"""``aeromap-fg fuse``: fuse a measurements CSV with odometry through one estimator into a run directory."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("fuse", help="fuse pose measurements and odometry (ekf, fixed-lag, isam2)")
    p.add_argument("--odometry", required=True, choices=["ref-odom", "file", "orb-vo"], help="odometry source")
    p.add_argument("--gt", help="reference trajectory (TUM): ref-odom input; also initial pose and NEES")
    p.add_argument("--seed", type=int, default=0, help="ref-odom noise seed")
    p.add_argument("--rate", type=float, default=None, help="ref-odom: resample the reference to this rate (Hz)")
    p.add_argument("--odom", help="odometry trajectory file (file source): TUM, KITTI or EuRoC")
    p.add_argument("--odom-format", default="auto", choices=["auto", "tum", "kitti", "euroc"])
    p.add_argument("--odom-times", help="times file for a KITTI odometry file")
    p.add_argument("--flight", help="flight directory (orb-vo; recorded in run.json)")
    p.add_argument("--measurements", required=True, help="measurements CSV (docs/formats.md)")
    p.add_argument("--estimator", required=True, help="ekf, fixed-lag, isam2 or a plug-in name")
    p.add_argument("--lag", type=float, default=None, help="fixed-lag window in seconds (overrides the config)")
    p.add_argument("--config", default=None, help="backend preset name (configs/backend/) or YAML path")
    p.add_argument("--init", choices=["auto", "gt", "odom", "measurement"], default="auto",
                   help="initial pose: gt at the first odometry time, the odometry file's first pose, or the first measurement")
    p.add_argument("--out", required=True, help="run directory to write")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import logging
    import sys
    from pathlib import Path

    import numpy as np

    from aeromap_fg.backend import fuse, make_estimator
    from aeromap_fg.backend.config import load_backend_config, to_dict
    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.errors import InputError
    from aeromap_fg.io.measurements import read_measurements
    from aeromap_fg.io.trajectory import read_tum
    from aeromap_fg.odometry import make_odometry
    from aeromap_fg.pipeline.rundir import write_run_dir
    from aeromap_fg.types import Estimate

    out = Path(args.out)
    overrides = {"fixed_lag": {"lag_s": args.lag}} if args.lag is not None else {}
    config = load_backend_config(args.config, overrides)
    gt = read_tum(args.gt) if args.gt else None
    measurements = read_measurements(args.measurements)
    inputs = [Path(args.measurements)] + ([Path(args.gt)] if args.gt else [])
    odom_cfg: dict
    first_pose = None
    if args.odometry == "ref-odom":
        if gt is None:
            raise InputError("--odometry ref-odom needs --gt")
        odom_cfg = {"gt": args.gt, "seed": args.seed, "rate": args.rate}
        source = make_odometry("ref-odom", gt=gt, seed=args.seed, rate=args.rate)
    elif args.odometry == "file":
        if not args.odom:
            raise InputError("--odometry file needs --odom FILE")
        odom_cfg = {"path": args.odom, "format": args.odom_format, "times": args.odom_times}
        source = make_odometry("file", **odom_cfg)
        first_pose = source.first_pose
        inputs.append(Path(args.odom))
        if source.sidecar is not None:
            inputs.append(source.sidecar)
        if args.odom_times:
            inputs.append(Path(args.odom_times))
    else:
        if not args.flight:
            raise InputError("--odometry orb-vo needs --flight DIR")
        odom_cfg = {"flight": args.flight}
        source = make_odometry("orb-vo", flight=args.flight)
        first_pose = getattr(source, "first_pose", None)
    steps = source.steps()
    if not steps:
        raise InputError("the odometry source produced no steps")
    t0 = steps[0].t_from
    init = args.init
    if init == "auto":
        init = "gt" if gt is not None else "odom" if first_pose is not None else "measurement"
    if init == "gt":
        if gt is None:
            raise InputError("--init gt needs --gt")
        T0, inside = interpolate_poses(gt.timestamps, gt.poses, np.array([t0]))
        if not inside[0]:
            raise InputError(f"the odometry starts at t={t0}, outside the reference trajectory")
        T0 = T0[0]
    elif init == "odom":
        if first_pose is None:
            raise InputError("--init odom needs an odometry file")
        T0 = first_pose
    else:
        if not measurements:
            raise InputError("--init measurement: no successful measurement")
        T0 = measurements[0].T_world_body
    estimator = make_estimator(args.estimator, config)
    result = fuse(measurements, steps, estimator, Estimate(t0, T0), gt=gt, progress=sys.stderr.isatty())
    inputs_by_role = {"measurements": args.measurements, "gt": args.gt}
    for extra in inputs[2 if args.gt else 1:]:
        inputs_by_role[f"odometry:{extra.name}"] = extra
    write_run_dir(out, label=args.estimator, result=result, estimator=estimator, gt=args.gt, measurements=args.measurements,
                  flight=Path(args.flight).name if args.flight else None, inputs=inputs_by_role,
                  config={"estimator": args.estimator, "odometry": {"source": args.odometry, **odom_cfg}, "init": init,
                          "backend": to_dict(config)},
                  extra={"odometry": args.odometry})
    s = result.stats
    logging.info("%s: %d accepted, %d rejected, %d dropped late; update %.3f ms mean; wrote %s",
                 args.estimator, s["accepted"], s["rejected"], s["dropped_late"], s["update_ms"]["mean"] or 0.0, out)
    return 0
