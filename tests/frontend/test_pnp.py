"""RANSAC-PnP solvers, LM refinement and the covariance's consistency (NEES) and transport."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.frontend.covariance import adjoint, camera_to_body_covariance, nees, pose_error_xi
from aeromap_fg.frontend.pnp import SOLVERS, solve_pnp
from aeromap_fg.lie import exp_se3, inv_T, make_T
from tests.frontend.synthetic import body_pose, rot_zyx

K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])


def scene(rng, n=150, outliers=0.3, sigma=1.0, offset=(1500.0, -2300.0, 450.0)):
    """A nadir camera ~300 m over relief far from the origin; 2D-3D matches with outliers."""
    R = rot_zyx(np.pi + rng.normal(0, 0.05), rng.normal(0, 0.05), rng.uniform(0, 2 * np.pi))
    T = make_T(R, np.asarray(offset) + rng.normal(0, 5, 3))
    uv = np.c_[rng.uniform(0, 640, n), rng.uniform(0, 480, n)]
    depth = 300 + rng.normal(0, 20, n)
    p_c = np.c_[(uv[:, 0] - 319.5) / 500 * depth, (uv[:, 1] - 239.5) / 500 * depth, depth]
    X = p_c @ R.T + T[:3, 3]
    obs = uv + rng.normal(0, sigma, (n, 2))
    k = int(outliers * n)
    obs[:k] = np.c_[rng.uniform(0, 640, k), rng.uniform(0, 480, k)]
    return T, X, obs, k


@pytest.mark.parametrize("solver", SOLVERS)
def test_each_solver_recovers_the_pose(solver):
    rng = np.random.default_rng(4)
    T, X, obs, k = scene(rng)
    r = solve_pnp(obs, X, K, solver=solver, seed=1)
    assert r is not None and r.solver == solver
    assert np.linalg.norm(r.T_world_camera[:3, 3] - T[:3, 3]) < 2.0
    assert np.linalg.norm(pose_error_xi(r.T_world_camera, T)[:3]) < np.radians(0.5)
    assert r.inliers[:k].mean() < 0.05 and r.inliers[k:].mean() > 0.9
    assert 0.7 < r.rmse_px < 1.6


def test_large_world_offsets_are_handled_by_centring():
    rng = np.random.default_rng(5)
    T, X, obs, _ = scene(rng, outliers=0.2, offset=(612345.0, 5123456.0, 900.0))
    r = solve_pnp(obs, X, K, seed=0)
    assert r is not None and np.linalg.norm(r.T_world_camera[:3, 3] - T[:3, 3]) < 2.0


def test_covariance_is_consistent_monte_carlo_nees():
    """Mean NEES of 60 independent PnP runs must be near 6 (chi-square, 6 dof)."""
    rng = np.random.default_rng(6)
    values = []
    for _ in range(60):
        T, X, obs, _ = scene(rng, n=100, outliers=0.2, sigma=1.5)
        r = solve_pnp(obs, X, K, seed=int(rng.integers(1 << 30)))
        values.append(nees(r.T_world_camera, T, r.cov_camera))
    mean = float(np.mean(values))
    # 60 runs: the mean of chi2(6) has std sqrt(12/60) ~ 0.45.
    assert 4.8 < mean < 7.5, mean


def test_too_few_points_and_unknown_solver():
    rng = np.random.default_rng(7)
    T, X, obs, _ = scene(rng, n=5, outliers=0.0)
    assert solve_pnp(obs, X, K) is None
    from aeromap_fg.errors import ConfigError

    with pytest.raises(ConfigError):
        solve_pnp(obs, X, K, solver="nope")


def test_camera_to_body_covariance_matches_sampled_transport():
    """Sample camera-pose errors, carry them to the body pose, compare the covariances."""
    rng = np.random.default_rng(8)
    T_body_camera = make_T(rot_zyx(0.1, -0.2, 0.3) @ rot_zyx(np.pi, 0, 0), [0.3, -0.1, -0.2])
    T_world_body = body_pose(100.0, 200.0, 500.0, 0.7)
    T_world_camera = T_world_body @ T_body_camera
    A = rng.normal(size=(6, 6)) * 0.01
    cov_c = A @ A.T + np.diag([1e-4] * 3 + [1e-2] * 3)
    xs = rng.multivariate_normal(np.zeros(6), cov_c, 4000)
    xb = np.array([pose_error_xi(T_world_body, T_world_camera @ exp_se3(x) @ inv_T(T_body_camera)) for x in xs])
    sampled = np.cov(xb.T)
    predicted = camera_to_body_covariance(cov_c, T_body_camera)
    assert np.allclose(predicted, adjoint(T_body_camera) @ cov_c @ adjoint(T_body_camera).T)
    assert np.max(np.abs(sampled - predicted)) < 0.1 * np.max(np.abs(predicted))
