"""Fixed-lag with the smallest lag reproduces the delayed-state EKF; iSAM2 equals batch LM."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from tests.backend.helpers import pos_err, run, scenario


def _rot_err_deg(a, b):
    R = np.einsum("nji,njk->nik", a.poses[:, :3, :3], b.poses[:, :3, :3])
    return np.degrees(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("keyframe", [0.0, 0.7])
@pytest.mark.parametrize("delay", [0.0, (0.2, 1.8)])
def test_fixed_lag_smallest_lag_reproduces_ekf_causal(keyframe, delay):
    gt, steps, meas = scenario(duration_s=60.0, rate_hz=10.0, delay=delay)
    # smallest lag that keeps every late measurement's key (and the key before it) alive
    lag = (0.0 if delay == 0.0 else 1.8) + keyframe + (0.1 if (delay or keyframe) else 0.0)
    _, ekf = run("ekf", gt, steps, meas)
    fl_est, fl = run("fixed-lag", gt, steps, meas, {"fixed_lag": {"lag_s": lag}, "keyframe_interval_s": keyframe})
    assert fl.stats["dropped_late"] == 0 and ekf.stats["dropped_late"] == 0
    assert fl.stats["accepted"] == ekf.stats["accepted"] > 50
    if delay:
        assert ekf.stats["repropagated_steps"] > 0
        if keyframe:
            assert fl.stats["segment_splits"] > 0
    d = np.linalg.norm(ekf.causal.positions - fl.causal.positions, axis=1)
    assert d.max() < 0.10 and d.mean() < 0.05, f"EKF and fixed-lag causal differ by {d.max():.3f} m (mean {d.mean():.3f})"
    assert _rot_err_deg(ekf.causal, fl.causal).max() < 0.05
    # and the causal estimate is a real estimate, not dead reckoning
    assert pos_err(ekf.causal, gt).mean() < 3.0


def test_keyframing_does_not_change_the_smoothed_answer():
    gt, steps, meas = scenario(duration_s=60.0, rate_hz=10.0, delay=(0.2, 0.9))
    _, every = run("isam2", gt, steps, meas, {"keyframe_interval_s": 0.0})
    est, keyed = run("isam2", gt, steps, meas, {"keyframe_interval_s": 1.0})
    assert est.stats()["keys"] < 0.3 * len(gt)
    d = np.linalg.norm(every.smoothed.positions - keyed.smoothed.positions, axis=1)
    assert d.max() < 0.05, d.max()
    dc = np.linalg.norm(every.causal.positions - keyed.causal.positions, axis=1)
    assert dc.max() < 0.05
    # smoothing helps over filtering on this flight
    assert pos_err(keyed.smoothed, gt).mean() < 0.9 * pos_err(keyed.causal, gt).mean()


def test_isam2_final_estimate_equals_batch_levenberg_marquardt():
    gt, steps, meas = scenario(duration_s=60.0, rate_hz=10.0, delay=(0.2, 0.9), outliers=0.1)
    est, res = run("isam2", gt, steps, meas, {"robust": {"kernel": "cauchy", "k": 3.0, "refused_to_smoother": True},
                                              "isam2": {"relinearize_threshold": 0.001}})
    assert res.stats["refused_added_robust"] > 0
    graph, lin = est.factor_graph()
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    batch = gtsam.LevenbergMarquardtOptimizer(graph, lin, params).optimize()
    isam = est._isam.calculateEstimate()
    worst_t = worst_r = 0.0
    for k in est.key_indices():
        a, b = isam.atPose3(gtsam.symbol("x", k)), batch.atPose3(gtsam.symbol("x", k))
        xi = gtsam.Pose3.Logmap(a.between(b))
        worst_r, worst_t = max(worst_r, np.linalg.norm(xi[:3])), max(worst_t, np.linalg.norm(xi[3:]))
    assert worst_t < 0.01 and np.degrees(worst_r) < 0.01, (worst_t, worst_r)
    assert graph.error(batch) <= graph.error(isam) + 1e-6 * max(1.0, graph.error(isam))
