"""Publication figures (matplotlib, Agg backend), each saved as PNG, PDF and SVG.

All figures share one visual grammar (:mod:`aeromap_fg.evaluation.style`): colour per
estimator, dashed causal / solid smoothed, legends outside the axes, 3.5 in wide
(``style="slides"``: 8 in).

* :func:`plot_rpe_boxes`: RPE per segment length as box plots, the methods side by side
  (box 25-75 %, median line, whiskers 5-95 %), the rpg_trajectory_evaluation layout.
* :func:`plot_rpe_lines` / :func:`plot_rpe_vs_length`: RPE median per length as lines
  with one 25-75 % band.
* :func:`plot_causal_vs_smoothed`: error over distance (or time), one panel per
  estimator, causal and smoothed on one axis, accepted / rejected / late measurements
  marked.
* :func:`plot_smoothing_gain`: causal-minus-smoothed mean error per flight (bars).
* :func:`plot_nees`: NEES over time with the chi-square 95 % bounds.
* :func:`plot_error_map`: trajectories over the orthophoto coloured by their error,
  lost stretches (error above 50 m) highlighted.
* :func:`plot_trajectories`, :func:`plot_altitude`, :func:`plot_error_vs_distance`.

Both RPE figures log-scale their y axis when the methods' medians at one length differ
by more than 10x. The functions take plain arrays (or the ``metrics.json`` summaries); a
``Site`` is used only through its ``satellite`` and ``grid`` attributes.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from aeromap_fg.evaluation.style import (
    LOST_M,
    FigureStyle,
    MethodStyle,
    assign,
    context,
    figure_style,
    legend_below,
    order,
    save_figure,
    split_method,
)

# Long side of the satellite crop drawn behind trajectories, in pixels: enough for print.
MAX_BACKGROUND_PX = 3000

# Drawing planes: (horizontal axes, (height axis, sign)). "xz" is the ground plane of
# camera-frame trajectories (KITTI: x right, y down, z forward), whose height is -y.
PLANES = {"xy": ([0, 1], (2, 1.0)), "xz": ([0, 2], (1, -1.0))}

# Log-scale the RPE axis when the methods' medians at one length differ by more than this.
LOG_SPREAD = 10.0

# Beyond this many boxes a box plot is drawn at double-column width (7.16 in, IEEE/ACM figure*).
MAX_BOXES_PER_COLUMN = 40
DOUBLE_COLUMN_IN = 7.16

# Coloured pieces per track in the error map.
MAX_TRACK_SEGMENTS = 600

# Share of a causal-vs-smoothed panel's height kept free of curves for the measurement rug.
RUG_SHARE = 0.16

QUANTILE_KEYS = ("p5", "p25", "median", "p75", "p95")
EVENT_KINDS = ("accepted", "rejected", "late")


def method_colors(names: Sequence[str]) -> dict[str, str]:
    """The run's colour per method name (see :func:`aeromap_fg.evaluation.style.assign`)."""
    return {n: s.color for n, s in assign(names).items()}


def _styles(names: Sequence[str], styles: dict[str, MethodStyle] | None) -> dict[str, MethodStyle]:
    if styles is None:
        return assign(names)
    missing = [n for n in names if n not in styles]
    return {**styles, **assign(missing)} if missing else styles


METHOD_GID = "method-"


def method_gid(name: str) -> str:
    """The SVG id prefix of a method's artists (``method-<hex of the name>-``): lets a test or a
    script find each method's strokes and fills in the written SVG."""
    return f"{METHOD_GID}{name.encode().hex()}-"


def _tag(artists, name: str) -> None:
    """Mark artists as drawing ``name`` (their SVG ids start with :func:`method_gid`)."""
    for a in artists if isinstance(artists, (list, tuple)) else [artists]:
        a.set_gid(f"{method_gid(name)}{id(a)}")


def _save(fig, out_stem, fs: FigureStyle) -> list[Path]:
    return save_figure(fig, out_stem, dpi=fs.dpi)


# --- RPE versus segment length ------------------------------------------------------------

def quantiles(errors: np.ndarray) -> dict:
    """p5, p25, median, p75, p95, mean and n of an error sample (np.percentile, as metrics.py)."""
    e = np.asarray(errors, dtype=float)
    q = np.percentile(e, [5, 25, 50, 75, 95])
    return {"p5": float(q[0]), "p25": float(q[1]), "median": float(q[2]), "p75": float(q[3]), "p95": float(q[4]),
            "mean": float(np.mean(e)), "n": int(e.size)}


def rpe_quantiles(curves: dict[str, Sequence[dict[float, np.ndarray]]], percent: bool = False) -> dict[str, dict[float, dict]]:
    """``{method: [per-flight {length: errors}]}`` -> ``{method: {length: quantiles}}``, pooled over flights."""
    out = {}
    for name, flights in curves.items():
        per = {}
        for L in sorted({L for f in flights for L, e in f.items() if len(e)}):
            e = np.concatenate([f[L] for f in flights if L in f and len(f[L])])
            per[float(L)] = quantiles(e * (100.0 / L if percent else 1.0))
        out[name] = per
    return out


def rpe_quantiles_from_summaries(methods: dict[str, dict]) -> dict[str, dict[float, dict]]:
    """The same from ``metrics.json`` summaries (``summary["rpe"][length]`` statistics)."""
    out = {}
    for name, s in methods.items():
        per = {}
        for key, st in (s.get("rpe") or {}).items():
            if st:
                per[float(st.get("length_m", key))] = {"p5": st["p5"], "p25": st["p25"], "median": st["median"],
                                                      "p75": st["p75"], "p95": st["p95"], "mean": st["mean"],
                                                      "n": st["n"]}
        out[name] = per
    return out


def spread_needs_log(q: dict[str, dict[float, dict]], top: str = "p95") -> bool:
    """True when what is drawn at one length spans more than LOG_SPREAD across the methods.

    The span at a length is the largest upper quantile drawn (``top``: p95 for boxes,
    p75 for bands) over the smallest median: on a linear axis the methods near that
    median would be flattened against zero.
    """
    lengths = {L for per in q.values() for L in per}
    for L in lengths:
        med = [per[L]["median"] for per in q.values() if L in per and per[L]["median"] > 0]
        hi = [per[L][top] for per in q.values() if L in per]
        if med and hi and max(hi) / min(med) > LOG_SPREAD:
            return True
    return False


def _rpe_ylabel(percent: bool) -> str:
    return "translation RPE (% of length)" if percent else "translation RPE (m)"


def _rpe_axes(ax, *, percent: bool, log: bool, empty: bool, grid_axis: str = "both") -> None:
    """Axis labels, y scale, grid and the no-data note that the RPE-per-length figures share."""
    ax.set_xlabel("segment length (m)")
    ax.set_ylabel(_rpe_ylabel(percent) + (", log" if log else ""))
    if log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    ax.grid(True, axis=grid_axis, which="both" if log else "major")
    if empty:
        ax.text(0.5, 0.5, "no segment of the requested lengths", transform=ax.transAxes, ha="center")


def _length_label(L: float) -> str:
    """``100``, ``500``, ``1k``, ``1.5k``: short enough for ticks at column width."""
    return f"{L / 1000:g}k" if L >= 1000 else f"{L:g}"


def rpe_box_figure(q: dict[str, dict[float, dict]], *, styles: dict[str, MethodStyle] | None = None,
                   style: str | FigureStyle = "paper", title: str | None = None, percent: bool = False,
                   log: bool | None = None):
    """The box-plot figure and what it drew: ``(fig, {(method, length): {p5..p95}})``.

    The drawn numbers are read back from the artists (box edges, median line, whisker
    ends), so they state what the figure shows.
    """
    fs = figure_style(style)
    names = order([n for n in q if q[n]])
    styles = _styles(list(q), styles)
    lengths = sorted({L for n in names for L in q[n]})
    log = spread_needs_log({n: q[n] for n in names}) if log is None else log
    drawn: dict[tuple[str, float], dict] = {}
    w, h = fs.size(0.62 + 0.02 * len(names))
    if len(names) * len(lengths) > MAX_BOXES_PER_COLUMN:
        # Too many boxes for one column: the figure spans both (a LaTeX figure*), same fonts.
        w = DOUBLE_COLUMN_IN * fs.width_in / 3.5
    with context(fs) as plt:
        fig, ax = plt.subplots(figsize=(w, h), layout="constrained")
        n = max(1, len(names))
        width = 0.8 / n
        handles = []
        for k, name in enumerate(names):
            st = styles[name]
            Ls = [L for L in lengths if L in q[name]]
            pos = [lengths.index(L) + (k - (n - 1) / 2) * width for L in Ls]
            bstats = [{"med": q[name][L]["median"], "q1": q[name][L]["p25"], "q3": q[name][L]["p75"],
                       "whislo": q[name][L]["p5"], "whishi": q[name][L]["p95"], "fliers": [], "label": ""}
                      for L in Ls]
            face = st.color if not st.dashed else "white"
            art = ax.bxp(bstats, positions=pos, widths=width * 0.86, patch_artist=True, showfliers=False,
                         manage_ticks=False,
                         boxprops={"facecolor": face, "edgecolor": st.color, "linewidth": 0.8 * fs.line_pt,
                                   "linestyle": st.linestyle, "alpha": 0.95},
                         medianprops={"color": "white" if not st.dashed else st.color, "linewidth": fs.line_pt},
                         whiskerprops={"color": st.color, "linewidth": 0.7 * fs.line_pt},
                         capprops={"color": st.color, "linewidth": 0.7 * fs.line_pt})
            for part in ("boxes", "medians", "whiskers", "caps"):
                _tag(art[part], name)
            for i, L in enumerate(Ls):
                verts = art["boxes"][i].get_path().vertices
                drawn[(name, L)] = {"p5": float(art["whiskers"][2 * i].get_ydata()[1]),
                                    "p25": float(verts[:, 1].min()), "median": float(art["medians"][i].get_ydata()[0]),
                                    "p75": float(verts[:, 1].max()), "p95": float(art["whiskers"][2 * i + 1].get_ydata()[1])}
            handles.append(art["boxes"][0] if art["boxes"] else None)
        ax.set_xticks(range(len(lengths)), [_length_label(L) for L in lengths])
        ax.set_xlim(-0.5, len(lengths) - 0.5)
        for i in range(1, len(lengths)):  # separate the length groups
            ax.axvline(i - 0.5, color="0.85", linewidth=0.5, zorder=0)
        _rpe_axes(ax, percent=percent, log=log, empty=not names, grid_axis="y")
        ax.set_title(title or "RPE per segment length (box 25-75 %, whiskers 5-95 %)")
        legend_below(fig, [h for h in handles if h is not None], [nm for nm, h in zip(names, handles) if h is not None],
                     ncol=2 if w < 5 else 4)
    return fig, drawn


def write_box_data(drawn: dict[tuple[str, float], dict], path: str | Path) -> Path:
    """The numbers behind a box plot as CSV: ``method,length_m,p5,p25,median,p75,p95``."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["method", "length_m", *QUANTILE_KEYS])
        for (name, L), st in drawn.items():
            w.writerow([name, f"{L:g}", *(f"{st[k]:.6g}" for k in QUANTILE_KEYS)])
    return path


def plot_rpe_boxes(q: dict[str, dict[float, dict]], out_stem: str | Path, **kwargs) -> list[Path]:
    """Box plots of RPE per length (see :func:`rpe_box_figure`); also writes ``<stem>.csv``."""
    fs = figure_style(kwargs.get("style", "paper"))
    fig, drawn = rpe_box_figure(q, **kwargs)
    paths = _save(fig, out_stem, fs)
    return paths + [write_box_data(drawn, Path(out_stem).with_suffix(".csv"))]


def plot_rpe_lines(q: dict[str, dict[float, dict]], out_stem: str | Path, *, styles: dict[str, MethodStyle] | None = None,
                   style: str | FigureStyle = "paper", title: str | None = None, percent: bool = False,
                   log: bool | None = None) -> list[Path]:
    """Median RPE per length as one line per method, with one 25-75 % band each."""
    fs = figure_style(style)
    names = order([n for n in q if q[n]])
    styles = _styles(list(q), styles)
    log = spread_needs_log({n: q[n] for n in names}, top="p75") if log is None else log
    lengths = sorted({L for n in names for L in q[n]})
    with context(fs) as plt:
        fig, ax = plt.subplots(figsize=fs.size(0.62 + 0.02 * len(names)), layout="constrained")
        if len(lengths) > 1 and lengths[-1] / lengths[0] > LOG_SPREAD:
            # Segment lengths of 100 m ... 2 km: a log x axis keeps the short ones apart.
            ax.set_xscale("log")
            ax.set_xticks(lengths, [_length_label(L) for L in lengths])
            ax.minorticks_off()
        for name in names:
            st = styles[name]
            Ls = sorted(q[name])
            med = [q[name][L]["median"] for L in Ls]
            band = ax.fill_between(Ls, [q[name][L]["p25"] for L in Ls], [q[name][L]["p75"] for L in Ls],
                                   color=st.color, alpha=0.13 if len(names) <= 6 else 0.07, linewidth=0)
            lines = ax.plot(Ls, med, color=st.color, linestyle=st.linestyle, marker=st.marker,
                            markersize=2.2 * fs.line_pt, markerfacecolor="white" if st.dashed else st.color, label=name)
            _tag([band, *lines], name)
        _rpe_axes(ax, percent=percent, log=log, empty=not names)
        ax.set_title(title or "RPE vs segment length (median, 25-75 % band)")
        legend_below(fig, *ax.get_legend_handles_labels())
    return _save(fig, out_stem, fs)


def plot_rpe_vs_length(curves: dict[str, Sequence[dict[float, np.ndarray]]], out_stem: str | Path, *,
                       percent: bool = False, title: str | None = None, styles: dict[str, MethodStyle] | None = None,
                       style: str | FigureStyle = "paper", colors: Any = None) -> list[Path]:
    """Lines figure from ``{method: [per-flight {length: translation errors (m)}]}``, pairs pooled over flights.

    ``percent`` divides errors by the segment length (drift in % of distance flown).
    ``colors`` is accepted for backward compatibility and ignored: colours come from the style.
    """
    return plot_rpe_lines(rpe_quantiles(curves, percent=percent), out_stem, styles=styles, style=style,
                          title=title, percent=percent)


# --- filter versus smoother ---------------------------------------------------------------

def _by_estimator(names: Sequence[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for n in order(names):
        groups.setdefault(split_method(n)[0], []).append(n)
    return groups


def plot_causal_vs_smoothed(series: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], out_stem: str | Path, *,
                            events: dict[str, dict[str, np.ndarray]] | None = None, x: str = "distance",
                            success_m: float | None = LOST_M, styles: dict[str, MethodStyle] | None = None,
                            style: str | FigureStyle = "paper", title: str | None = None) -> list[Path]:
    """Error over distance (``x="distance"``) or time, one panel per estimator.

    ``series``: ``{method: (t, distance_m, error_m)}``; the causal output is dashed and the
    smoothed one solid on the estimator's panel. ``events``: ``{method or estimator:
    {"accepted" | "rejected" | "late": capture times}}``, drawn as a rug at the foot of
    the panel (accepted: ticks in the estimator's colour, rejected: black crosses, late:
    grey triangles) at the distance flown at that time.
    """
    fs = figure_style(style)
    styles = _styles(list(series), styles)
    groups = _by_estimator(list(series))
    events = events or {}
    n = max(1, len(groups))
    with context(fs) as plt:
        fig, axes = plt.subplots(n, 1, figsize=(fs.width_in, fs.width_in * (0.2 + 0.34 * n)), sharex=True,
                                 squeeze=False, layout="constrained")
        positive = [float(np.percentile(e[e > 0], 1)) for _, _, e in series.values() if np.any(e > 0)]
        ymin = max(0.05, 0.7 * min(positive)) if positive else 0.1
        ymax = max([float(np.max(e)) for _, _, e in series.values() if len(e)] + [1.0]) * 1.5
        if success_m is not None and success_m > 3 * ymax:
            success_m = None  # far above every error: the line would only stretch the axis
        elif success_m is not None:
            ymax = max(ymax, 1.3 * success_m)
        # A strip at the foot of each panel (RUG_SHARE of its height) holds the measurement
        # rug; errors below ymin are drawn at ymin, so no curve enters the strip.
        floor = ymin / (ymax / ymin) ** (RUG_SHARE / (1 - RUG_SHARE))
        handles: dict[str, Any] = {}
        for ax, (est, members) in zip(axes[:, 0], groups.items()):
            for name in members:
                st = styles[name]
                t, dist, err = series[name]
                xs = dist if x == "distance" else t - t[0]
                (line,) = ax.plot(xs, np.maximum(err, ymin), color=st.color, linestyle=st.linestyle,
                                  linewidth=0.9 * fs.line_pt)
                _tag(line, name)
                handles.setdefault(st.output or "estimate", line)
            ev = next((events[k] for k in [est, *members] if k in events), None)
            if ev is not None:
                t, dist, _ = series[members[0]]
                trans = ax.get_xaxis_transform()
                marks = {"accepted": dict(marker="|", color=styles[members[0]].color, s=14 * fs.line_pt),
                         "rejected": dict(marker="x", color="black", s=8 * fs.line_pt),
                         "late": dict(marker="v", color="0.45", s=8 * fs.line_pt)}
                rows = {"accepted": 0.045, "rejected": 0.045, "late": 0.12}
                for kind in EVENT_KINDS:
                    times = np.asarray(ev.get(kind, []), dtype=float)
                    if times.size == 0:
                        continue
                    xs_ev = np.interp(times, t, dist, left=np.nan, right=np.nan) if x == "distance" else times - t[0]
                    h = ax.scatter(xs_ev, np.full(times.size, rows[kind]), transform=trans, linewidths=0.6,
                                   zorder=4, clip_on=False, **marks[kind])
                    handles.setdefault(f"{kind} measurement", h)
            if success_m is not None:
                ax.axhline(success_m, color="0.5", linestyle=":", linewidth=0.7)
            ax.set_yscale("log")
            ax.set_ylim(floor, ymax)
            ax.axhspan(floor, ymin, color="0.96", zorder=0, linewidth=0)
            ax.grid(True, which="major")
            ax.set_title(est, loc="left", color=styles[members[0]].color, fontweight="bold", pad=2)
            ax.set_ylabel("error (m)")
        axes[-1, 0].set_xlabel("distance flown (m)" if x == "distance" else "time (s)")
        fig.suptitle(title or "causal (dashed) vs smoothed (solid) 3D error", fontsize=fs.font_pt)
        labels = list(handles)
        if success_m is not None:
            from matplotlib.lines import Line2D

            handles[f"{success_m:g} m"] = Line2D([], [], color="0.5", linestyle=":", linewidth=0.7)
            labels.append(f"{success_m:g} m")
        legend_below(fig, [handles[k] for k in labels], labels, ncol=3)
    return _save(fig, out_stem, fs)


def smoothing_gains(flights: dict[str, dict[str, dict]], key: str = "mean") -> dict[str, dict[str, float]]:
    """``{flight: {method: summary}}`` -> ``{estimator: {flight: causal - smoothed ape[key]}}``.

    Only estimators with both outputs; positive where hindsight lowered the error.
    """
    gains: dict[str, dict[str, float]] = {}
    for flight, methods in flights.items():
        for est, members in _by_estimator(list(methods)).items():
            c = next((methods[m] for m in members if m.endswith("/causal")), None)
            s = next((methods[m] for m in members if m.endswith("/smoothed")), None)
            if c and s and c.get("ape") and s.get("ape"):
                gains.setdefault(est, {})[flight] = float(c["ape"][key] - s["ape"][key])
    return gains


def plot_smoothing_gain(flights: dict[str, dict[str, dict]], out_stem: str | Path, *, key: str = "mean",
                        styles: dict[str, MethodStyle] | None = None, style: str | FigureStyle = "paper",
                        title: str | None = None) -> list[Path]:
    """Smoothed-minus-causal gain per flight: causal mean 3D error minus smoothed, bars per estimator."""
    fs = figure_style(style)
    gains = smoothing_gains(flights, key)
    names = [n for m in flights.values() for n in m]
    styles = _styles(list(dict.fromkeys(names)), styles)
    flight_names = list(flights)
    ests = [e for e in dict.fromkeys(split_method(n)[0] for n in order(dict.fromkeys(names))) if e in gains]
    with context(fs) as plt:
        h = max(1.6, 0.1 * len(flight_names) * max(1, len(ests)) + 1.1)
        fig, ax = plt.subplots(figsize=(fs.width_in, h * fs.width_in / 3.5), layout="constrained")
        n = max(1, len(ests))
        width = 0.8 / n
        for k, est in enumerate(ests):
            st = styles[next(m for m in names if split_method(m)[0] == est)]
            ys = np.arange(len(flight_names)) + (k - (n - 1) / 2) * width
            vals = [gains[est].get(f, np.nan) for f in flight_names]
            bars = ax.barh(ys, vals, height=width * 0.9, color=st.color, label=est)
            _tag(list(bars), est)
        ax.axvline(0, color="black", linewidth=0.6)
        ax.set_yticks(range(len(flight_names)), flight_names)
        ax.invert_yaxis()
        ax.set_xlabel("causal − smoothed mean 3D error (m)\n(> 0: smoothing helps)")
        ax.grid(True, axis="x")
        if not ests:
            ax.text(0.5, 0.5, "no estimator with both causal and smoothed output", transform=ax.transAxes,
                    ha="center", va="center")
        ax.set_title(title or "what hindsight buys, per flight")
        legend_below(fig, *ax.get_legend_handles_labels())
    return _save(fig, out_stem, fs)


def plot_nees(series: dict[str, tuple[np.ndarray, np.ndarray]], out_stem: str | Path, *, dof: int = 6,
              styles: dict[str, MethodStyle] | None = None, style: str | FigureStyle = "paper",
              title: str | None = None) -> list[Path]:
    """NEES over time ``{method: (t, nees)}`` (NaN where no covariance), one panel per estimator.

    Grey band: the two-sided 95 % chi-square interval of one pose's NEES (dof degrees of
    freedom); dotted line: its expectation (= dof, a consistent estimator).
    """
    from scipy.stats import chi2

    fs = figure_style(style)
    styles = _styles(list(series), styles)
    groups = _by_estimator(list(series))
    lo, hi = chi2.ppf([0.025, 0.975], dof)
    n = max(1, len(groups))
    with context(fs) as plt:
        fig, axes = plt.subplots(n, 1, figsize=(fs.width_in, fs.width_in * (0.2 + 0.32 * n)), sharex=True,
                                 squeeze=False, layout="constrained")
        starts = [float(t[0]) for t, _ in series.values() if len(t)]
        t0 = min(starts) if starts else 0.0
        finite = np.concatenate([v[np.isfinite(v) & (v > 0)] for _, v in series.values()] + [np.array([lo, hi])])
        ylim = (max(1e-2, 0.5 * float(np.min(finite))), 2.0 * float(np.max(finite)))
        handles: dict[str, Any] = {}
        for ax, (est, members) in zip(axes[:, 0], groups.items()):
            band = ax.axhspan(lo, hi, color="0.88", zorder=0)
            handles.setdefault(f"95 % χ²({dof})", band)
            exp = ax.axhline(dof, color="0.4", linestyle=":", linewidth=0.7)
            handles.setdefault(f"expected ({dof})", exp)
            for name in members:
                st = styles[name]
                t, v = series[name]
                ok = np.isfinite(v)
                (line,) = ax.plot(np.asarray(t)[ok] - t0, np.asarray(v)[ok], color=st.color, linestyle=st.linestyle,
                                  linewidth=0.8 * fs.line_pt)
                _tag(line, name)
                handles.setdefault(st.output or "estimate", line)
            ax.set_yscale("log")
            ax.set_ylim(*ylim)
            ax.set_ylabel("NEES")
            ax.set_title(est, loc="left", color=styles[members[0]].color, fontweight="bold", pad=2)
        axes[-1, 0].set_xlabel("time (s)")
        fig.suptitle(title or f"NEES over time ({dof}-DoF pose)", fontsize=fs.font_pt)
        legend_below(fig, list(handles.values()), list(handles), ncol=4)
    return _save(fig, out_stem, fs)


# --- trajectories -------------------------------------------------------------------------

def background_from_site(site) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """(image, extent ``(e_min, e_max, n_min, n_max)``) of a ``Site``'s satellite layer."""
    grid = site.grid
    if all(hasattr(grid, a) for a in ("e_min", "n_max", "gsd_m", "width", "height")):
        e_min, n_max = float(grid.e_min), float(grid.n_max)
        extent = (e_min, e_min + grid.width * grid.gsd_m, n_max - grid.height * grid.gsd_m, n_max)
    else:  # shapely-style (minx, miny, maxx, maxy)
        e0, n0, e1, n1 = (float(v) for v in grid.bounds_enu)
        extent = (e0, e1, n0, n1)
    return np.asarray(site.satellite), extent


def _crop_background(image: np.ndarray, extent, view, max_px: int = MAX_BACKGROUND_PX) -> tuple[np.ndarray, tuple]:
    """Cut the image to the view window and subsample it to at most ``max_px`` on its long side."""
    h, w = image.shape[:2]
    e0, e1, n0, n1 = extent
    gx, gy = (e1 - e0) / w, (n1 - n0) / h
    c0 = int(np.clip(np.floor((view[0] - e0) / gx), 0, w))
    c1 = int(np.clip(np.ceil((view[1] - e0) / gx), 0, w))
    r0 = int(np.clip(np.floor((n1 - view[3]) / gy), 0, h))
    r1 = int(np.clip(np.ceil((n1 - view[2]) / gy), 0, h))
    if c1 <= c0 or r1 <= r0:
        return image[:0, :0], extent
    step = max(1, int(np.ceil(max(c1 - c0, r1 - r0) / max_px)))
    crop = image[r0:r1:step, c0:c1:step]
    return crop, (e0 + c0 * gx, e0 + c1 * gx, n1 - r1 * gy, n1 - r0 * gy)


def _view(point_sets, margin_m: float | None):
    pts = [np.asarray(p)[:, :2] for p in point_sets if p is not None and len(p)]
    allp = np.concatenate(pts) if pts else np.zeros((1, 2))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = margin_m if margin_m is not None else max(0.08 * float(np.max(hi - lo)), 20.0)
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def _background_px(width_in: float, fs: FigureStyle) -> int:
    """Background pixels worth keeping for a panel ``width_in`` wide: 1.5x the print resolution."""
    return int(min(MAX_BACKGROUND_PX, 1.5 * width_in * fs.dpi))


def _draw_background(ax, image, extent, view, max_px: int = MAX_BACKGROUND_PX):
    if image is None:
        return
    crop, crop_extent = _crop_background(np.asarray(image), extent, view, max_px)
    if crop.size:
        ax.imshow(crop, extent=crop_extent, origin="upper", interpolation="bilinear", zorder=0)


def _axis_labels(ax, plane: str):
    ax.set_xlabel("E (m)" if plane == "xy" else f"{plane[0]} (m)")
    ax.set_ylabel("N (m)" if plane == "xy" else f"{plane[1]} (m)")


def _resolve_background(site, image, extent):
    if site is not None and image is None:
        image, extent = background_from_site(site)
    if image is not None and extent is None:
        raise ValueError("a background image needs its extent (e_min, e_max, n_min, n_max)")
    return image, extent


def plot_trajectories(
    estimates: dict[str, np.ndarray],
    out_stem: str | Path,
    *,
    gt: np.ndarray | None = None,
    site=None,
    image: np.ndarray | None = None,
    extent: tuple[float, float, float, float] | None = None,
    title: str | None = None,
    styles: dict[str, MethodStyle] | None = None,
    style: str | FigureStyle = "paper",
    margin_m: float | None = None,
    plane: str = "xy",
    colors: Any = None,
) -> list[Path]:
    """Map-space trajectories ``{name: (N, 3) positions}`` over the satellite image.

    The background comes from ``site`` (``.satellite`` and ``.grid``), or from ``image``
    with ``extent = (e_min, e_max, n_min, n_max)`` in site metres (north up); without
    either, the trajectories are drawn on a plain grid. ``plane`` picks the drawn axes:
    ``xy`` (E, N: the site frame) or ``xz`` (the ground plane of camera-frame data such
    as KITTI's). ``colors`` is ignored (colours come from the style).
    """
    fs = figure_style(style)
    styles = _styles(list(estimates), styles)
    image, extent = _resolve_background(site, image, extent)
    ax_ids = PLANES[plane][0]
    est2 = {n: np.asarray(p)[:, ax_ids] for n, p in estimates.items()}
    g = None if gt is None else np.asarray(gt)[:, ax_ids]
    view = _view([*est2.values(), g], margin_m)
    with context(fs) as plt:
        aspect = (view[3] - view[2]) / max(view[1] - view[0], 1e-9)
        fig, ax = plt.subplots(figsize=fs.size(min(1.4, max(0.5, aspect)) + 0.25), layout="constrained")
        _draw_background(ax, image, extent, view, _background_px(fs.width_in, fs))
        if g is not None:
            from matplotlib import patheffects

            # white with a dark rim: visible on the orthophoto, on paper and in the legend
            ax.plot(g[:, 0], g[:, 1], color="white" if image is not None else "0.8", linewidth=2.2 * fs.line_pt,
                    zorder=1, label="ground truth",
                    path_effects=[patheffects.Stroke(linewidth=2.2 * fs.line_pt + 1.2, foreground="0.25"),
                                  patheffects.Normal()])
            ax.plot(g[0, 0], g[0, 1], marker="o", color="black", markersize=3 * fs.line_pt, zorder=4)
        for name in order(est2):
            p, st = est2[name], styles[name]
            _tag(ax.plot(p[:, 0], p[:, 1], color=st.color, linestyle=st.linestyle, linewidth=0.9 * fs.line_pt,
                         label=name, zorder=3), name)
        ax.set_xlim(view[0], view[1])
        ax.set_ylim(view[2], view[3])
        ax.set_aspect("equal")
        _axis_labels(ax, plane)
        if image is None:
            ax.grid(True)
        ax.set_title(title or ("trajectories (site ENU)" if plane == "xy" else f"trajectories ({plane} plane)"))
        legend_below(fig, *ax.get_legend_handles_labels())
    return _save(fig, out_stem, fs)


def lost_stretches(errors: np.ndarray, lost_m: float = LOST_M) -> list[tuple[int, int]]:
    """Index ranges ``[i, j)`` of consecutive poses with error above ``lost_m``."""
    bad = np.concatenate([[False], np.asarray(errors) > lost_m, [False]])
    edges = np.flatnonzero(np.diff(bad.astype(int)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def plot_error_map(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    out_stem: str | Path,
    *,
    gt: np.ndarray | None = None,
    site=None,
    image: np.ndarray | None = None,
    extent: tuple[float, float, float, float] | None = None,
    lost_m: float = LOST_M,
    plane: str = "xy",
    style: str | FigureStyle = "paper",
    title: str | None = None,
    margin_m: float | None = None,
) -> list[Path]:
    """Each method's trajectory ``{name: ((N, 3) positions, (N,) error)}`` coloured by its error.

    One panel per method, shared colour scale (viridis, log, capped at ``lost_m``); lost
    stretches (error above ``lost_m``) are drawn over it as black-and-white dashes, so
    they stand out without relying on colour.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    fs = figure_style(style)
    image, extent = _resolve_background(site, image, extent)
    ax_ids = PLANES[plane][0]
    names = order(series)
    pos = {n: np.asarray(series[n][0])[:, ax_ids] for n in names}
    g = None if gt is None else np.asarray(gt)[:, ax_ids]
    view = _view([*pos.values(), g], margin_m)
    allerr = np.concatenate([np.asarray(series[n][1]) for n in names]) if names else np.array([1.0])
    vmin = max(0.1, float(np.percentile(allerr, 2))) if allerr.size else 0.1
    norm = LogNorm(vmin=min(vmin, lost_m / 10), vmax=lost_m)
    ncol = 1 if len(names) <= 1 else 2
    nrow = max(1, int(np.ceil(len(names) / ncol)))
    aspect = (view[3] - view[2]) / max(view[1] - view[0], 1e-9)
    panel_w = fs.width_in / ncol
    with context(fs) as plt:
        fig, axes = plt.subplots(nrow, ncol, figsize=(fs.width_in, nrow * panel_w * min(1.4, max(0.5, aspect)) + 0.8),
                                 squeeze=False, layout="constrained")
        mappable = None
        for ax, name in zip(axes.ravel(), names):
            p, err = pos[name], np.asarray(series[name][1], dtype=float)
            _draw_background(ax, image, extent, view, _background_px(panel_w, fs))
            if image is not None:  # wash the photo out: the error colours must dominate
                ax.add_patch(Rectangle((view[0], view[2]), view[1] - view[0], view[3] - view[2], color="white",
                                       alpha=0.55, zorder=0.5, linewidth=0))
            if g is not None:
                ax.plot(g[:, 0], g[:, 1], color="0.3", linewidth=0.5 * fs.line_pt, linestyle=(0, (1, 1.5)), zorder=2)
            # At most MAX_TRACK_SEGMENTS coloured pieces per track: a 30 Hz flight has tens of
            # thousands of poses, which would bloat the PDF/SVG without a visible difference.
            step = max(1, int(np.ceil(len(p) / MAX_TRACK_SEGMENTS)))
            idx = np.unique(np.r_[np.arange(0, len(p), step), len(p) - 1])
            seg = np.stack([p[idx[:-1]], p[idx[1:]]], axis=1)
            piece_err = np.array([err[a:b + 1].mean() for a, b in zip(idx[:-1], idx[1:])])
            lc = LineCollection(seg, cmap="viridis", norm=norm, linewidths=1.8 * fs.line_pt, zorder=3,
                                capstyle="round")
            lc.set_array(np.clip(piece_err, norm.vmin, lost_m))
            ax.add_collection(lc)
            mappable = lc
            for a, b in lost_stretches(err, lost_m):
                q = p[max(0, a - 1):b]
                ax.plot(q[:, 0], q[:, 1], color="white", linewidth=2.6 * fs.line_pt, zorder=4, solid_capstyle="butt")
                ax.plot(q[:, 0], q[:, 1], color="black", linewidth=2.6 * fs.line_pt, zorder=5, linestyle=(0, (2, 2)))
            share = float(np.mean(err > lost_m)) if err.size else 0.0
            ax.set_title(f"{name}  (lost {100 * share:.0f} %)", fontsize=fs.font_pt * 0.9)
            ax.set_xlim(view[0], view[1])
            ax.set_ylim(view[2], view[3])
            ax.set_aspect("equal")
            ax.tick_params(labelsize=fs.font_pt * 0.75)
            if image is None:
                ax.grid(True)
        for ax in axes.ravel()[len(names):]:
            ax.set_visible(False)
        if mappable is not None:
            cb = fig.colorbar(mappable, ax=axes.ravel().tolist(), location="bottom", shrink=0.8, aspect=30,
                              extend="max")
            cb.set_label(f"3D error (m); dashed black/white: lost (> {lost_m:g} m)")
        fig.suptitle(title or "trajectories coloured by error", fontsize=fs.font_pt)
        if not names:
            axes[0, 0].text(0.5, 0.5, "no trajectory", transform=axes[0, 0].transAxes, ha="center")
    return _save(fig, out_stem, fs)


def plot_altitude(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    out_stem: str | Path,
    *,
    gt: tuple[np.ndarray, np.ndarray] | None = None,
    xlabel: str = "time (s)",
    ylabel: str = "altitude U (m)",
    title: str | None = None,
    styles: dict[str, MethodStyle] | None = None,
    style: str | FigureStyle = "paper",
    colors: Any = None,
) -> list[Path]:
    """Altitude profiles ``{name: (x, U)}`` (x: time or distance), ground truth in grey."""
    fs = figure_style(style)
    styles = _styles(list(series), styles)
    with context(fs) as plt:
        fig, ax = plt.subplots(figsize=fs.size(0.55), layout="constrained")
        if gt is not None:
            ax.plot(gt[0], gt[1], color="0.6", linewidth=2.0 * fs.line_pt, label="ground truth", zorder=1)
        for name in order(series):
            x, z = series[name]
            st = styles[name]
            _tag(ax.plot(x, z, color=st.color, linestyle=st.linestyle, linewidth=0.9 * fs.line_pt, label=name), name)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True)
        ax.set_title(title or "altitude profile")
        legend_below(fig, *ax.get_legend_handles_labels())
    return _save(fig, out_stem, fs)


def _as_events(value) -> dict[str, np.ndarray]:
    """``(times, accepted flags)`` or ``{"accepted", "rejected", "late"}`` -> the dict form."""
    if isinstance(value, dict):
        return {k: np.asarray(value.get(k, []), dtype=float) for k in EVENT_KINDS}
    times, flags = (np.asarray(a) for a in value)
    flags = flags.astype(bool)
    return {"accepted": times[flags].astype(float), "rejected": times[~flags].astype(float), "late": np.zeros(0)}


def plot_error_vs_distance(
    series: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    out_stem: str | Path,
    *,
    updates: dict[str, Any] | None = None,
    success_m: float | None = None,
    title: str | None = None,
    styles: dict[str, MethodStyle] | None = None,
    style: str | FigureStyle = "paper",
    colors: Any = None,
) -> list[Path]:
    """3D error against distance flown, all methods on one axis: ``{name: (t, distance_m, error_m)}``.

    ``updates`` maps a method to ``(update times, accepted flags)`` or to
    ``{"accepted", "rejected", "late": times}``; each method's updates are a rug row under
    the curves (accepted: ticks in its colour, rejected: black crosses, late: grey triangles).
    """
    fs = figure_style(style)
    styles = _styles(list(series), styles)
    updates = {k: _as_events(v) for k, v in (updates or {}).items()}
    names = order(series)
    with context(fs) as plt:
        fig, ax = plt.subplots(figsize=fs.size(0.62), layout="constrained")
        ymax = max([float(np.max(e)) for _, _, e in series.values() if len(e)] + [1.0])
        with_up = [n for n in names if n in updates]
        for name in names:
            st = styles[name]
            t, dist, err = series[name]
            _tag(ax.plot(dist, err, color=st.color, linestyle=st.linestyle, linewidth=0.9 * fs.line_pt, label=name),
                 name)
        for k, name in enumerate(with_up):
            t, dist, _ = series[name]
            y = -ymax * (0.05 + 0.06 * k)  # each method's marks in its own row below zero
            ev = updates[name]
            for kind, mk in (("accepted", dict(marker="|", color=styles[name].color, s=12 * fs.line_pt)),
                             ("rejected", dict(marker="x", color="black", s=8 * fs.line_pt)),
                             ("late", dict(marker="v", color="0.45", s=8 * fs.line_pt))):
                times = ev[kind]
                if times.size:
                    d = np.interp(times, t, dist, left=np.nan, right=np.nan)
                    ax.scatter(d, np.full(times.size, y), linewidths=0.6, label=f"{name}: {kind} ({times.size})", **mk)
        if success_m is not None and success_m < 2 * ymax:
            ax.axhline(success_m, color="0.5", linestyle=":", linewidth=0.7, label=f"{success_m:g} m")
        ax.set_xlabel("distance flown (m)")
        ax.set_ylabel("3D error (m)")
        ax.grid(True)
        if with_up:  # the update rows live below zero: no negative error ticks
            top = ax.get_ylim()[1]
            ax.set_yticks([t for t in ax.get_yticks() if 0 <= t <= top])
        ax.set_title(title or "3D error vs distance flown")
        legend_below(fig, *ax.get_legend_handles_labels())
    return _save(fig, out_stem, fs)
