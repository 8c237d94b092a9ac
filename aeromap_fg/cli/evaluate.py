"""``aeromap-fg evaluate``: compare estimated trajectories with ground truth (metrics, tables, plots).

Two modes:
  aeromap-fg evaluate --gt GT --est NAME=PATH [NAME=PATH ...] --out DIR
  aeromap-fg evaluate --runs RUNS_DIR --out DIR   (every run directory below RUNS_DIR)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from aeromap_fg.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "evaluate", help="APE, success rate, RPE vs length, KITTI drift, NEES; tables and plots",
        description="Evaluate estimated trajectories against ground truth. Writes DIR/metrics.json, "
                    "DIR/table.{md,csv,json} and figures (PNG and PDF).")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--gt", help="ground-truth trajectory file")
    src.add_argument("--runs", metavar="RUNS_DIR", help="evaluate every run directory (with run.json) below RUNS_DIR")
    p.add_argument("--est", nargs="+", metavar="NAME=PATH", default=[], help="estimated trajectories (with --gt)")
    p.add_argument("--format", default="tum", help="tum (default), kitti (no timestamps: by index) or euroc "
                                                 "(ground truth in EuRoC csv, estimates TUM)")
    p.add_argument("--gt-times", help="KITTI times.txt for the ground truth and estimates (optional)")
    p.add_argument("--cov", nargs="+", metavar="NAME=PATH", default=[],
                   help="per-pose covariance CSV (t,cov_00..cov_55) of an estimate, for NEES")
    p.add_argument("--updates", nargs="+", metavar="NAME=STATS_JSON", default=[],
                   help="stats.json of an estimate with 'accepted'/'rejected' map-update times, marked in error_vs_distance")
    p.add_argument("--align", default="none", help="none (default; both in the map frame), se3 or sim3 (Umeyama)")
    p.add_argument("--lengths", default="100,200,500,1000,1500,2000", help="RPE segment lengths, metres (comma list)")
    p.add_argument("--success-m", type=float, default=50.0, help="success threshold on the 3D error, metres")
    p.add_argument("--t-max-diff", type=float, default=0.01, help="max timestamp difference for association, s")
    p.add_argument("--pairs-from", default="reference", choices=["reference", "estimate"],
                   help="whose travelled distance defines RPE segments (default: reference)")
    p.add_argument("--site", help="site directory: draw trajectories over its satellite image")
    p.add_argument("--plane", choices=["auto", "xy", "xz"], default="auto",
                   help="axes of the trajectory plot: xy (site E, N), xz (camera-frame data); auto: xz for kitti")
    p.add_argument("--no-plots", action="store_true", help="write metrics and tables only")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(handler=run)


def parse_named(items: list[str], what: str) -> dict[str, str]:
    """``["a=x.tum", "b=y.tum"]`` -> ``{"a": "x.tum", "b": "y.tum"}``; InputError if malformed."""
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name.strip() or not path.strip():
            raise InputError(f"{what} must be NAME=PATH, got {item!r}")
        if name in out:
            raise InputError(f"{what} name {name!r} given twice")
        out[name.strip()] = path.strip()
    return out


def parse_lengths(text: str) -> list[float]:
    try:
        lengths = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--lengths must be a comma-separated list of metres, got {text!r}") from None
    if not lengths or any(not x > 0 for x in lengths):
        raise InputError(f"--lengths must hold positive numbers, got {text!r}")
    return lengths


def _load_site(path: str | None):
    if path is None:
        return None
    try:
        from aeromap_fg.site import load_site
    except ImportError as exc:
        raise InputError(f"--site needs the site module (aeromap_fg.site): {exc}") from None
    return load_site(path)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from aeromap_fg.evaluation.evaluator import ALIGNMENTS, evaluate_detailed
    from aeromap_fg.evaluation.loading import FORMATS, associate, load_trajectory, read_covariances
    from aeromap_fg.evaluation.report import write_report
    from aeromap_fg.evaluation.runs import evaluate_runs, read_updates

    if args.align not in ALIGNMENTS:
        raise InputError(f"unknown --align {args.align!r} (choose from {', '.join(ALIGNMENTS)})")
    if args.format not in FORMATS:
        raise InputError(f"unknown --format {args.format!r} (choose from {', '.join(FORMATS)})")
    if not args.success_m > 0:
        raise InputError(f"--success-m must be positive, got {args.success_m}")
    lengths = parse_lengths(args.lengths)
    options = {"max_diff": args.t_max_diff, "pairs_from": args.pairs_from}
    site = _load_site(args.site)

    if args.runs:
        if args.est or args.cov or args.updates:
            raise InputError("--est/--cov/--updates go with --gt, not with --runs")
        metrics = evaluate_runs(args.runs, args.out, align=args.align, lengths=lengths, success_m=args.success_m,
                                site=site, plots=not args.no_plots, **options)
        _print_summary(metrics["methods"], lengths, f"{len(metrics['flights'])} flight(s)")
        print(f"wrote {args.out}/metrics.json, table.md, per_flight.md"
              + ("" if args.no_plots else ", rpe_vs_length.png and flights/*/"))
        return 0

    if not args.est:
        raise InputError("--gt needs at least one --est NAME=PATH")
    est_paths = parse_named(args.est, "--est")
    cov_paths = parse_named(args.cov, "--cov")
    upd_paths = parse_named(args.updates, "--updates")
    for flag, named in (("--cov", cov_paths), ("--updates", upd_paths)):
        unknown = set(named) - set(est_paths)
        if unknown:
            raise InputError(f"{flag} names no --est: {', '.join(sorted(unknown))}")
    updates = {}
    for name, path in upd_paths.items():
        if not Path(path).is_file():
            raise InputError(f"--updates {name}: file not found: {path}")
        found = read_updates(Path(path))
        if found is None:
            raise InputError(f"{path}: no 'accepted'/'rejected' update lists")
        updates[name] = found
    gt = load_trajectory(args.gt, args.format, role="gt", times=args.gt_times)
    estimates = {n: load_trajectory(p, args.format, role="estimate", times=args.gt_times) for n, p in est_paths.items()}
    covariances = {}
    for name, path in cov_paths.items():
        t_cov, cov = read_covariances(path)
        est = estimates[name]
        # Covariances follow their estimate's poses by timestamp.
        ids = associate(type(est)(timestamps=t_cov, poses=np.tile(np.eye(4), (len(t_cov), 1, 1))), est,
                        max_diff=args.t_max_diff, name=f"--cov {name}")
        full = np.full((len(est), 6, 6), np.nan)
        full[ids.est_ids] = cov[ids.gt_ids]
        covariances[name] = full
    results = evaluate_detailed(gt, estimates, args.align, lengths, args.success_m, covariances=covariances, **options)
    settings = {"gt": str(args.gt), "estimates": est_paths, "format": args.format, "align": args.align,
                "lengths_m": lengths, "success_m": args.success_m, **options}
    plane = args.plane if args.plane != "auto" else ("xz" if args.format == "kitti" else "xy")
    write_report(args.out, results, lengths=lengths, settings=settings, site=site, plots=not args.no_plots,
                 plane=plane, updates=updates)
    _print_summary({n: r.summary for n, r in results.items()}, lengths, str(args.gt))
    print(f"wrote {args.out}/metrics.json, table.md" + ("" if args.no_plots else " and figures"))
    return 0


def _print_summary(methods: dict, lengths, what: str) -> None:
    from aeromap_fg.evaluation.tables import summary_rows, to_markdown

    print(f"evaluation against {what}")
    print(to_markdown(summary_rows(methods, lengths)))
