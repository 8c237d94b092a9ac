"""``aeromap-fg evaluate``: compare estimated trajectories with ground truth (metrics, tables, plots).

Three modes:
  aeromap-fg evaluate --gt GT --est NAME=PATH [NAME=PATH ...] --out DIR
  aeromap-fg evaluate --runs RUNS_DIR --out DIR   (every run directory below RUNS_DIR)
  aeromap-fg evaluate --metrics METRICS_JSON --out DIR   (tables and pooled figures again from saved metrics)

Argument parsing only: the work is :func:`aeromap_fg.evaluation.entry.evaluate_to_dir`.
"""

from __future__ import annotations

import argparse

from aeromap_fg.cli._args import parse_lengths, parse_named


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "evaluate", help="APE, success rate, RPE vs length, KITTI drift, NEES; tables and plots",
        description="Evaluate estimated trajectories against ground truth. Writes DIR/metrics.json, "
                    "DIR/table.{md,csv,json,tex}, figures (PNG, PDF and SVG) and DIR/report.html.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--gt", help="ground-truth trajectory file")
    src.add_argument("--runs", metavar="RUNS_DIR", help="evaluate every run directory (with run.json) below RUNS_DIR")
    src.add_argument("--metrics", metavar="METRICS_JSON",
                     help="re-render tables, pooled figures and report.html from a saved metrics.json")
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
    p.add_argument("--methods", help="draw only these methods in figures and table.tex: names or shell patterns, "
                                     "comma-separated (e.g. 'isam2/*,ekf/causal')")
    p.add_argument("--preset", choices=["all", "headline"], default="all",
                   help="methods to draw: all (default) or headline (baselines, the causal filter, smoothed outputs)")
    p.add_argument("--style", choices=["paper", "slides"], default="paper",
                   help="figure size and fonts: paper (3.5 in column, default) or slides")
    p.add_argument("--table-lengths", help="RPE lengths of table.tex, metres (comma list; default: up to four of --lengths)")
    p.add_argument("--x", choices=["distance", "time"], default="distance",
                   help="x axis of the causal-vs-smoothed error figure")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--force", action="store_true",
                   help="replace a non-empty output directory (as a whole: no earlier file survives)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.evaluation.entry import evaluate_to_dir, summary_text
    from aeromap_fg.evaluation.report import FigureOptions

    lengths = parse_lengths(args.lengths)
    figures = FigureOptions(style=args.style, methods=args.methods, preset=args.preset, x=args.x,
                            table_lengths=None if args.table_lengths is None else tuple(parse_lengths(args.table_lengths)),
                            lost_m=args.success_m if args.success_m > 0 else 50.0)
    methods, what = evaluate_to_dir(
        args.out, gt=args.gt, estimates=parse_named(args.est, "--est"), runs=args.runs, metrics=args.metrics,
        fmt=args.format, gt_times=args.gt_times, covariances=parse_named(args.cov, "--cov"),
        updates=parse_named(args.updates, "--updates"), align=args.align, lengths=lengths, success_m=args.success_m,
        max_diff=args.t_max_diff, pairs_from=args.pairs_from, site=args.site, plane=args.plane,
        plots=not args.no_plots, figures=figures, force=args.force)
    print(summary_text(methods, lengths, what))
    wrote = "table.md, table.tex" if args.metrics else "metrics.json, table.md, table.tex"
    print(f"wrote {args.out}/{wrote}" + ("" if args.no_plots else ", figures and report.html"))
    return 0
