"""Every figure is written as PNG, PDF and SVG, is not empty and not a single colour."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib.image as mpimg
import numpy as np
import pytest

from aeromap_fg.evaluation import (
    evaluate_detailed,
    plot_altitude,
    plot_error_vs_distance,
    plot_rpe_vs_length,
    plot_trajectories,
)
from aeromap_fg.evaluation.plots import background_from_site
from tests.evaluation.helpers import flight, perturbed


def _check(paths, min_png=15_000):
    png, pdf, svg = paths[:3]
    assert png.suffix == ".png" and pdf.suffix == ".pdf" and svg.suffix == ".svg"
    assert png.stat().st_size > min_png and pdf.stat().st_size > 5_000
    assert pdf.read_bytes()[:5] == b"%PDF-"
    img = mpimg.imread(png)[..., :3]
    assert img.reshape(-1, 3).std(axis=0).max() > 0.05  # not one colour
    return img


@pytest.fixture(scope="module")
def evaluations():
    gt = flight(1500, speed=10.0)
    return gt, evaluate_detailed(gt, {"ekf/causal": perturbed(gt, 2.0, walk=True, seed=2),
                                      "isam2/smoothed": perturbed(gt, 0.8, walk=True, seed=3)},
                                 lengths=(100, 200, 500, 1000, 2000))


def test_rpe_vs_length_lines_and_percent(tmp_path, evaluations):
    gt, ev = evaluations
    curves = {n: [r.rpe_errors] * 3 for n, r in ev.items()}  # three "flights" per method
    img = _check(plot_rpe_vs_length(curves, tmp_path / "rpe"))
    # percent variant
    _check(plot_rpe_vs_length(curves, tmp_path / "rpe_pct", percent=True))
    assert img.shape[0] > 300


def test_trajectories_over_a_satellite_image(tmp_path, evaluations):
    gt, ev = evaluations
    rng = np.random.default_rng(0)
    lo, hi = gt.positions[:, :2].min(0) - 500, gt.positions[:, :2].max(0) + 500
    h, w = 600, 900
    image = (rng.random((h, w, 3)) * 255).astype(np.uint8)
    image[: h // 2] //= 3  # a dark north half: the background must show in the figure
    extent = (lo[0], hi[0], lo[1], hi[1])
    est = {n: r.est_positions for n, r in ev.items()}
    with_bg = _check(plot_trajectories(est, tmp_path / "traj_img", gt=gt.positions, image=image, extent=extent))
    plain = _check(plot_trajectories(est, tmp_path / "traj_plain", gt=gt.positions))
    assert with_bg.std() > plain.std()  # textured background drawn


def test_background_from_a_site_object():
    grid = SimpleNamespace(width=400, height=300, gsd_m=0.5, e_min=-100.0, n_max=80.0)
    site = SimpleNamespace(satellite=np.zeros((300, 400, 3), np.uint8), grid=grid)
    img, extent = background_from_site(site)
    assert extent == (-100.0, 100.0, -70.0, 80.0)
    grid2 = SimpleNamespace(bounds_enu=(-100.0, -70.0, 100.0, 80.0))
    assert background_from_site(SimpleNamespace(satellite=img, grid=grid2))[1] == extent


def test_background_from_the_real_site_grid():
    grid_mod = pytest.importorskip("aeromap_fg.site.grid")
    grid = grid_mod.MapGrid(400, 300, 0.5, -100.0, 80.0)
    _, extent = background_from_site(SimpleNamespace(satellite=np.zeros((300, 400, 3), np.uint8), grid=grid))
    e0, n0, e1, n1 = grid.bounds_enu
    assert extent == pytest.approx((e0, e1, n0, n1))


def test_altitude_and_error_vs_distance_with_updates(tmp_path, evaluations):
    gt, ev = evaluations
    t0 = gt.timestamps[0]
    _check(plot_altitude({n: (r.timestamps - t0, r.est_positions[:, 2]) for n, r in ev.items()}, tmp_path / "alt",
                         gt=(gt.timestamps - t0, gt.positions[:, 2])))
    ut = gt.timestamps[::25]
    acc = np.arange(ut.size) % 4 != 0
    _check(plot_error_vs_distance({n: (r.timestamps, r.distance, r.errors) for n, r in ev.items()}, tmp_path / "err",
                                  updates={"isam2/smoothed": (ut, acc)}, success_m=50.0))


def test_background_crop_keeps_north_up_geometry():
    from aeromap_fg.evaluation import plots as P

    h, w = 200, 300  # 1 m pixels, E -100..200, N -50..150
    rows, cols = np.mgrid[0:h, 0:w]
    image = np.stack([rows, cols], axis=-1)
    crop, ext = P._crop_background(image, (-100.0, 200.0, -50.0, 150.0), (0.0, 50.0, 20.0, 100.0))
    assert ext == (0.0, 50.0, 20.0, 100.0)
    # top-left pixel of the crop: E in [0, 1), N in (99, 100] -> column 100, row 50
    assert tuple(crop[0, 0]) == (50, 100) and crop.shape[:2] == (80, 50)
    big = np.zeros((8000, 100, 3), np.uint8)
    crop, _ = P._crop_background(big, (0.0, 100.0, 0.0, 8000.0), (0.0, 100.0, 0.0, 8000.0))
    assert max(crop.shape[:2]) <= P.MAX_BACKGROUND_PX
