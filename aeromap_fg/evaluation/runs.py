"""Evaluate a tree of run directories (written by ``aeromap-fg fuse``) flight by flight.

A run directory holds ``run.json`` (at least ``estimator``, ``flight`` and ``gt``: the
reference TUM file, relative to the run directory or absolute, or null), ``causal.tum``,
``smoothed.tum``, ``stats.json`` and ``config.yaml``; optional ``causal_cov.csv`` /
``smoothed_cov.csv`` hold per-pose covariances (see docs/formats.md). Runs are found
recursively. Each run contributes the methods ``<estimator>/causal`` and
``<estimator>/smoothed`` (the latter only when it exists and differs from the causal
output, as for a filter).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.evaluation.evaluator import MethodEvaluation, evaluate_detailed
from aeromap_fg.evaluation.events import update_events
from aeromap_fg.io.files import safe_name
from aeromap_fg.io.outdir import atomic_output_dir, check_output_dir
from aeromap_fg.io.rundir import read_run_info, read_run_outputs, read_stats, run_gt_path
from aeromap_fg.io.trajectory import Trajectory, read_tum

logger = logging.getLogger(__name__)

@dataclass
class Run:
    """One run directory, loaded."""

    path: Path
    estimator: str
    flight: str
    gt_path: Path
    trajectories: dict[str, Trajectory]  # method name -> trajectory
    covariances: dict[str, np.ndarray] = field(default_factory=dict)
    updates: dict[str, np.ndarray] | None = None  # {"accepted", "rejected", "late": times} (evaluation.events)


def find_runs(root: str | Path) -> list[Path]:
    """Every directory under ``root`` (itself included) holding a ``run.json``, sorted."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise InputError(f"runs directory {root} is a file, not a directory")
    if not root.is_dir():
        raise InputError(f"runs directory not found: {root}")
    # hidden folders are skipped: ``.NAME.tmp-*`` is a run being written (aeromap_fg.io.outdir)
    runs = sorted(p.parent for p in root.rglob("run.json")
                  if not any(part.startswith(".") for part in p.parent.relative_to(root).parts))
    if not runs:
        raise InputError(f"{root}: no run directory (a folder with run.json) found")
    return runs


def _update_times(entries) -> np.ndarray:
    """Times from a list of numbers or of dicts carrying 't' / 't_capture' / 'time'."""
    times = []
    for e in entries or []:
        if isinstance(e, dict):
            e = next((e[k] for k in ("t", "t_capture", "time") if k in e), None)
        if isinstance(e, (int, float)) and np.isfinite(e):
            times.append(float(e))
    return np.asarray(times, dtype=float)


def read_updates(stats_path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """Accepted / rejected map-update times from ``stats.json`` (top level or under ``updates``)."""
    stats = read_stats(stats_path)
    if stats is None:
        return None
    block = stats.get("updates") if isinstance(stats.get("updates"), dict) else stats
    acc, rej = block.get("accepted"), block.get("rejected")
    if not isinstance(acc, list) and not isinstance(rej, list):
        return None
    ta = _update_times(acc if isinstance(acc, list) else [])
    tr = _update_times(rej if isinstance(rej, list) else [])
    times = np.concatenate([ta, tr])
    flags = np.concatenate([np.ones(ta.size, bool), np.zeros(tr.size, bool)])
    order = np.argsort(times, kind="stable")
    return times[order], flags[order]


def load_run(path: str | Path) -> Run:
    """Read one run directory (:mod:`aeromap_fg.io.rundir`); raises InputError on missing or malformed files."""
    path = Path(path)
    meta = read_run_info(path)
    gt_path = run_gt_path(path, meta)
    if gt_path is None:
        raise InputError(f"{path / 'run.json'}: no ground truth ('gt' is null)")
    flight = meta.get("flight") or gt_path.resolve().parent.name or gt_path.stem
    trajectories, covariances = {}, {}
    for output in read_run_outputs(path):
        traj = output.trajectory
        name = f"{meta['estimator']}/{output.name}"
        causal = trajectories.get(f"{meta['estimator']}/causal")
        if output.name == "smoothed" and causal is not None:
            if len(causal) == len(traj) and np.allclose(causal.timestamps, traj.timestamps) and np.allclose(causal.poses, traj.poses):
                continue  # a filter: the "smoothed" output is its causal one
        trajectories[name] = traj
        if output.covariances is not None:
            t_cov, cov = output.covariances
            covariances[name] = _expand_covariances(t_cov, cov, traj.timestamps, output.covariance_file,
                                                    f"{output.name}.tum")
    if not trajectories:
        raise InputError(f"{path}: neither causal.tum nor smoothed.tum")
    return Run(path=path, estimator=meta["estimator"], flight=str(flight), gt_path=gt_path,
               trajectories=trajectories, covariances=covariances, updates=update_events(path / "stats.json"))


def _expand_covariances(t_cov: np.ndarray, cov: np.ndarray, t_traj: np.ndarray, cov_file: Path, traj_name: str) -> np.ndarray:
    """Covariances at (a subset of) the trajectory's times -> (N, 6, 6), NaN where none is given.

    Estimators record marginals every so often (computing one per 30 Hz pose is costly);
    the NEES is then taken over the poses that have one.
    """
    idx = np.searchsorted(t_traj, t_cov)
    idx = np.clip(idx, 0, len(t_traj) - 1)
    left = np.clip(idx - 1, 0, len(t_traj) - 1)
    idx = np.where(np.abs(t_traj[left] - t_cov) < np.abs(t_traj[idx] - t_cov), left, idx)
    if len(t_cov) and np.max(np.abs(t_traj[idx] - t_cov)) > 1e-6:
        raise InputError(f"{cov_file}: timestamps are not times of {traj_name}")
    full = np.full((len(t_traj), 6, 6), np.nan)
    full[idx] = cov
    return full


def evaluate_runs(root: str | Path, out_dir: str | Path, *, align: str = "none", lengths, success_m: float = 50.0,
                  site=None, plots: bool = True, force: bool = True, figures=None, **options) -> dict:
    """Evaluate every run under ``root``; writes per-flight reports and the pooled table.

    Returns the ``metrics.json`` content: ``{"settings", "methods": pooled per method,
    "flights": {flight: {method: summary}}}``. ``out_dir`` is written atomically and
    replaced as a whole (no figure of an earlier evaluation survives); ``force=False``
    refuses an existing non-empty one.
    """
    from aeromap_fg.evaluation.report import METRICS_VERSION, aggregate, write_pooled_report, write_report
    from aeromap_fg.evaluation.style import assign
    from aeromap_fg.evaluation.tables import dump_json, summary_rows, write_tables

    check_output_dir(out_dir, force=force, what="evaluation directory")
    runs = []
    for p in find_runs(root):
        try:
            runs.append(load_run(p))
        except InputError as exc:
            if "'gt' is null" in str(exc):
                logger.warning("skipping %s: no ground truth", p)
                continue
            raise
    if not runs:
        raise InputError(f"{root}: no run has a ground truth to evaluate against")
    flights: dict[str, list[Run]] = {}
    for run in runs:
        flights.setdefault(run.flight, []).append(run)
    settings = {"align": align, "lengths_m": [float(x) for x in lengths], "success_m": float(success_m),
                "runs_dir": str(root), **{k: v for k, v in options.items() if k != "covariances"}}
    with atomic_output_dir(out_dir, force=force, what="evaluation directory") as out:
        per_flight: dict[str, dict[str, MethodEvaluation]] = {}
        styles = assign(n for r in runs for n in r.trajectories)  # one colour per method in every figure of the run
        for flight, fruns in sorted(flights.items()):
            gt_files = {r.gt_path.resolve() for r in fruns}
            if len(gt_files) > 1:
                raise InputError(f"flight {flight!r}: runs name different ground truths ({', '.join(map(str, sorted(gt_files)))})")
            gt = read_tum(fruns[0].gt_path)
            estimates, covs, updates, origin = {}, {}, {}, {}
            for run in fruns:
                for name, traj in run.trajectories.items():
                    if name in estimates:
                        raise InputError(f"flight {flight!r}: method {name!r} twice ({origin[name]} and {run.path})")
                    estimates[name], origin[name] = traj, run.path
                    if name in run.covariances:
                        covs[name] = run.covariances[name]
                    if run.updates is not None:
                        updates[name] = run.updates
            results = evaluate_detailed(gt, estimates, align, lengths, success_m, covariances=covs, **options)
            per_flight[flight] = results
            write_report(out / "flights" / safe_name(flight), results, lengths=lengths, settings={**settings, "flight": flight},
                         site=site, updates=updates, plots=plots, title=flight, figures=figures, styles=styles)
        pooled = aggregate(per_flight, lengths, success_m)
        flights_summary = {f: {n: r.summary for n, r in res.items()} for f, res in per_flight.items()}
        metrics = {"version": METRICS_VERSION, "settings": settings, "methods": pooled, "flights": flights_summary}
        dump_json(metrics, out / "metrics.json")
        n_f = len(per_flight)
        write_tables(summary_rows(pooled, lengths), out / "table", title=f"All flights ({n_f}), pooled",
                     note=f"Pooled over every pose and every RPE pair of {n_f} flight(s); 3D statistics over poses "
                          f"with error < {success_m:g} m.")
        rows = [row for f, res in flights_summary.items() for row in summary_rows(res, lengths, flight=f)]
        write_tables(rows, out / "per_flight", title="Per flight")
        write_pooled_report(out, metrics, lengths=lengths, per_flight=per_flight, figures=figures, styles=styles,
                            plots=plots, flight_pages={f: f"flights/{safe_name(f)}/report.html" for f in per_flight})
    return metrics
