"""Write an evaluation to a directory: metrics.json, tables (md/csv/json) and figures.

Also pools the evaluations of many flights into one summary per method
(:func:`aggregate`): per-pose errors and RPE pairs are pooled over all flights, so the
aggregate mean is the mean over every pose flown (the paper's 55 km figures).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from aeromap_fg.evaluation.evaluator import MethodEvaluation, length_key
from aeromap_fg.evaluation.metrics import error_statistics
from aeromap_fg.evaluation.tables import dump_json, summary_rows, write_tables

logger = logging.getLogger(__name__)

METRICS_VERSION = 1


def _weighted(summaries: list[dict], block: str, key: str, weight: str) -> float | None:
    vals = [(s[block][key], s[block][weight]) for s in summaries if s.get(block)]
    if not vals:
        return None
    v, w = np.array(vals, dtype=float).T
    return float(np.sum(v * w) / np.sum(w))


def aggregate(per_flight: dict[str, dict[str, MethodEvaluation]], lengths, success_m: float) -> dict[str, dict]:
    """Pool ``{flight: {method: evaluation}}`` into ``{method: summary}`` over all flights."""
    methods: dict[str, list[MethodEvaluation]] = {}
    for evals in per_flight.values():
        for name, ev in evals.items():
            methods.setdefault(name, []).append(ev)
    out = {}
    for name, evs in methods.items():
        errors = np.concatenate([e.errors for e in evs])
        ok = errors < success_m
        summaries = [e.summary for e in evs]
        rpe, notes = {}, {}
        for length in lengths:
            key = length_key(length)
            pooled = [e.rpe_errors[float(length)] for e in evs if float(length) in e.rpe_errors]
            if not pooled:
                rpe[key] = None
                notes[key] = "no flight has a segment of this length"
                continue
            stats = error_statistics(np.concatenate(pooled))
            stats["length_m"] = float(length)
            stats["mean_pct"] = 100.0 * stats["mean"] / float(length)
            stats["n_flights"] = len(pooled)
            rpe[key] = stats
        drift = None
        if any(s.get("kitti_drift") for s in summaries):
            drift = {
                "t_err_pct": _weighted(summaries, "kitti_drift", "t_err_pct", "n_segments"),
                "r_err_deg_per_100m": _weighted(summaries, "kitti_drift", "r_err_deg_per_100m", "n_segments"),
                "n_segments": int(sum(s["kitti_drift"]["n_segments"] for s in summaries if s.get("kitti_drift"))),
            }
        nees = None
        if any(s.get("nees") for s in summaries):
            nees = {"mean": _weighted(summaries, "nees", "mean", "n"),
                    "position_mean": _weighted(summaries, "nees", "position_mean", "n"),
                    "within_95": _weighted(summaries, "nees", "within_95", "n"),
                    "n": int(sum(s["nees"]["n"] for s in summaries if s.get("nees"))), "dof": 6}
        out[name] = {
            "n_flights": len(evs),
            "n_matched": int(errors.size),
            "duration_s": float(sum(s["duration_s"] for s in summaries)),
            "path_length_m": float(sum(s["path_length_m"] for s in summaries)),
            "align": summaries[0]["align"],
            "success_m": float(success_m),
            "n_success": int(ok.sum()),
            "success_rate": float(ok.mean()),
            "ape": error_statistics(errors),
            "ape_successful": error_statistics(errors[ok]),
            "rpe": rpe,
            "rpe_notes": notes,
            "kitti_drift": drift,
            "nees": nees,
        }
    return out


def write_report(
    out_dir: str | Path,
    results: dict[str, MethodEvaluation],
    *,
    lengths,
    settings: dict,
    site=None,
    image: np.ndarray | None = None,
    extent=None,
    updates: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
    plots: bool = True,
    title: str | None = None,
    plane: str = "xy",
) -> list[Path]:
    """Evaluation of one ground truth: metrics.json, table.{md,csv,json} and the figures."""
    from aeromap_fg.evaluation import plots as P

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summaries = {n: r.summary for n, r in results.items()}
    written = [dump_json({"version": METRICS_VERSION, "settings": settings, "methods": summaries}, out / "metrics.json")]
    note = (f"3D error statistics over poses with error < {settings.get('success_m', 50):g} m (the paper's convention); "
            "'all' columns over every associated pose. RPE: mean translation error over all pose pairs that far "
            "apart along the ground truth; '–' where the trajectory is too short.")
    written += write_tables(summary_rows(summaries, lengths), out / "table", title=title, note=note)
    if not plots:
        return written
    colors = P.method_colors(list(results))
    written += P.plot_rpe_vs_length({n: [r.rpe_errors] for n, r in results.items()}, out / "rpe_vs_length", colors=colors)
    first = next(iter(results.values()))
    written += P.plot_trajectories({n: r.est_positions for n, r in results.items()}, out / "trajectories",
                                   gt=first.gt_positions, site=site, image=image, extent=extent, colors=colors,
                                   title=title, plane=plane)
    up, sign = P.PLANES[plane][1]
    t0 = first.timestamps[0]
    written += P.plot_altitude({n: (r.timestamps - t0, sign * r.est_positions[:, up]) for n, r in results.items()},
                               out / "altitude", gt=(first.timestamps - t0, sign * first.gt_positions[:, up]),
                               colors=colors, title=title,
                               ylabel="altitude U (m)" if plane == "xy" else "height, -y (m)")
    written += P.plot_error_vs_distance({n: (r.timestamps, r.distance, r.errors) for n, r in results.items()},
                                        out / "error_vs_distance", updates=updates,
                                        success_m=settings.get("success_m"), colors=colors, title=title)
    return written
