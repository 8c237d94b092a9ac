"""Publication plots (matplotlib, Agg backend), each saved as PNG and PDF.

* :func:`plot_rpe_vs_length`: the drift figure: translation RPE versus segment length,
  one colour per method, the median of all pairs of all trajectories as a line, shaded
  25-75% and 5-95% bands, faint per-trajectory median traces.
* :func:`plot_trajectories`: map-space (E, N) trajectories over the site's satellite image.
* :func:`plot_altitude`: altitude profiles against time.
* :func:`plot_error_vs_distance`: 3D error against distance flown, with accepted and
  rejected map updates marked.

The functions take plain arrays; a ``Site`` (``aeromap_fg.site``) is used only through
its ``satellite`` and ``grid`` attributes, so this module never imports the site module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

# Long side of the satellite crop drawn behind trajectories, in pixels: enough for print.
MAX_BACKGROUND_PX = 3000

# Drawing planes: (horizontal axes, (height axis, sign)). "xz" is the ground plane of
# camera-frame trajectories (KITTI: x right, y down, z forward), whose height is -y.
PLANES = {"xy": ([0, 1], (2, 1.0)), "xz": ([0, 2], (1, -1.0))}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def method_colors(names: Sequence[str]) -> dict[str, Any]:
    """A stable colour per method name (tab10, in the given order)."""
    plt = _pyplot()
    cmap = plt.get_cmap("tab10")
    return {name: cmap(i % 10) for i, name in enumerate(names)}


def save_figure(fig, out_stem: str | Path, dpi: int = 150) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` and ``<stem>.pdf``, close it and return the paths."""
    plt = _pyplot()
    stem = Path(out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=dpi, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    plt.close(fig)
    return paths


def plot_rpe_vs_length(
    curves: dict[str, Sequence[dict[float, np.ndarray]]],
    out_stem: str | Path,
    *,
    percent: bool = False,
    title: str | None = None,
    colors: dict[str, Any] | None = None,
) -> list[Path]:
    """Drift figure from ``{method: [per-trajectory {length: translation errors (m)}]}``.

    Bands and the median use all pairs of all trajectories pooled at each length; each
    trajectory adds a faint line through its own median. ``percent`` divides errors by
    the segment length (drift in % of distance flown).
    """
    plt = _pyplot()
    colors = colors or method_colors(list(curves))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    drawn = 0
    for name, trajectories in curves.items():
        lengths = sorted({L for traj in trajectories for L, e in traj.items() if len(e)})
        if not lengths:
            continue
        scale = {L: (100.0 / L if percent else 1.0) for L in lengths}
        pooled = [np.concatenate([traj[L] for traj in trajectories if L in traj and len(traj[L])]) * scale[L] for L in lengths]
        q = np.array([np.percentile(p, [5, 25, 50, 75, 95]) for p in pooled])
        c = colors[name]
        ax.fill_between(lengths, q[:, 0], q[:, 4], color=c, alpha=0.12, linewidth=0)
        ax.fill_between(lengths, q[:, 1], q[:, 3], color=c, alpha=0.30, linewidth=0)
        if len(trajectories) > 1:
            for traj in trajectories:
                Ls = [L for L in lengths if L in traj and len(traj[L])]
                ax.plot(Ls, [np.median(traj[L]) * scale[L] for L in Ls], color=c, alpha=0.35, linewidth=0.7)
        ax.plot(lengths, q[:, 2], color=c, linewidth=2.0, marker="o", markersize=3.5,
                label=f"{name} (n={len(trajectories)})" if len(trajectories) > 1 else name)
        drawn += 1
    ax.set_xlabel("segment length (m)")
    ax.set_ylabel("translation RPE (% of length)" if percent else "translation RPE (m)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if drawn:
        ax.legend(fontsize=8, loc="upper left")
    else:
        ax.text(0.5, 0.5, "no segment of the requested lengths", transform=ax.transAxes, ha="center")
    ax.set_title(title or "RPE vs segment length (median, 25-75% and 5-95% bands)", fontsize=10)
    return save_figure(fig, out_stem)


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


def _crop_background(image: np.ndarray, extent, view) -> tuple[np.ndarray, tuple]:
    """Cut the image to the view window and subsample it to at most MAX_BACKGROUND_PX."""
    h, w = image.shape[:2]
    e0, e1, n0, n1 = extent
    gx, gy = (e1 - e0) / w, (n1 - n0) / h
    c0 = int(np.clip(np.floor((view[0] - e0) / gx), 0, w))
    c1 = int(np.clip(np.ceil((view[1] - e0) / gx), 0, w))
    r0 = int(np.clip(np.floor((n1 - view[3]) / gy), 0, h))
    r1 = int(np.clip(np.ceil((n1 - view[2]) / gy), 0, h))
    if c1 <= c0 or r1 <= r0:
        return image[:0, :0], extent
    step = max(1, int(np.ceil(max(c1 - c0, r1 - r0) / MAX_BACKGROUND_PX)))
    crop = image[r0:r1:step, c0:c1:step]
    return crop, (e0 + c0 * gx, e0 + c1 * gx, n1 - r1 * gy, n1 - r0 * gy)


def plot_trajectories(
    estimates: dict[str, np.ndarray],
    out_stem: str | Path,
    *,
    gt: np.ndarray | None = None,
    site=None,
    image: np.ndarray | None = None,
    extent: tuple[float, float, float, float] | None = None,
    title: str | None = None,
    colors: dict[str, Any] | None = None,
    margin_m: float | None = None,
    plane: str = "xy",
) -> list[Path]:
    """Map-space trajectories ``{name: (N, 3) positions}`` over the satellite image.

    The background comes from ``site`` (``.satellite`` and ``.grid``), or from ``image``
    with ``extent = (e_min, e_max, n_min, n_max)`` in site metres (north up); without
    either, the trajectories are drawn on a plain grid. ``plane`` picks the drawn axes:
    ``xy`` (E, N: the site frame) or ``xz`` (the ground plane of camera-frame data such
    as KITTI's).
    """
    plt = _pyplot()
    colors = colors or method_colors(list(estimates))
    if site is not None and image is None:
        image, extent = background_from_site(site)
    if image is not None and extent is None:
        raise ValueError("a background image needs its extent (e_min, e_max, n_min, n_max)")
    ax_ids = PLANES[plane][0]
    estimates = {n: np.asarray(p)[:, ax_ids] for n, p in estimates.items()}
    gt = None if gt is None else np.asarray(gt)[:, ax_ids]
    pts = [np.asarray(p)[:, :2] for p in estimates.values()] + ([np.asarray(gt)[:, :2]] if gt is not None else [])
    allp = np.concatenate([p for p in pts if len(p)]) if any(len(p) for p in pts) else np.zeros((1, 2))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = margin_m if margin_m is not None else max(0.08 * float(np.max(hi - lo)), 20.0)
    view = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    if image is not None:
        crop, crop_extent = _crop_background(np.asarray(image), extent, view)
        if crop.size:
            ax.imshow(crop, extent=crop_extent, origin="upper", interpolation="bilinear", zorder=0)
    if gt is not None:
        g = np.asarray(gt)
        ax.plot(g[:, 0], g[:, 1], color="white" if image is not None else "black", linewidth=2.6, alpha=0.9, zorder=1)
        ax.plot(g[:, 0], g[:, 1], color="black", linewidth=1.2, linestyle="--", label="ground truth", zorder=2)
        ax.plot(g[0, 0], g[0, 1], marker="o", color="black", markersize=6, zorder=4)
    for name, p in estimates.items():
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], color=colors[name], linewidth=1.3, label=name, zorder=3)
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[2], view[3])
    ax.set_aspect("equal")
    ax.set_xlabel("E (m)" if plane == "xy" else f"{plane[0]} (m)")
    ax.set_ylabel("N (m)" if plane == "xy" else f"{plane[1]} (m)")
    if image is None:
        ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)
    ax.set_title(title or ("trajectories (site ENU)" if plane == "xy" else f"trajectories ({plane} plane)"), fontsize=10)
    return save_figure(fig, out_stem)


def plot_altitude(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    out_stem: str | Path,
    *,
    gt: tuple[np.ndarray, np.ndarray] | None = None,
    xlabel: str = "time (s)",
    ylabel: str = "altitude U (m)",
    title: str | None = None,
    colors: dict[str, Any] | None = None,
) -> list[Path]:
    """Altitude profiles ``{name: (x, U)}`` (x: time or distance), ground truth in black."""
    plt = _pyplot()
    colors = colors or method_colors(list(series))
    fig, ax = plt.subplots(figsize=(7.0, 3.4))
    if gt is not None:
        ax.plot(gt[0], gt[1], color="black", linewidth=1.4, linestyle="--", label="ground truth")
    for name, (x, z) in series.items():
        ax.plot(x, z, color=colors[name], linewidth=1.1, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "altitude profile", fontsize=10)
    return save_figure(fig, out_stem)


def plot_error_vs_distance(
    series: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    out_stem: str | Path,
    *,
    updates: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
    success_m: float | None = None,
    title: str | None = None,
    colors: dict[str, Any] | None = None,
) -> list[Path]:
    """3D error against distance flown: ``{name: (t, distance_m, error_m)}``.

    ``updates`` maps a method to ``(update times, accepted flags)``: each map update is
    placed at the distance flown at its time and drawn as a tick under the curve
    (accepted: filled triangle, rejected: red cross).
    """
    plt = _pyplot()
    colors = colors or method_colors(list(series))
    updates = updates or {}
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ymax = max([float(np.max(e)) for _, _, e in series.values() if len(e)] + [1.0])
    n_up = sum(1 for n in series if n in updates)
    for k, (name, (t, dist, err)) in enumerate(series.items()):
        c = colors[name]
        ax.plot(dist, err, color=c, linewidth=1.1, label=name)
        if name in updates:
            ut, acc = (np.asarray(a) for a in updates[name])
            acc = acc.astype(bool)
            ud = np.interp(ut, t, dist, left=np.nan, right=np.nan)
            # Stack each method's marks in its own row below zero.
            y = -ymax * (0.05 + 0.06 * k) if n_up > 1 else -0.05 * ymax
            ax.scatter(ud[acc], np.full(acc.sum(), y), marker="^", s=10, color=c, linewidths=0,
                       label=f"{name}: accepted updates ({int(acc.sum())})")
            ax.scatter(ud[~acc], np.full((~acc).sum(), y), marker="x", s=14, color="red", linewidths=0.8,
                       label=f"{name}: rejected updates ({int((~acc).sum())})")
    if success_m is not None and success_m < 2 * ymax:
        ax.axhline(success_m, color="gray", linestyle=":", linewidth=1, label=f"success threshold {success_m:g} m")
    ax.set_xlabel("distance flown (m)")
    ax.set_ylabel("3D error (m)")
    ax.grid(True, alpha=0.3)
    if n_up:  # the update rows live below zero: no negative error ticks
        top = ax.get_ylim()[1]
        ax.set_yticks([t for t in ax.get_yticks() if 0 <= t <= top])
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.set_title(title or "3D error vs distance flown", fontsize=10)
    return save_figure(fig, out_stem)
