"""Gate, robust kernels, gate lock-out recovery, late measurements and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.backend.simulate import simulate_measurements
from aeromap_fg.errors import ConfigError, InputError, PluginError
from aeromap_fg.io.trajectory import read_tum
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.odometry.file import read_trajectory_any
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement
from tests.backend.helpers import pos_err, run, scenario
from tests.conftest import shared_path

ESTIMATORS = ["ekf", "fixed-lag", "isam2"]


@pytest.mark.parametrize("name", ESTIMATORS)
def test_gross_outliers_at_ten_percent_leave_the_error_bounded(name):
    gt, steps, meas = scenario(duration_s=120.0, rate_hz=10.0, delay=(0.1, 0.6), outliers=0.10, seed=5)
    n_out = sum(m.extras["outlier"] for m in meas)
    assert 0.05 * len(meas) < n_out < 0.2 * len(meas)
    cfg = {"fixed_lag": {"lag_s": 2.0}}
    _, res = run(name, gt, steps, meas, cfg)
    e = pos_err(res.causal, gt)
    assert e.max() < 12.0 and e.mean() < 3.5, (e.max(), e.mean())
    assert res.stats["rejected"] >= n_out
    es = pos_err(res.smoothed, gt)
    assert es.max() < 12.0
    # the gate is what bounds it: without it the same outliers drag the estimate far off
    _, ungated = run(name, gt, steps, meas, {**cfg, "gate": {"chi2": 0.0}})
    assert pos_err(ungated.causal, gt).max() > 3 * e.max()


def test_robust_kernel_lets_the_smoother_use_refused_measurements_in_hindsight():
    gt, steps, meas = scenario(duration_s=120.0, rate_hz=10.0, delay=(0.1, 0.6), outliers=0.10, seed=5)
    _, plain = run("isam2", gt, steps, meas)
    _, robust = run("isam2", gt, steps, meas, {"robust": {"kernel": "cauchy", "k": 2.5, "refused_to_smoother": True}})
    assert robust.stats["refused_added_robust"] == robust.stats["rejected"] > 0
    # outliers are down-weighted, the refused good ones help: no worse than gating alone
    assert pos_err(robust.smoothed, gt).mean() < 1.15 * pos_err(plain.smoothed, gt).mean()
    assert pos_err(robust.smoothed, gt).max() < 12.0


def _overconfident_odometry(gt):
    """The paper's noise model claimed, three times its noise applied (as an optimistic VO)."""
    nominal = ref_odometry(gt, seed=1)
    noisy = ref_odometry(gt, seed=1, alpha=(0.15, 0.03, 0.15, 0.30), beta_p=0.15, beta_R_deg=1.5)
    return [OdometryStep(a.t_from, a.t_to, b.T_from_to, a.cov_xi) for a, b in zip(nominal, noisy)]


def _real(name):
    base = shared_path("trajectories")
    if name == "georeferenced":
        return read_tum(base / "georeferenced.tum")
    return read_trajectory_any(base / "KITTI_00_gt.txt", times=base / "KITTI_00_gt_times.txt")


@pytest.mark.parametrize("traj", ["georeferenced", "kitti00"])
def test_gate_lockout_is_detected_and_recovered_on_real_trajectories(traj):
    gt = _real(traj)
    steps = _overconfident_odometry(gt)
    meas = simulate_measurements(gt, rate_hz=1.0, sigma_pos_m=3.0, sigma_rot_deg=1.0, seed=3)
    t_gap = gt.timestamps[0] + 0.4 * (gt.timestamps[-1] - gt.timestamps[0])
    meas = [m for m in meas if not (t_gap <= m.t_capture < t_gap + 20.0)]  # a front-end outage
    # the lock-out itself (all three estimators lock out alike: python -m aeromap_fg.benchmarks.backend --lockout)
    _, locked = run("ekf", gt, steps, meas, {"reacquire": {"enabled": False}})
    assert locked.stats["accepted"] < 0.1 * len(meas), "scenario must lock the gate out"
    assert pos_err(locked.causal, gt).mean() > 50.0
    for name in ESTIMATORS:
        _, recovered = run(name, gt, steps, meas)  # re-acquisition is on by default
        e_rec = pos_err(recovered.causal, gt)
        assert recovered.stats["reanchors"] > 0
        assert recovered.stats["accepted"] > 0.25 * len(meas)
        assert e_rec.mean() < 10.0 and e_rec[-1] < 15.0, (name, e_rec.mean(), e_rec[-1])


def test_late_measurements_beyond_the_window_are_counted_and_dropped():
    gt, steps, meas = scenario(duration_s=40.0, rate_hz=10.0, delay=(2.0, 3.0))
    # those arriving before the end of the odometry are all older than the window
    n_late = sum(m.arrival <= gt.timestamps[-1] for m in meas)
    assert n_late >= len(meas) - 4
    _, fl = run("fixed-lag", gt, steps, meas, {"fixed_lag": {"lag_s": 1.0}})
    assert fl.stats["dropped_late"] >= n_late and fl.stats["accepted"] <= len(meas) - n_late
    _, ekf = run("ekf", gt, steps, meas, {"ekf": {"buffer_s": 1.0}})
    assert ekf.stats["dropped_late"] >= n_late
    _, ekf_ok = run("ekf", gt, steps, meas, {"ekf": {"buffer_s": 5.0}})
    assert ekf_ok.stats["dropped_late"] == 0 and ekf_ok.stats["accepted"] > 30
    _, fl_ok = run("fixed-lag", gt, steps, meas, {"fixed_lag": {"lag_s": 4.5}})
    assert fl_ok.stats["dropped_late"] == 0
    # the batch variant of the fixed-lag smoother goes through the same path
    _, batch = run("fixed-lag", gt, steps, meas, {"fixed_lag": {"lag_s": 4.5, "method": "batch"}})
    d = np.linalg.norm(batch.causal.positions - fl_ok.causal.positions, axis=1)
    assert batch.stats["accepted"] == fl_ok.stats["accepted"] and d.max() < 0.05


def test_measurement_captured_after_newest_odometry_is_held_until_odometry_reaches_it():
    gt, steps, meas = scenario(duration_s=10.0, rate_hz=10.0)
    est = make_estimator("ekf")
    est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    for s in steps[:20]:
        est.add_odometry(s)
    future = meas[4]
    assert future.t_capture > steps[19].t_to
    assert est.add_pose(future) is False and est.stats()["deferred"] == 1
    for s in steps[20:]:
        est.add_odometry(s)
    st = est.stats()
    assert st["accepted"] + st["rejected"] == 1 and st["pending"] == 0


@pytest.mark.parametrize("name", ESTIMATORS)
def test_bad_input_is_a_clear_error_naming_the_row(name):
    gt, steps, meas = scenario(duration_s=10.0, rate_hz=10.0)
    init = Estimate(gt.timestamps[0], gt.poses[0])
    bad_cov = np.diag([1.0, 1, 1, 1, 1, -1.0])
    cases = [
        (PoseMeasurement(meas[3].t_capture, meas[3].T_world_body, bad_cov), "measurement 3", "positive"),
        (PoseMeasurement(meas[3].t_capture, meas[3].T_world_body, np.full((6, 6), np.nan)), "measurement 3", "finite"),
    ]
    for bad, where, what in cases:
        rows = list(meas)
        rows[3] = bad
        with pytest.raises(InputError, match=f"{where}.*{what}"):
            fuse(rows, steps, make_estimator(name), init)
    T_nan = steps[7].T_from_to.copy()
    T_nan[0, 3] = np.inf
    bad_steps = list(steps)
    bad_steps[7] = OdometryStep(steps[7].t_from, steps[7].t_to, T_nan, steps[7].cov_xi)
    with pytest.raises(InputError, match="odometry step 7.*finite"):
        fuse(meas, bad_steps, make_estimator(name), init)
    gap = list(steps)
    del gap[5]
    with pytest.raises(InputError, match="odometry step 5.*does not continue"):
        fuse(meas, gap, make_estimator(name), init)


def test_registry_and_config_errors():
    with pytest.raises(PluginError, match="unknown estimator 'kalman'.*ekf"):
        make_estimator("kalman")
    with pytest.raises(ConfigError, match="unknown keys"):
        make_estimator("ekf", {"gate": {"chi": 3}})
    with pytest.raises(ConfigError, match="robust.kernel"):
        make_estimator("isam2", {"robust": {"kernel": "tukey"}})
