"""Trajectory evaluation on top of evo: 3D error, success rate, RPE vs length, KITTI drift, NEES.

Main entry points::

    from aeromap_fg.evaluation import evaluate, load_trajectory
    gt = load_trajectory("gt.tum")
    metrics = evaluate(gt, {"isam2": load_trajectory("smoothed.tum")}, align="none")
    metrics["isam2"]["ape"]["rmse"], metrics["isam2"]["success_rate"], metrics["isam2"]["rpe"]["500"]

Tables: :mod:`aeromap_fg.evaluation.tables`; figures: :mod:`aeromap_fg.evaluation.plots` in the
visual grammar of :mod:`aeromap_fg.evaluation.style`; directory reports (with report.html):
:func:`write_report`; many run directories: :func:`evaluate_runs`; the CLI's one entry point:
:func:`aeromap_fg.evaluation.entry.evaluate_to_dir`.
"""

from aeromap_fg.evaluation.evaluator import (
    ALIGNMENTS,
    DEFAULT_LENGTHS,
    MethodEvaluation,
    evaluate,
    evaluate_detailed,
)
from aeromap_fg.evaluation.kitti_drift import KITTI_LENGTHS, kitti_drift
from aeromap_fg.evaluation.loading import associate, load_trajectory, read_covariances, write_covariances
from aeromap_fg.evaluation.metrics import error_statistics, nees, rpe_at_length, rpe_pairs
from aeromap_fg.evaluation.plots import (
    plot_altitude,
    plot_causal_vs_smoothed,
    plot_error_map,
    plot_error_vs_distance,
    plot_nees,
    plot_rpe_boxes,
    plot_rpe_lines,
    plot_rpe_vs_length,
    plot_smoothing_gain,
    plot_trajectories,
)
from aeromap_fg.evaluation.report import FigureOptions, aggregate, render_metrics, write_pooled_report, write_report
from aeromap_fg.evaluation.runs import evaluate_runs, find_runs, load_run
from aeromap_fg.evaluation.tables import summary_rows, to_latex, to_markdown, write_latex, write_tables

__all__ = [
    "ALIGNMENTS", "DEFAULT_LENGTHS", "FigureOptions", "KITTI_LENGTHS", "MethodEvaluation", "aggregate", "associate", "error_statistics",
    "evaluate", "evaluate_detailed", "evaluate_runs", "find_runs", "kitti_drift", "load_run", "load_trajectory",
    "nees", "plot_altitude", "plot_causal_vs_smoothed", "plot_error_map", "plot_error_vs_distance", "plot_nees",
    "plot_rpe_boxes", "plot_rpe_lines", "plot_rpe_vs_length", "plot_smoothing_gain", "plot_trajectories",
    "read_covariances", "render_metrics", "rpe_at_length", "rpe_pairs", "summary_rows", "to_latex", "to_markdown",
    "write_covariances", "write_latex", "write_pooled_report", "write_report", "write_tables",
]
