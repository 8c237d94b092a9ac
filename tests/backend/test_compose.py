"""Batched odometry composition equals the step-by-step arithmetic it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg import lie
from aeromap_fg.backend import make_estimator
from aeromap_fg.backend.base import OdometryBlock
from aeromap_fg.backend.compose import chain, exp_se3, inv
from aeromap_fg.errors import InputError
from aeromap_fg.types import Estimate
from tests.backend.helpers import scenario


def _random_chain(m, seed=0):
    rng = np.random.default_rng(seed)
    U = np.array([lie.exp_se3(np.r_[rng.normal(0, 0.02, 3), rng.normal([0.3, 0, 0], 0.05)]) for _ in range(m)])
    Q = np.array([np.diag(rng.uniform(1e-6, 1e-3, 6)) for _ in range(m)])
    return U, Q


@pytest.mark.parametrize("m", [1, 5, 64, 65, 300])
def test_chain_equals_sequential_propagation(m):
    U, Q = _random_chain(m, seed=m)
    C0 = np.diag([1e-4] * 3 + [2.0] * 3)
    D, C = chain(U, Q, C0)
    d, c = np.eye(4), C0.copy()
    for j in range(m):
        d, c = d @ U[j], lie.propagate_cov(c, U[j], Q[j])
        assert np.abs(D[j] - d).max() < 1e-10
        assert np.abs(C[j] - c).max() < 1e-10 * np.abs(c).max()


def test_batched_exp_and_inverse_match_gtsam():
    rng = np.random.default_rng(3)
    xi = np.vstack([rng.normal(0, 1e-8, (5, 6)), rng.normal(0, 0.5, (20, 6)) * [1, 1, 1, 20, 20, 20]])
    E = exp_se3(xi)
    for x, e in zip(xi, E):
        assert np.abs(e - lie.exp_se3(x)).max() < 1e-12
        assert np.abs(inv(e[None])[0] - lie.inv_T(e)).max() < 1e-12


@pytest.mark.parametrize("name", ["ekf", "fixed-lag", "isam2"])
def test_odometry_blocks_equal_steps_one_by_one(name):
    gt, steps, meas = scenario(duration_s=40.0, rate_hz=10.0, delay=(0.2, 0.9), outliers=0.1)
    events = sorted([(s.t_to, 0, i) for i, s in enumerate(steps)] + [(m.arrival, 1, i) for i, m in enumerate(meas)])
    out = []
    for blocks in (False, True):
        est = make_estimator(name, {"keyframe_interval_s": 0.7})
        est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
        run: list = []
        for _, kind, i in [*events, (np.inf, 1, None)]:
            if kind == 0:
                run.append(steps[i])
                continue
            if run:
                if blocks:
                    est.add_odometry_block(OdometryBlock.from_steps(run))
                else:
                    for s in run:
                        est.add_odometry(s)
                run = []
            if i is not None:
                est.add_pose(meas[i])
        est.finish()
        out.append((est.trajectory("causal"), est.trajectory("smoothed"), est.causal_covariances()[1], est.stats()))
    (c0, s0, P0, st0), (c1, s1, P1, st1) = out
    assert st0["accepted"] == st1["accepted"] > 20 and st0["rejected"] == st1["rejected"]
    assert np.abs(c0.poses - c1.poses).max() < 1e-8
    assert np.abs(s0.poses - s1.poses).max() < 1e-8
    assert P0.shape == P1.shape and np.abs(P0 - P1).max() < 1e-8 * np.abs(P0).max()


def test_a_bad_step_in_a_block_is_named_and_the_steps_before_it_kept():
    gt, steps, _ = scenario(duration_s=5.0, rate_hz=10.0)
    bad = list(steps[:20])
    T = bad[7].T_from_to.copy()
    T[0, 0] = 3.0  # not a rotation
    bad[7] = type(bad[7])(bad[7].t_from, bad[7].t_to, T, bad[7].cov_xi)
    est = make_estimator("ekf")
    est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    with pytest.raises(InputError, match="odometry step 7"):
        est.add_odometry_block(OdometryBlock.from_steps(bad))
    assert est.times.n == 8  # the initial time and the 7 good steps


def test_adjoints_is_a_deprecated_alias_of_the_batched_adjoint():
    """``compose.adjoints`` (public until it was removed without a deprecation) still gives
    ``lie.adjoint`` for each pose, with a DeprecationWarning."""
    import warnings

    from aeromap_fg import lie
    from aeromap_fg.backend import compose as comp

    rng = np.random.default_rng(3)
    T = np.array([lie.exp_se3(rng.normal(0, 0.5, 6)) for _ in range(5)])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        A = comp.adjoints(T)
    assert any(issubclass(w.category, DeprecationWarning) for w in caught)
    assert np.abs(A - np.array([lie.adjoint(x) for x in T])).max() < 1e-12


def test_compose_many_and_segments_equal_one_chain_at_a_time():
    """Segments of one timeline composed together (grouped and padded) equal ``compose`` and
    ``chain`` of each segment alone, across the 16-step padding and 64-step block edges."""
    from aeromap_fg.backend.compose import compose, compose_many, segments

    rng = np.random.default_rng(5)
    n = 300
    U = np.array([lie.exp_se3(np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 1.0, 3)]) for _ in range(n)])
    Q = np.array([np.diag(rng.uniform(1e-6, 1e-3, 6)) for _ in range(n)])
    a = np.array([0, 3, 10, 50, 100, 0, 7])
    b = np.array([1, 40, 11, 130, 299, 70, 23])
    C0 = np.array([np.diag(rng.uniform(0.1, 1.0, 6)) for _ in a])
    D, C = compose_many(U, Q, a, b, C0)
    seen = set()
    for g, Ds, Cs, valid in segments(U, Q, a, b):
        for row, s in enumerate(g):
            seen.add(int(s))
            m = b[s] - a[s]
            assert valid[row].sum() == m
            D_ref, C_ref = chain(U[a[s] + 1:b[s] + 1], Q[a[s] + 1:b[s] + 1])
            assert np.abs(Ds[row, :m] - D_ref).max() < 1e-9
            assert np.abs(Cs[row, :m] - C_ref).max() < 1e-12 * np.abs(C_ref).max()
    assert seen == set(range(len(a)))
    for s in range(len(a)):
        D_ref, C_ref = compose(U[a[s] + 1:b[s] + 1], Q[a[s] + 1:b[s] + 1], C0[s])
        assert np.abs(D[s] - D_ref).max() < 1e-9
        assert np.abs(C[s] - C_ref).max() < 1e-12 * np.abs(C_ref).max()


def test_compose_takes_one_chain_and_names_a_batch():
    """``compose`` handles one chain: batched input is refused (``compose_many`` takes many)."""
    from aeromap_fg.backend.compose import compose

    U, Q = _random_chain(5)
    D, C = compose(U, Q)
    assert D.shape == (4, 4) and C.shape == (6, 6)
    for bad in [(U[None], Q[None]), (U, Q[:4]), (U[0], Q[0])]:
        with pytest.raises(ValueError, match="one chain"):
            compose(*bad)
    with pytest.raises(ValueError, match="one chain"):
        compose(U, Q, np.zeros((2, 6, 6)))


@pytest.mark.parametrize("m", [3, 64, 300])
def test_conditional_offsets_are_the_chain_covariance_times_the_transported_vector(m):
    """``conditional_offsets`` (noise carried as vectors) equals ``C_p Ad(D_p)^T v`` with
    ``C_p`` the prefix covariance of ``chain`` and ``Ad(D_p)`` from ``lie.adjoint``."""
    from aeromap_fg.backend.compose import conditional_offsets, prefix_products

    U, Q = _random_chain(m, seed=m + 1)
    U2, Q2 = _random_chain(m, seed=m + 2)
    D = prefix_products(np.stack([U, U2]))
    v = np.random.default_rng(m).normal(size=(2, 6))
    xi = conditional_offsets(D, np.stack([Q, Q2]), v)
    for k, (u, q) in enumerate(((U, Q), (U2, Q2))):
        _, C = chain(u, q)
        for p in range(m):
            ref = C[p] @ lie.adjoint(D[k, p]).T @ v[k]
            assert np.abs(xi[k, p] - ref).max() <= 1e-9 * max(np.abs(ref).max(), 1e-12)
