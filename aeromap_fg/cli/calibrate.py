"""``aeromap-fg calibrate``: fit the PnP covariance scale from NEES on a calibration flight."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("calibrate", help="fit the measurement covariance scale from NEES against ground truth")
    p.add_argument("--measurements", required=True, help="measurements CSV of a calibration flight")
    p.add_argument("--gt", required=True, help="its ground-truth trajectory (TUM)")
    p.add_argument("--floor-pos-m", type=float, default=0.0, help="position std floor added to every measurement")
    p.add_argument("--floor-rot-deg", type=float, default=0.0, help="rotation std floor added to every measurement")
    p.add_argument("--out", help="write a backend config preset (YAML) with the fitted measurement noise")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import yaml

    from aeromap_fg.backend.consistency import fit_covariance_scale
    from aeromap_fg.io.measurements import read_measurements
    from aeromap_fg.io.trajectory import read_tum

    meas = read_measurements(args.measurements)
    gt = read_tum(args.gt)
    fit = fit_covariance_scale(meas, gt, args.floor_rot_deg, args.floor_pos_m, outlier_nees=100.0)
    print(json.dumps(fit, indent=2))
    if args.out:
        preset = {"measurement": {"cov_scale": round(fit["cov_scale"], 6), "floor_rot_deg": args.floor_rot_deg,
                                  "floor_pos_m": args.floor_pos_m}}
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(f"# aeromap-fg calibrate --measurements {args.measurements} --gt {args.gt}\n"
                       f"# ANEES {fit['anees_before']:.3g} -> {fit['anees_after']:.3g} on {fit['n']} measurements\n"
                       + yaml.safe_dump(preset, sort_keys=False))
    return 0
