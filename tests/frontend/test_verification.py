"""Geometric verification (USAC MAGSAC) and the pseudo success criterion."""

from __future__ import annotations

import numpy as np

from aeromap_fg.frontend.verification import centre_error_m, project_points, pseudo_success, verify


def _correspondences(rng, H, n=200, outliers=0.4):
    p0 = rng.uniform(0, 300, (n, 2))
    p1 = project_points(H, p0) + rng.normal(0, 0.5, (n, 2))
    k = int(outliers * n)
    p1[:k] = rng.uniform(0, 300, (k, 2))
    return p0, p1, k


def test_homography_recovered_with_outliers():
    rng = np.random.default_rng(0)
    H = np.array([[0.9, -0.3, 20.0], [0.35, 0.95, -10.0], [1e-4, -2e-4, 1.0]])
    p0, p1, k = _correspondences(rng, H)
    v = verify(p0, p1, "homography", 3.0)
    assert v.ok
    assert v.inliers[:k].mean() < 0.1 and v.inliers[k:].mean() > 0.9
    grid = np.array([[0, 0], [300, 0], [150, 150], [0, 300]], float)
    assert np.max(np.abs(project_points(v.matrix, grid) - project_points(H, grid))) < 2.0


def test_fundamental_and_too_few_points():
    rng = np.random.default_rng(1)
    H = np.eye(3)
    H[:2, 2] = [5, 3]
    p0, p1, _ = _correspondences(rng, H, outliers=0.2)
    p1 += rng.normal(0, 0.1, p1.shape)
    assert verify(p0, p1, "fundamental", 2.0).matrix is not None
    assert not verify(p0[:3], p1[:3]).ok


def test_pseudo_success_uses_tile_to_map_and_the_radius():
    rng = np.random.default_rng(2)
    H = np.array([[1.0, 0.1, 5.0], [-0.1, 1.0, 8.0], [0, 0, 1.0]])
    p0, p1, _ = _correspondences(rng, H, outliers=0.3)
    tile_to_map = np.array([[2.0, 0, 100.0], [0, 2.0, 50.0], [0, 0, 1.0]])
    centre_tile = project_points(H, np.array([[149.5, 149.5]]))[0]
    true_map = tile_to_map[:2, :2] @ centre_tile + tile_to_map[:2, 2]
    ok, err, n_inl = pseudo_success(p0, p1, tile_to_map, (300, 300), true_map, gsd_m=0.5, success_m=20)
    assert ok and err < 1.0 and n_inl > 100
    ok, err, _ = pseudo_success(p0, p1, tile_to_map, (300, 300), true_map + [100.0, 0.0], gsd_m=0.5, success_m=20)
    assert not ok and abs(err - 50.0) < 1.0
    assert centre_error_m(np.zeros((3, 3)), (300, 300), true_map, 0.5) == float("inf")
