"""Lost and found in the online loop, with the real front end on a small simulated world.

The back end's rules are tested on synthetic fixes in ``tests/backend/test_reacquire.py``;
here the same cases go through ``run_online``: every prior comes from the estimator, every
fix from the front end localizing against it, so a drifted estimate also moves the map
tile that the next frame is searched in.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aeromap_fg.backend import make_estimator
from aeromap_fg.backend.config import load_backend_config
from aeromap_fg.flight import load_flight
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.lie import interpolate_poses
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.pipeline.online import OnlineConfig, flight_localize_fn, run_online
from aeromap_fg.site import load_site
from aeromap_fg.stages.fuse import initial_estimate
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.types import OdometryStep, PoseMeasurement
from tests.pipeline._online_helpers import failed

BLIND = (16.0, 46.0)  # the front end returns nothing for these 30 s of capture time
BURST = (2.0, 18.0)  # its fixes replaced by outliers for these 16 s


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """The tiny preset with a longer flight (about 75 s) and 0.5 Hz map updates."""
    from aeromap_fg.sim.config import load_sim_config
    from aeromap_fg.stages.simulate import main as simulate_world

    cfg = load_sim_config("tiny")
    long = dataclasses.replace(cfg.flights[0], length_m=700.0, frame_rate_hz=0.5, vo_rate_hz=0.0)
    world = simulate_world(dataclasses.replace(cfg, name="tiny-long", flights=[long]),
                           tmp_path_factory.mktemp("lost_found") / "world", seed=0, progress=False)
    f = load_flight(next(iter(world["flights"].values())))
    return f, Localizer(load_site(f.site_path), f.camera, frontend_config("default", {"matcher": "sift"}))


def _steps(gt, bias_mps: float = 0.0):
    """Odometry a fifth as noisy as the paper's ref-odom (so that the front end, not the
    odometry model, is what is tested), with an unadmitted sideways drift while blind."""
    out = []
    for s in ref_odometry(gt, seed=1, alpha=(0.01, 0.002, 0.01, 0.02), beta_p=0.01, beta_R_deg=0.1):
        D = s.T_from_to.copy()
        if BLIND[0] <= s.t_from < BLIND[1]:
            D[1, 3] += bias_mps * (s.t_to - s.t_from)  # body y: sideways
        out.append(OdometryStep(s.t_from, s.t_to, D, s.cov_xi))
    return out


def _run(flight, steps, wrap=lambda localize: localize):
    f, localizer = flight
    est = make_estimator("ekf", load_backend_config("paper"))
    online = run_online(est, initial_estimate(f.gt, steps), steps, f.frames, lambda fr: fr.t,
                        wrap(flight_localize_fn(f, localizer)), OnlineConfig(latency_s=1.0), progress=False)
    causal = est.trajectory("causal")
    ref, _ = interpolate_poses(f.gt.timestamps, f.gt.poses, causal.timestamps)
    return est, online, causal, np.linalg.norm(causal.positions - ref[:, :3, 3], axis=1)


def _blinded(span: tuple[float, float]):
    """The front end wrapped to return nothing for frames captured in ``span``."""
    def wrap(localize):
        return lambda frame, T, prior_cov=None: (failed(frame.t) if span[0] <= frame.t < span[1]
                                                  else localize(frame, T, prior_cov=prior_cov))

    return wrap


def test_a_drift_while_blind_is_found_again_within_30_s(flight):
    est, online, causal, e = _run(flight, _steps(flight[0].gt, bias_mps=3.0), _blinded(BLIND))
    t = causal.timestamps
    before = (t > 5.0) & (t < BLIND[0])
    assert e[before].max() < 10.0  # the loop held the map before the outage
    blind = (t > BLIND[0]) & (t <= BLIND[1])
    assert e[blind].max() > 45.0 and e[blind][-1] > 30.0  # beyond the old 25 m search radius
    back = t >= BLIND[1]
    t_found = t[back][np.argmax(e[back] < 10.0)]
    assert (e[back] < 10.0).any() and t_found - BLIND[1] <= 30.0, t_found
    assert e[t >= t_found].max() < 10.0
    # found by the front end searching around the drifted prediction, not by luck: fixes after the outage
    assert sum(m.status == "ok" for m in online.measurements if m.t_capture >= BLIND[1]) >= 3


def test_a_burst_of_wrong_fixes_moves_the_loop_by_at_most_20_m(flight):
    # eight map updates in a row (16 s at 0.5 Hz: refusals outlast lost_after_s) replaced by
    # poses 100-300 m off in random directions, each as sure of itself as a good fix; the
    # reference is the same loop with those frames blind, since the burst took their fixes
    rng = np.random.default_rng(5)
    cov = np.diag([np.radians(1.0) ** 2] * 3 + [1.0] * 3)
    burst: list[float] = []

    def bursting(localize):
        def out(frame, T, prior_cov=None):
            if not BURST[0] <= frame.t < BURST[1]:
                return localize(frame, T, prior_cov=prior_cov)
            d = rng.standard_normal(3)
            W = np.array(T)
            W[:3, 3] += d / np.linalg.norm(d) * rng.uniform(100.0, 300.0)
            burst.append(frame.t)
            return PoseMeasurement(frame.t, W, cov, None, "ok")

        return out

    steps = _steps(flight[0].gt)
    _, _, blind, _ = _run(flight, steps, _blinded(BURST))
    est, _, bad, e = _run(flight, steps, bursting)
    assert len(burst) == 8
    assert e[bad.timestamps < BURST[0]].max() < 1.0 and e[-1] < 2.0  # it held the map before and after
    moved = np.linalg.norm(bad.positions - blind.positions, axis=1).max()
    assert moved <= 20.0, moved
    used = {round(ev["t_capture"], 6) for ev in est.events if ev["outcome"] == "accepted"}
    assert not used & {round(t, 6) for t in burst}
