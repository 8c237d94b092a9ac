"""Re-acquisition: a burst of outliers cannot open the gate; a lost estimate is re-anchored.

The rule (``ReacquireConfig``): while the estimate is lost, no single fix is used; it
is re-anchored on several fixes that agree with each other through the odometry.
"""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg import lie
from aeromap_fg.backend.config import load_backend_config
from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement
from tests.backend.helpers import pos_err, run

ESTIMATORS = ["ekf", "fixed-lag", "isam2"]


def _flight(duration_s: float, seed: int = 0, noise_model: str = "density"):
    gt = survey_flight(duration_s=duration_s, rate_hz=10.0, leg_m=300.0, turn_radius_m=40.0, seed=seed)
    return gt, ref_odometry(gt, seed=seed + 1, noise_model=noise_model)


def _measurements(gt, seed: int, rate_hz: float = 2.0):
    return simulate_measurements(gt, rate_hz=rate_hz, sigma_pos_m=3.0, sigma_rot_deg=1.0, seed=seed, start_s=0.45)


def _burst(meas, start: int, n: int, seed: int) -> list[PoseMeasurement]:
    """``n`` consecutive measurements from ``start`` replaced by poses 100-300 m off in random directions."""
    rng = np.random.default_rng(seed)
    out = list(meas)
    for i in range(start, min(start + n, len(meas))):
        m = meas[i]
        d = rng.standard_normal(3)
        T = m.T_world_body.copy()
        T[:3, 3] += d / np.linalg.norm(d) * rng.uniform(100.0, 300.0)
        out[i] = PoseMeasurement(m.t_capture, T, m.cov_xi, m.t_arrival, m.status, {"outlier": 1.0})
    return out


def _used(est) -> set[float]:
    """Capture times of the measurements the estimator applied (accepted or re-anchored on)."""
    return {round(ev.t_capture, 6) for ev in est.events if ev.outcome == "accepted"}


@pytest.mark.parametrize("preset", ["paper", "robust"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_burst_of_outliers_moves_no_estimator_by_more_than_20_m(preset, seed):
    # the issue's case: 58 measurements at 2 Hz, 3 m noise, 8 consecutive ones (4 s) 100-300 m off
    gt, steps = _flight(29.0, seed)
    meas = _measurements(gt, seed + 2)
    assert len(meas) == 58
    bad = _burst(meas, 25, 8, seed + 100)
    for name in ESTIMATORS:
        _, clean = run(name, gt, steps, meas, load_backend_config(preset))
        est, res = run(name, gt, steps, bad, load_backend_config(preset))
        for out in ("causal", "smoothed"):
            moved = np.linalg.norm(getattr(res, out).positions - getattr(clean, out).positions, axis=1).max()
            assert moved <= 20.0, (name, out, moved)
        assert not _used(est) & {round(m.t_capture, 6) for m in bad[25:33]}


@pytest.mark.parametrize("name", ESTIMATORS)
def test_a_long_burst_is_refused_however_long_it_lasts(name):
    # 40 s of outliers in random directions: the estimate counts as lost after 5 s, but
    # no three of them agree through the odometry, so none is ever used.  The odometry's
    # per-step noise (the model before ref-odom's default became a density) drifts 45 m
    # in the burst, so that the first good fixes after it fail the gate and only the
    # re-anchoring brings the estimate back (with the density model at 10 Hz the drift is
    # 24 m and the EKF's first good fixes pass the gate directly: no re-anchoring to test)
    gt, steps = _flight(90.0, 3, noise_model="per_step")
    meas = _measurements(gt, 5)
    bad = _burst(meas, 40, 80, 7)
    est, res = run(name, gt, steps, bad, load_backend_config("paper"))
    assert res.stats["lost_episodes"] >= 1
    assert not _used(est) & {round(m.t_capture, 6) for m in bad[40:120]}
    # until the burst ends the estimate is exactly the one without those measurements
    _, gap = run(name, gt, steps, meas[:40] + meas[120:], load_backend_config("paper"))
    before = gt.timestamps < bad[120].t_capture
    d = np.linalg.norm(res.causal.positions[before] - gap.causal.positions[before], axis=1)
    assert d.max() < 0.01, d.max()
    # the good fixes after the burst re-anchor it (they agree with each other)
    assert res.stats["reanchors"] >= 1 and pos_err(res.causal, gt)[-1] < 10.0


def _shifted_start(gt, offset_m: float) -> Estimate:
    T = gt.poses[0].copy()
    T[:3, 3] += np.array([offset_m / np.sqrt(2), offset_m / np.sqrt(2), 0.0])
    return Estimate(gt.timestamps[0], T)  # config sigmas: 1 m, 1 deg -- wrong and sure of itself


@pytest.mark.parametrize("name", ESTIMATORS)
def test_an_estimate_150_m_off_is_re_anchored_within_30_s(name):
    from aeromap_fg.backend import fuse, make_estimator

    gt, steps = _flight(90.0, 4)
    meas = _measurements(gt, 6)
    est = make_estimator(name, load_backend_config("paper"))
    res = fuse(meas, steps, est, _shifted_start(gt, 150.0))
    e = pos_err(res.causal, gt)
    assert e[0] > 149.0
    t_fixed = gt.timestamps[np.argmax(e < 10.0)]
    assert (e < 10.0).any() and t_fixed - gt.timestamps[0] <= 30.0, t_fixed
    assert e[gt.timestamps >= t_fixed].max() < 10.0
    assert res.stats["reanchors"] == 1 and est.reanchors[0]["fixes"] >= 3
    # without re-acquisition it is locked out for good: every fix refused
    est_off = make_estimator(name, {**_paper(), "reacquire": {"enabled": False}})
    off = fuse(meas, steps, est_off, _shifted_start(gt, 150.0))
    assert off.stats["accepted"] == 0 and pos_err(off.causal, gt).min() > 100.0


def _paper() -> dict:
    from aeromap_fg.config import to_dict

    return to_dict(load_backend_config("paper"))


def _drifting_odometry(gt, bias_mps: float, t0: float, t1: float):
    """Odometry with a sideways bias between t0 and t1 it does not admit (nominal covariance)."""
    nominal = ref_odometry(gt, seed=9)
    out = []
    for s in nominal:
        D = s.T_from_to.copy()
        if t0 <= s.t_from < t1:
            D[1, 3] += bias_mps * (s.t_to - s.t_from)  # body y: sideways
        out.append(OdometryStep(s.t_from, s.t_to, D, s.cov_xi))
    return out


@pytest.mark.parametrize("name", ESTIMATORS)
def test_a_true_drift_beyond_the_old_25_m_search_radius_is_recovered(name):
    # a 60 s front-end outage while the odometry drifts 1 m/s sideways: ~60 m off at the
    # end of it, far outside the old constant 25 m search radius and the gate
    gt, _ = _flight(150.0, 5)
    steps = _drifting_odometry(gt, 1.0, 40.0, 100.0)
    meas = [m for m in _measurements(gt, 8, rate_hz=1.0) if not 40.0 <= m.t_capture < 100.0]
    est, res = run(name, gt, steps, meas, load_backend_config("paper"))
    e = pos_err(res.causal, gt)
    t = gt.timestamps
    assert e[(t > 95.0) & (t < 100.0)].min() > 40.0  # it did drift that far
    assert res.stats["reanchors"] >= 1
    assert e[t > 130.0].max() < 10.0, e[t > 130.0].max()
    re = est.reanchors[0]
    assert 100.0 <= re["t"] <= 130.0 and re["fixes"] >= 3


@pytest.mark.parametrize("name", ESTIMATORS)
def test_thirty_percent_outliers_spread_over_the_flight_are_still_handled(name):
    gt, steps = _flight(120.0, 6)
    clean = _measurements(gt, 10, rate_hz=1.0)
    noisy = simulate_measurements(gt, rate_hz=1.0, sigma_pos_m=3.0, sigma_rot_deg=1.0, seed=10, start_s=0.45,
                                  outlier_fraction=0.3)
    assert 0.2 * len(noisy) < sum(m.extras["outlier"] for m in noisy) < 0.4 * len(noisy)
    _, ref = run(name, gt, steps, clean, load_backend_config("paper"))
    _, res = run(name, gt, steps, noisy, load_backend_config("paper"))
    e, e0 = pos_err(res.causal, gt), pos_err(ref.causal, gt)
    assert e.max() < 12.0 and e.mean() < 1.5 * e0.mean() + 0.5, (e.max(), e.mean(), e0.mean())


def test_reanchor_statistics_and_config_errors():
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.backend import make_estimator

    gt, steps = _flight(60.0, 7)
    meas = _measurements(gt, 11)
    est, res = run("ekf", gt, steps, meas, load_backend_config("paper"))
    s = res.stats
    assert s["received"] == s["accepted"] + s["rejected"] + s["held"]
    with pytest.raises(ConfigError, match="min_fixes >= 2"):
        make_estimator("ekf", {"reacquire": {"min_fixes": 1}})
    with pytest.raises(ConfigError, match="unknown keys"):
        make_estimator("ekf", {"gate": {"lockout_after": 5}})


def test_is_lost_follows_the_rule_and_changes_no_state():
    # twins on 10 s without fixes (lost by lost_after_s; the first fix after it passes the
    # gate and is accepted) and then a burst of outliers: one asked is_lost before every fix;
    # both must end identical, fix by fix
    from aeromap_fg.backend import make_estimator

    gt, steps = _flight(40.0, 3)
    meas = _measurements(gt, 5)
    bad = meas[:20] + _burst(meas, 56, 20, 7)[40:]
    asked, quiet = (make_estimator("ekf", load_backend_config("paper")) for _ in range(2))
    answers = []
    for est in (asked, quiet):
        est.initialize(Estimate(gt.timestamps[0], gt.poses[0]))
    queue = list(bad)
    for step in steps:
        for est in (asked, quiet):
            est.add_odometry(step)
        while queue and queue[0].t_capture <= step.t_to:
            m = queue.pop(0)
            now = asked.current()
            answers.append(asked.is_lost(m.t_capture, now.T_world_body, now.cov_xi))
            assert asked.add_pose(m) == quiet.add_pose(m)
    assert True in answers and False in answers  # the rule was met, and not always
    assert asked.stats()["lost_episodes"] == quiet.stats()["lost_episodes"] >= 1
    assert [e.outcome for e in asked.events] == [e.outcome for e in quiet.events]
    assert np.allclose(asked.trajectory("causal").positions, quiet.trajectory("causal").positions)
    assert asked.reacquires and not make_estimator("ekf", {**_paper(), "reacquire": {"enabled": False}}).reacquires
    assert not make_estimator("ekf", {**_paper(), "gate": {"chi2": 0.0}}).reacquires
