"""Success rate and statistics over successful poses, alignment, association, NEES."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.evaluation import evaluate, evaluate_detailed
from aeromap_fg.evaluation.metrics import se3_log
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.lie import exp_se3, log_se3
from tests.evaluation.helpers import flight, perturbed


def test_success_rate_and_statistics_over_successful_poses():
    gt = flight(1000)
    est = perturbed(gt, 0.0)
    poses = est.poses.copy()
    err = np.linspace(0.0, 99.9, 1000)  # 3D errors 0..99.9 m along x
    poses[:, 0, 3] += err
    est = Trajectory(est.timestamps, poses)
    r = evaluate(gt, {"e": est}, success_m=50.0)["e"]
    ok = err < 50
    assert r["success_rate"] == pytest.approx(ok.mean())
    assert r["ape_successful"]["mean"] == pytest.approx(err[ok].mean())
    assert r["ape_successful"]["p95"] == pytest.approx(np.percentile(err[ok], 95))
    assert r["ape_successful"]["max"] < 50 <= r["ape"]["max"]
    assert r["ape"]["mean"] == pytest.approx(err.mean())
    r20 = evaluate(gt, {"e": est}, success_m=20.0)["e"]
    assert r20["success_rate"] == pytest.approx((err < 20).mean())


def test_no_alignment_by_default_and_se3_removes_a_rigid_offset():
    gt = flight(800)
    T = exp_se3([0, 0, 0.3, 40.0, -25.0, 3.0])
    est = Trajectory(gt.timestamps, np.einsum("ab,nbc->nac", T, gt.poses))
    none = evaluate(gt, {"e": est})["e"]
    se3 = evaluate(gt, {"e": est}, align="se3")["e"]
    assert none["ape"]["mean"] > 10
    assert se3["ape"]["max"] < 1e-6
    sim = Trajectory(gt.timestamps, gt.poses.copy())
    sim.poses[:, :3, 3] *= 1.3
    assert evaluate(gt, {"e": sim}, align="sim3")["e"]["ape"]["max"] < 1e-6
    assert evaluate(gt, {"e": sim}, align="se3")["e"]["ape"]["max"] > 1


def test_association_by_timestamp_within_tolerance():
    gt = flight(500)
    # estimate at every second pose, 4 ms late, and running past the end of the GT
    est = Trajectory(gt.timestamps[::2] + 0.004, gt.poses[::2])
    r = evaluate_detailed(gt, {"e": est})["e"]
    assert r.summary["n_matched"] == 250 and r.errors.max() < 1e-9
    with pytest.raises(InputError, match="no timestamps within"):
        evaluate(gt, {"e": Trajectory(gt.timestamps + 1e5, gt.poses)})
    with pytest.raises(InputError, match="alignment"):
        evaluate(gt, {"e": est}, align="bogus")


def test_se3_log_matches_gtsam():
    rng = np.random.default_rng(0)
    xs = rng.normal(size=(200, 6)) * [1, 1, 1, 30, 30, 30]
    xs[:5, :3] *= 1e-12  # near-identity rotations
    T = np.stack([exp_se3(x) for x in xs])
    np.testing.assert_allclose(se3_log(T), np.stack([log_se3(t) for t in T]), atol=1e-9)


def test_nees_of_a_consistent_estimator_is_six():
    """Ground truth drawn as T_est * Exp(xi), xi ~ N(0, P): mean NEES -> 6."""
    rng = np.random.default_rng(1)
    est = flight(4000)
    A = rng.normal(size=(6, 6)) * 0.3
    P = A @ A.T + np.diag([1e-4, 1e-4, 4e-4, 4.0, 4.0, 9.0])
    xi = rng.multivariate_normal(np.zeros(6), P, size=len(est))
    gt = Trajectory(est.timestamps, np.stack([T @ exp_se3(x) for T, x in zip(est.poses, xi)]))
    cov = np.repeat(P[None], len(est), axis=0)
    r = evaluate(gt, {"e": est}, covariances={"e": cov})["e"]["nees"]
    assert r["mean"] == pytest.approx(6.0, abs=0.3)
    assert r["position_mean"] == pytest.approx(3.0, abs=0.2)
    assert r["within_95"] == pytest.approx(0.95, abs=0.02)
    # an over-confident estimator (covariance 4x too small) shows NEES about 24
    r4 = evaluate(gt, {"e": est}, covariances={"e": cov / 4})["e"]["nees"]
    assert r4["mean"] == pytest.approx(24.0, rel=0.06)
    assert evaluate(gt, {"e": est})["e"]["nees"] is None
