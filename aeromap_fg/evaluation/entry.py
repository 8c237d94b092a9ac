"""The one entry point of ``aeromap-fg evaluate``: files, a runs tree or a saved metrics.json in, a report out.

``evaluate_to_dir`` does what the CLI promises, so ``cli/evaluate.py`` only parses::

    evaluate_to_dir(out, gt="gt.tum", estimates={"isam2": "smoothed.tum"})      # files
    evaluate_to_dir(out, runs="runs/")                                           # run directories
    evaluate_to_dir(out, metrics="results/paper_tables/trajectory/metrics.json")             # re-render saved metrics

Returns ``(methods summary {name: summary}, what was evaluated)``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.evaluation.report import FigureOptions


def summary_text(methods: dict[str, dict], lengths, what: str) -> str:
    """The console summary of an evaluation: what was evaluated and the methods' markdown table."""
    from aeromap_fg.evaluation.tables import summary_rows, to_markdown

    return f"evaluation against {what}\n" + to_markdown(summary_rows(methods, lengths))


def load_site_arg(site):
    """``--site``: None, a loaded Site, or a site directory (loaded; InputError if the site module is missing)."""
    if site is None or not isinstance(site, (str, Path)):
        return site
    try:
        from aeromap_fg.site import load_site
    except ImportError as exc:
        raise InputError(f"--site needs the site module (aeromap_fg.site): {exc}") from None
    return load_site(site)


def read_events(stats_path: str | Path) -> dict[str, np.ndarray]:
    """Accepted, rejected and late measurement times from a ``--updates`` ``stats.json`` (InputError if none)."""
    from aeromap_fg.evaluation.events import update_events

    path = Path(stats_path)
    if not path.is_file():
        raise InputError(f"--updates: file not found: {path}")
    found = update_events(path)
    if found is None:
        raise InputError(f"{path}: no 'accepted'/'rejected' update lists")
    return found


def _check_named(estimates: dict, covariances: dict, updates: dict) -> None:
    for flag, named in (("--cov", covariances), ("--updates", updates)):
        unknown = set(named) - set(estimates)
        if unknown:
            raise InputError(f"{flag} names no --est: {', '.join(sorted(unknown))}")


def evaluate_to_dir(
    out_dir: str | Path,
    *,
    gt: str | None = None,
    estimates: dict[str, str] | None = None,
    runs: str | None = None,
    metrics: str | None = None,
    fmt: str = "tum",
    gt_times: str | None = None,
    covariances: dict[str, str] | None = None,
    updates: dict[str, str] | None = None,
    align: str = "none",
    lengths=(100.0, 200.0, 500.0, 1000.0, 1500.0, 2000.0),
    success_m: float = 50.0,
    max_diff: float = 0.01,
    pairs_from: str = "reference",
    site=None,  # a Site or a site directory
    plane: str = "auto",
    plots: bool = True,
    figures: FigureOptions | None = None,
    force: bool = True,
) -> tuple[dict[str, dict], str]:
    """Evaluate and write the report (metrics.json, tables, figures, report.html) into ``out_dir``.

    From files or runs, ``out_dir`` is written atomically and replaced as a whole (no file
    of an earlier evaluation survives); ``force=False`` refuses a non-empty one.
    """
    from aeromap_fg.evaluation.evaluator import ALIGNMENTS
    from aeromap_fg.evaluation.loading import FORMATS
    from aeromap_fg.io.outdir import atomic_output_dir, check_output_dir

    figures = figures or FigureOptions()
    if gt is not None and not estimates:
        raise InputError("--gt needs at least one --est NAME=PATH")
    if sum(x is not None for x in (gt, runs, metrics)) != 1:
        raise InputError("give exactly one of --gt, --runs, --metrics")
    if metrics is not None:
        from aeromap_fg.evaluation.report import render_metrics

        if estimates or covariances or updates:
            raise InputError("--est/--cov/--updates go with --gt, not with --metrics")
        render_metrics(metrics, out_dir, figures)
        saved = json.loads(Path(metrics).read_text())
        return saved["methods"], f"{metrics} (re-rendered)"
    if align not in ALIGNMENTS:
        raise InputError(f"unknown --align {align!r} (choose from {', '.join(ALIGNMENTS)})")
    if fmt not in FORMATS:
        raise InputError(f"unknown --format {fmt!r} (choose from {', '.join(FORMATS)})")
    if not success_m > 0:
        raise InputError(f"--success-m must be positive, got {success_m}")
    site = load_site_arg(site)
    options = {"max_diff": max_diff, "pairs_from": pairs_from}
    if runs is not None:
        from aeromap_fg.evaluation.runs import evaluate_runs

        if estimates or covariances or updates:
            raise InputError("--est/--cov/--updates go with --gt, not with --runs")
        m = evaluate_runs(runs, out_dir, align=align, lengths=lengths, success_m=success_m, site=site, plots=plots,
                          figures=figures, force=force, **options)
        return m["methods"], f"{len(m['flights'])} flight(s)"

    from aeromap_fg.evaluation.evaluator import evaluate_detailed
    from aeromap_fg.evaluation.loading import (
        associate,
        load_trajectory,
        read_covariances,
    )
    from aeromap_fg.evaluation.report import write_report

    estimates, covariances, updates = estimates or {}, covariances or {}, updates or {}
    if not estimates:
        raise InputError("--gt needs at least one --est NAME=PATH")
    check_output_dir(out_dir, force=force, what="evaluation directory")
    _check_named(estimates, covariances, updates)
    events = {name: read_events(path) for name, path in updates.items()}
    gt_traj = load_trajectory(gt, fmt, role="gt", times=gt_times)
    ests = {n: load_trajectory(p, fmt, role="estimate", times=gt_times) for n, p in estimates.items()}
    covs = {}
    for name, path in covariances.items():
        t_cov, cov = read_covariances(path)
        est = ests[name]
        # Covariances follow their estimate's poses by timestamp.
        ids = associate(type(est)(timestamps=t_cov, poses=np.tile(np.eye(4), (len(t_cov), 1, 1))), est,
                        max_diff=max_diff, name=f"--cov {name}")
        full = np.full((len(est), 6, 6), np.nan)
        full[ids.est_ids] = cov[ids.gt_ids]
        covs[name] = full
    results = evaluate_detailed(gt_traj, ests, align, lengths, success_m, covariances=covs, **options)
    settings = {"gt": str(gt), "estimates": estimates, "format": fmt, "align": align,
                "lengths_m": [float(x) for x in lengths], "success_m": success_m, **options}
    plane = plane if plane != "auto" else ("xz" if fmt == "kitti" else "xy")
    with atomic_output_dir(out_dir, force=force, what="evaluation directory") as tmp:
        write_report(tmp, results, lengths=lengths, settings=settings, site=site, plots=plots, plane=plane,
                     updates=events, figures=figures)
    return {n: r.summary for n, r in results.items()}, str(gt)
