"""The online loop: priors come from the estimator, measurements arrive after their latency."""

from __future__ import annotations

import numpy as np

from aeromap_fg.backend import make_estimator
from aeromap_fg.lie import exp_se3, make_T
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.pipeline.online import OnlineConfig, run_online
from aeromap_fg.types import Estimate, PoseMeasurement


def _circle(n: int = 600, rate: float = 10.0) -> Trajectory:
    t = np.arange(n) / rate
    ang = t * 0.05
    poses = []
    for a in ang:
        R = np.array([[np.cos(a + np.pi / 2), -np.sin(a + np.pi / 2), 0], [np.sin(a + np.pi / 2), np.cos(a + np.pi / 2), 0], [0, 0, 1]])
        poses.append(make_T(R, [200 * np.cos(a), 200 * np.sin(a), 150.0]))
    return Trajectory(t, np.stack(poses))


def test_online_loop_uses_predictions_and_latency():
    gt = _circle()
    steps = ref_odometry(gt, seed=3)
    frames = list(gt.timestamps[::10])  # 1 Hz map updates
    rng = np.random.default_rng(0)
    priors_seen = []
    cov = np.diag([1e-4] * 3 + [4.0] * 3)

    def localize(t, prior_T, prior_cov=None):
        priors_seen.append((t, prior_T.copy(), prior_cov))
        i = int(np.argmin(np.abs(gt.timestamps - t)))
        T = gt.poses[i] @ exp_se3(rng.normal(size=6) * np.sqrt(np.diag(cov)))
        return PoseMeasurement(float(t), T, cov)

    est = make_estimator("ekf")
    result = run_online(est, Estimate(0.0, gt.poses[0]), steps, frames, lambda f: f, localize,
                        OnlineConfig(latency_s=0.35), progress=False)
    assert len(result.measurements) == len(frames)
    assert all(abs(m.t_arrival - m.t_capture - 0.35) < 1e-9 for m in result.measurements)
    # each prior is the estimator's estimate at (the odometry time at) the frame time, and
    # the front end is handed its marginal covariance too
    assert all(abs(p.t - m.t_capture) < 1e-6 for p, m in zip(result.priors, result.measurements))
    assert all(c is not None and c.shape == (6, 6) and np.allclose(c, p.cov_xi)
               for (_, _, c), p in zip(priors_seen, result.priors))
    stats = est.stats()
    assert stats["accepted"] >= 0.8 * len(frames)
    causal = est.trajectory("causal")
    err = np.linalg.norm(causal.positions - gt.positions, axis=1)
    assert err.max() < 10.0
    # odometry alone drifts much further on the same steps
    alone = make_estimator("ekf")
    run_online(alone, Estimate(0.0, gt.poses[0]), steps, [], lambda f: f, localize, progress=False)
    drift = np.linalg.norm(alone.trajectory("causal").positions - gt.positions, axis=1)
    assert drift.max() > 2 * err.max()


def test_measured_latency_is_the_front_end_wall_time():
    import time

    gt = _circle(n=100)
    steps = ref_odometry(gt, seed=1)

    def slow_localize(t, prior_T, prior_cov=None):
        time.sleep(0.02)
        return PoseMeasurement(float(t), prior_T, np.eye(6))

    result = run_online(make_estimator("ekf"), Estimate(0.0, gt.poses[0]), steps, [1.0, 2.0], lambda f: f, slow_localize,
                        OnlineConfig(latency_s=None, extra_latency_s=0.1), progress=False)
    lat = np.array(result.latencies_s)
    assert np.all(lat >= 0.12) and np.all(lat < 1.0)


def test_the_front_end_sees_the_uncertainty_grow_while_no_fix_is_accepted():
    gt = _circle(n=400)
    steps = ref_odometry(gt, seed=2)
    frames = list(gt.timestamps[::10])
    sigmas = []

    def failing(t, prior_T, prior_cov=None):
        sigmas.append(float(np.sqrt(np.linalg.eigvalsh(prior_cov[3:, 3:])[-1])))
        return PoseMeasurement(float(t), np.full((4, 4), np.nan), np.full((6, 6), np.nan), None, "too_few_matches")

    run_online(make_estimator("ekf"), Estimate(0.0, gt.poses[0]), steps, frames, lambda f: f, failing,
               OnlineConfig(latency_s=0.2), progress=False)
    assert len(sigmas) == len(frames)
    assert np.all(np.diff(sigmas) > 0) and sigmas[-1] > 3 * sigmas[1]


def _lost_frame_setup():
    """A lost estimator (100 m horizontal sigma) whose prior search fails at t = 1 s, and two
    wide candidates: the first fails too, the second is found."""
    from aeromap_fg.backend.config import load_backend_config

    gt = _circle(n=30)
    steps = ref_odometry(gt, seed=1)
    P0 = np.diag([1e-4] * 3 + [100.0 ** 2] * 3)
    good, bad = gt.poses[10].copy(), gt.poses[10].copy()
    bad[0, 3] += 300.0
    calls = []

    def localize(t, prior_T, prior_cov=None):
        calls.append(prior_T)
        if np.allclose(prior_T, good):
            return PoseMeasurement(float(t), good, np.diag([1e-4] * 3 + [1.0] * 3), extras={})
        return PoseMeasurement(float(t), np.full((4, 4), np.nan), np.full((6, 6), np.nan), None, "too_few_matches", {})

    wide = lambda frame, prior: [(bad, np.eye(6)), (good, np.eye(6))]
    return load_backend_config("paper"), Estimate(0.0, gt.poses[0], P0), steps, localize, wide, calls


def test_a_configured_latency_is_per_localize_call_the_wide_search_included():
    from aeromap_fg.pipeline.online import WideSearchConfig

    backend, initial, steps, localize, wide, calls = _lost_frame_setup()
    config = OnlineConfig(latency_s=0.4, extra_latency_s=0.05, wide=WideSearchConfig(enabled=True))
    result = run_online(make_estimator("ekf", backend), initial, steps, [1.0], lambda f: f, localize, config,
                        progress=False, wide=wide)
    (m,) = result.measurements
    assert len(calls) == 3 and m.status == "ok" and m.extras["search"] == "wide" and m.extras["search_rank"] == 1
    # the prior's search and two candidates: 3 calls of 0.4 s, then the extra
    assert np.isclose(m.t_arrival - m.t_capture, 3 * 0.4 + 0.05) and np.allclose(result.latencies_s, [3 * 0.4 + 0.05])


def test_the_lost_mode_refuses_an_estimator_that_does_not_reacquire():
    import pytest

    from aeromap_fg.config import to_dict
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.pipeline.online import WideSearchConfig

    backend, initial, steps, localize, wide, _ = _lost_frame_setup()
    config = OnlineConfig(latency_s=0.4, wide=WideSearchConfig(enabled=True))
    for off in ({"reacquire": {"enabled": False}}, {"gate": {"chi2": 0.0}}):
        est = make_estimator("ekf", {**to_dict(backend), **off})
        with pytest.raises(ConfigError, match="re-acquisition"):
            run_online(est, initial, steps, [1.0], lambda f: f, localize, config, progress=False, wide=wide)
        # without the lost mode the same estimator runs
        run_online(make_estimator("ekf", {**to_dict(backend), **off}), initial, steps, [1.0], lambda f: f, localize,
                   OnlineConfig(latency_s=0.4), progress=False, wide=wide)


def test_wide_search_config_refuses_unknown_keys_and_bad_values():
    import pytest

    from aeromap_fg.errors import ConfigError
    from aeromap_fg.pipeline.online import WideSearchConfig

    for bad in ({"sigma_k": 0.0}, {"candidates": 0}, {"max_radius_m": -1.0}, {"candidate_sigma_grid": 0.0},
                {"radius": 5.0}):
        with pytest.raises(ConfigError, match="wide search"):
            WideSearchConfig.from_dict(bad)
    assert WideSearchConfig.from_dict({"candidates": 2}).candidates == 2
