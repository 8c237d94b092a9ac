"""Write an evaluation to a directory: metrics.json, tables (md/csv/json/tex), figures, report.html.

* :func:`write_report`: one ground truth (one flight): every figure of the visual
  grammar (:mod:`aeromap_fg.evaluation.style`) for the methods chosen by
  :class:`FigureOptions`.
* :func:`write_pooled_report`: many flights (``evaluate --runs``): the pooled RPE
  figures, the smoothing gain per flight, the LaTeX table and a page linking the
  per-flight pages.
* :func:`render_metrics`: the same figures and tables again from a saved
  ``metrics.json`` alone (no trajectories needed).

Also pools the evaluations of many flights into one summary per method
(:func:`aggregate`): per-pose errors and RPE pairs are pooled over all flights, so the
aggregate mean is the mean over every pose flown (the paper's 55 km figures).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aeromap_fg.evaluation.evaluator import MethodEvaluation, length_key
from aeromap_fg.evaluation.metrics import error_statistics, success_statistics
from aeromap_fg.errors import InputError
from aeromap_fg.evaluation.summary import MethodSummary
from aeromap_fg.evaluation.style import MethodStyle, assign, figure_style, order, select
from aeromap_fg.evaluation.tables import dump_json, summary_rows, write_latex, write_tables
from aeromap_fg.io.files import safe_name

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
        out[name] = MethodSummary(
            n_flights=len(evs), n_matched=int(errors.size), duration_s=float(sum(s["duration_s"] for s in summaries)),
            path_length_m=float(sum(s["path_length_m"] for s in summaries)), align=summaries[0]["align"],
            success=success_statistics(errors, success_m), rpe=rpe, rpe_notes=notes, kitti_drift=drift, nees=nees,
        ).to_dict()
    return out


@dataclass(frozen=True)
class FigureOptions:
    """What the figures show and how: one value per run, shared by every figure and table.

    ``style``: ``paper`` (3.5 in) or ``slides``; ``methods``: names or shell patterns
    (comma-separated) to draw, ``preset``: ``all`` or ``headline`` (see
    :data:`aeromap_fg.evaluation.style.PRESETS`); ``table_lengths``: the RPE lengths of
    the LaTeX table (None: every evaluated length up to four); ``x``: ``distance`` or
    ``time`` for the error-over-flight figure; ``lost_m``: error above which a stretch is
    drawn as lost.
    """

    style: str = "paper"
    methods: str | None = None
    preset: str | None = None
    table_lengths: tuple[float, ...] | None = None
    x: str = "distance"
    lost_m: float = 50.0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        figure_style(self.style)  # InputError on an unknown style
        if self.x not in ("distance", "time"):
            raise InputError(f"x axis must be 'distance' or 'time', got {self.x!r}")

    def chosen(self, names, strict: bool = True) -> list[str]:
        return select(list(names), self.methods, self.preset, strict=strict)

    def latex_lengths(self, lengths) -> list[float]:
        if self.table_lengths is not None:
            return [float(x) for x in self.table_lengths]
        ls = [float(x) for x in lengths]
        return ls if len(ls) <= 4 else [ls[0], ls[len(ls) // 3], ls[2 * len(ls) // 3], ls[-1]]


TABLE_NOTE = ("3D error statistics over poses with error < {success:g} m (the paper's convention); "
              "'all' columns over every associated pose. RPE: mean translation error over all pose pairs that far "
              "apart along the ground truth; '–' where the trajectory is too short.")


def _tables(out: Path, rows: list[dict], chosen: list[str], options: FigureOptions, lengths, title, note,
            success_m: float) -> list[Path]:
    written = write_tables(rows, out / "table", title=title, note=note)
    keep = [r for r in rows if r["method"] in chosen]
    ordered = sorted(keep, key=lambda r: order([r["method"] for r in keep]).index(r["method"]))
    written.append(write_latex(ordered, out / "table.tex", options.latex_lengths(lengths), success_m=success_m,
                               caption=title, label="tab:trajectory"))
    return written


def _fig(written: list[Path], figures: list[tuple[str, Path]], caption: str, paths: list[Path]) -> None:
    written += paths
    figures.append((caption, paths[0]))


def write_report(
    out_dir: str | Path,
    results: dict[str, MethodEvaluation],
    *,
    lengths,
    settings: dict,
    site=None,
    image: np.ndarray | None = None,
    extent=None,
    updates: dict | None = None,
    plots: bool = True,
    title: str | None = None,
    plane: str = "xy",
    figures: FigureOptions | None = None,
    styles: dict[str, MethodStyle] | None = None,
) -> list[Path]:
    """Evaluation of one ground truth: metrics.json, table.{md,csv,json,tex}, the figures and report.html.

    ``updates``: ``{method: (times, accepted flags) | {"accepted", "rejected", "late": times}}``.
    ``styles``: the run's colour assignment (default: assigned from ``results``); pass
    the same one to every flight of a run.
    """
    from aeromap_fg.evaluation import html as H
    from aeromap_fg.evaluation import plots as P

    options = figures or FigureOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summaries = {n: r.summary for n, r in results.items()}
    # With the run's styles this is one flight of many: a pattern may name methods it lacks.
    run_flight = styles is not None
    styles = styles or assign(results)
    chosen = options.chosen(results, strict=not run_flight)
    success_m = float(settings.get("success_m", 50.0))
    written = [dump_json({"version": METRICS_VERSION, "settings": settings, "methods": summaries}, out / "metrics.json")]
    rows = summary_rows(summaries, lengths)
    written += _tables(out, rows, chosen, options, lengths, title, TABLE_NOTE.format(success=success_m), success_m)
    if not plots or not chosen:
        return written
    kw = {"styles": styles, "style": options.style}
    sel = {n: results[n] for n in chosen}
    figs: list[tuple[str, Path]] = []
    q = P.rpe_quantiles({n: [r.rpe_errors] for n, r in sel.items()})
    _fig(written, figs, "RPE per segment length: box 25-75 %, whiskers 5-95 %",
         P.plot_rpe_boxes(q, out / "rpe_boxes", title=title, **kw))
    _fig(written, figs, "RPE median per segment length, 25-75 % band",
         P.plot_rpe_lines(q, out / "rpe_vs_length", title=title, **kw))
    events = {n: P._as_events(v) for n, v in (updates or {}).items() if n in sel}
    _fig(written, figs, "Error over the flight: causal (dashed) and smoothed (solid) per estimator, "
                        "measurements marked", P.plot_causal_vs_smoothed(
                            {n: (r.timestamps, r.distance, r.errors) for n, r in sel.items()}, out / "causal_vs_smoothed",
                            events=events, x=options.x, success_m=success_m, title=title, **kw))
    if P.smoothing_gains({"flight": summaries}):
        flight_name = settings.get("flight") or title or "flight"
        _fig(written, figs, "Causal minus smoothed mean 3D error",
             P.plot_smoothing_gain({flight_name: {n: summaries[n] for n in chosen}}, out / "smoothing_gain", **kw))
    nees = {n: (r.timestamps, r.nees) for n, r in sel.items() if r.nees is not None and np.any(np.isfinite(r.nees))}
    if nees:
        _fig(written, figs, "NEES over time with the 95 % chi-square bounds",
             P.plot_nees(nees, out / "nees", title=title, **kw))
    first = next(iter(sel.values()))
    bg = {"site": site, "image": image, "extent": extent, "plane": plane}
    _fig(written, figs, "Trajectories", P.plot_trajectories({n: r.est_positions for n, r in sel.items()},
                                                            out / "trajectories", gt=first.gt_positions, title=title,
                                                            **bg, **kw))
    _fig(written, figs, f"Trajectories coloured by error; lost stretches (> {options.lost_m:g} m) dashed",
         P.plot_error_map({n: (r.est_positions, r.errors) for n, r in sel.items()}, out / "error_map",
                          gt=first.gt_positions, lost_m=options.lost_m, style=options.style, title=title, **bg))
    up, sign = P.PLANES[plane][1]
    t0 = first.timestamps[0]
    _fig(written, figs, "Altitude", P.plot_altitude(
        {n: (r.timestamps - t0, sign * r.est_positions[:, up]) for n, r in sel.items()}, out / "altitude",
        gt=(first.timestamps - t0, sign * first.gt_positions[:, up]), title=title,
        ylabel="altitude U (m)" if plane == "xy" else "height, -y (m)", **kw))
    _fig(written, figs, "3D error vs distance flown, all methods", P.plot_error_vs_distance(
        {n: (r.timestamps, r.distance, r.errors) for n, r in sel.items()}, out / "error_vs_distance",
        updates=events, success_m=success_m, title=title, **kw))
    written.append(H.write_html(out / "report.html", title=title or "Trajectory evaluation", figures=figs,
                                tables=[("Summary", H.table_html(rows, styles))], styles=styles,
                                meta=_meta(settings)))
    return written


def _meta(settings: dict) -> str:
    keys = ("gt", "runs_dir", "flight", "align", "success_m", "lengths_m")
    return " · ".join(f"{k}: {settings[k]}" for k in keys if settings.get(k) is not None)


def write_pooled_report(
    out_dir: str | Path,
    metrics: dict,
    *,
    lengths,
    per_flight: dict[str, dict[str, MethodEvaluation]] | None = None,
    figures: FigureOptions | None = None,
    styles: dict[str, MethodStyle] | None = None,
    flight_pages: dict[str, str] | None = None,
    plots: bool = True,
) -> list[Path]:
    """Figures and tables over many flights, from ``metrics.json`` content (``methods``, ``flights``).

    With ``per_flight`` (the evaluations behind it), RPE boxes pool the raw pairs of all
    flights; without, they are drawn from the pooled statistics in ``metrics`` (the same
    numbers). Writes ``table.tex``, ``rpe_boxes``, ``rpe_vs_length``, ``smoothing_gain``
    and ``report.html``; ``flight_pages``: ``{flight: relative path of its report.html}``.
    """
    from aeromap_fg.evaluation import html as H
    from aeromap_fg.evaluation import plots as P

    options = figures or FigureOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pooled = metrics["methods"]
    flights = metrics.get("flights") or {}
    styles = styles or assign(pooled)
    chosen = options.chosen(pooled)
    success_m = float(metrics.get("settings", {}).get("success_m", 50.0))
    rows = summary_rows(pooled, lengths)
    keep = [r for r in rows if r["method"] in chosen]
    written = [write_latex(sorted(keep, key=lambda r: order(chosen).index(r["method"])), out / "table.tex",
                           options.latex_lengths(lengths), success_m=success_m,
                           caption=f"All flights ({len(flights) or 1}), pooled", label="tab:trajectory")]
    if not plots:
        return written
    kw = {"styles": styles, "style": options.style}
    n_f = len(flights) or 1
    if per_flight:
        curves: dict[str, list] = {}
        for res in per_flight.values():
            for n, r in res.items():
                if n in chosen:
                    curves.setdefault(n, []).append(r.rpe_errors)
        q = P.rpe_quantiles(curves)
    else:
        q = P.rpe_quantiles_from_summaries({n: pooled[n] for n in chosen})
    figs: list[tuple[str, Path]] = []
    _fig(written, figs, f"RPE per segment length over {n_f} flight(s): box 25-75 %, whiskers 5-95 %",
         P.plot_rpe_boxes(q, out / "rpe_boxes", title=f"RPE per segment length, {n_f} flight(s)", **kw))
    _fig(written, figs, f"RPE median per segment length over {n_f} flight(s), 25-75 % band",
         P.plot_rpe_lines(q, out / "rpe_vs_length", title=f"RPE vs segment length, {n_f} flight(s)", **kw))
    if flights and P.smoothing_gains(flights):
        _fig(written, figs, "Causal minus smoothed mean 3D error, per flight",
             P.plot_smoothing_gain({f: {n: s for n, s in m.items() if n in chosen} for f, m in flights.items()},
                                   out / "smoothing_gain", **kw))
    per_rows = [row for f, res in flights.items() for row in summary_rows(res, lengths, flight=f)]
    links = [(f, href) for f, href in (flight_pages or {}).items()]
    written.append(H.write_html(out / "report.html", title=f"Trajectory evaluation, {n_f} flight(s)", figures=figs,
                                tables=[(f"All flights ({n_f}), pooled", H.table_html(rows, styles))], styles=styles,
                                per_flight=per_rows, links=links, meta=_meta(metrics.get("settings", {}))))
    return written


def render_metrics(metrics_path: str | Path, out_dir: str | Path, figures: FigureOptions | None = None) -> list[Path]:
    """Tables and the pooled figures again from a saved ``metrics.json`` (no trajectories needed).

    Writes table.{md,csv,json,tex}, per_flight.* (when the file has flights), rpe_boxes,
    rpe_vs_length, smoothing_gain and report.html into ``out_dir``.
    """
    path = Path(metrics_path)
    try:
        metrics = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"metrics file not found: {path}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(metrics, dict) or not isinstance(metrics.get("methods"), dict) or not metrics["methods"]:
        raise InputError(f"{path}: no 'methods' (not an aeromap-fg metrics.json)")
    lengths = metrics.get("settings", {}).get("lengths_m") or sorted(
        {float(k) for s in metrics["methods"].values() for k in (s.get("rpe") or {})})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    success_m = float(metrics.get("settings", {}).get("success_m", 50.0))
    flights = metrics.get("flights") or {}
    written = []
    if flights:
        written += write_tables(summary_rows(metrics["methods"], lengths), out / "table",
                                title=f"All flights ({len(flights)}), pooled",
                                note=f"Pooled over every pose and every RPE pair of {len(flights)} flight(s); 3D "
                                     f"statistics over poses with error < {success_m:g} m.")
        rows = [row for f, res in flights.items() for row in summary_rows(res, lengths, flight=f)]
        written += write_tables(rows, out / "per_flight", title="Per flight")
    else:
        written += write_tables(summary_rows(metrics["methods"], lengths), out / "table",
                                note=TABLE_NOTE.format(success=success_m))
    pages = {}
    for f in flights:
        page = out / "flights" / safe_name(f) / "report.html"
        if page.is_file():
            pages[f] = str(page.relative_to(out))
    return written + write_pooled_report(out, metrics, lengths=lengths, figures=figures, flight_pages=pages)
