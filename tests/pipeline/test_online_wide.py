"""The online loop's lost mode: a wide retrieval search, then DEM-PnP from its candidates.

A tiny-preset site widened to 1.1 km (at 1 m per pixel, so as cheap to simulate), and its
flight's priors put 400 m off: beyond any search the localizer does around a prior
(``max_search_radius_m``), within the wide one.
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
from aeromap_fg.pipeline.online import (WIDE_COLUMNS, OnlineConfig, WideSearchConfig, flight_image_reader,
                                        flight_localize_fn, flight_wide_fn, run_online)
from aeromap_fg.site import load_site
from aeromap_fg.stages.fuse import initial_estimate
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.types import Estimate
from tests.pipeline._online_helpers import failed

OFF_M = 400.0
SIGMA_M = 100.0  # what the estimator claims: a quarter of its error, as a drifted loop does


@pytest.fixture(scope="module")
def wide_flight(tmp_path_factory):
    from aeromap_fg.sim.config import load_sim_config
    from aeromap_fg.stages.simulate import main as simulate_world

    cfg = load_sim_config("tiny")
    site = dataclasses.replace(cfg.sites[0], size_m=(1100.0, 1100.0), gsd_m=1.0)
    flight = dataclasses.replace(cfg.flights[0], length_m=120.0, frame_rate_hz=0.5, vo_rate_hz=0.0)
    world = simulate_world(dataclasses.replace(cfg, name="tiny-wide", sites=[site], flights=[flight]),
                           tmp_path_factory.mktemp("wide") / "world", seed=0, progress=False)
    f = load_flight(next(iter(world["flights"].values())))
    # a narrow search cap keeps the failing searches around the wrong prior cheap
    localizer = Localizer(load_site(f.site_path), f.camera,
                          frontend_config("default", {"matcher": "sift", "max_search_radius_m": 40.0}))
    return f, localizer


def _off(T: np.ndarray) -> np.ndarray:
    """``T`` moved 400 m towards the site's centre (so that the footprint stays on the map)."""
    out = np.array(T, dtype=float)
    out[:2, 3] -= np.sign(out[:2, 3]) * OFF_M / np.sqrt(2.0)
    return out


def _claiming(T: np.ndarray, sigma_m: float) -> np.ndarray:
    """A body-frame covariance of 2 deg and ``sigma_m`` horizontally (1 m vertically)."""
    P = np.diag([np.radians(2.0) ** 2] * 3 + [0.0] * 3)
    P[3:, 3:] = T[:3, :3].T @ np.diag([sigma_m ** 2, sigma_m ** 2, 1.0]) @ T[:3, :3]
    return P


def test_the_wide_search_finds_a_frame_whose_prior_is_400_m_off(wide_flight):
    f, localizer = wide_flight
    frame = f.frames[0]
    truth = interpolate_poses(f.gt.timestamps, f.gt.poses, np.array([frame.t]))[0][0]
    prior = Estimate(frame.t, _off(truth), _claiming(_off(truth), SIGMA_M))
    localize = flight_localize_fn(f, localizer)
    assert localize(frame, prior.T_world_body, prior_cov=prior.cov_xi).status != "ok"  # the prior's own search
    config = WideSearchConfig(enabled=True)
    candidates = flight_wide_fn(f, localizer, config)(frame, prior)
    assert 1 <= len(candidates) <= config.candidates
    found = [localize(frame, T, prior_cov=P) for T, P in candidates]
    errors = [np.linalg.norm(m.T_world_body[:2, 3] - truth[:2, 3]) for m in found if m.status == "ok"]
    assert errors and min(errors) < 3.0, errors
    for T, P in candidates:  # a candidate's prior: the grid's uncertainty, not the estimator's 100 m
        assert 1.0 < Localizer.search_radius_m(localizer, T, P) < 40.0
    # nothing searched where the wide radius (5 sigma) does not reach past the prior's own search (at least 5 m)
    assert flight_wide_fn(f, localizer, config)(frame, Estimate(frame.t, prior.T_world_body, _claiming(truth, 1.0))) == []


def _yawed(T: np.ndarray, deg: float) -> np.ndarray:
    out = np.array(T, dtype=float)
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ out[:3, :3]
    return out


def test_the_wide_search_compares_the_heights_and_headings_a_drifted_prior_allows(wide_flight):
    """f18's tail: a dead-reckoned prior 400 m off is also far too high (2.2x the height above
    the DEM) and 15 deg off in heading, claiming about 1/2.5 of each offset.  The retrieval at
    the prior's own height and heading, and DEM-PnP from there, find nothing; the ladders do."""
    f, localizer = wide_flight
    frame = f.frames[0]
    truth = interpolate_poses(f.gt.timestamps, f.gt.poses, np.array([frame.t]))[0][0]
    T = _yawed(_off(truth), 15.0)
    agl = truth[2, 3] - localizer.ground_height(*truth[:2, 3])
    T[2, 3] = localizer.ground_height(*T[:2, 3]) + 2.2 * agl
    P = np.diag([np.radians(8.0) ** 2] * 3 + [0.0] * 3)
    P[3:, 3:] = T[:3, :3].T @ np.diag([SIGMA_M ** 2, SIGMA_M ** 2, (1.2 * agl / 2.5) ** 2]) @ T[:3, :3]
    prior = Estimate(frame.t, T, P)
    localize = flight_localize_fn(f, localizer)

    def errors(config: WideSearchConfig) -> list[float]:
        found = [localize(frame, Tc, prior_cov=Pc) for Tc, Pc in flight_wide_fn(f, localizer, config)(frame, prior)]
        return [float(np.linalg.norm(m.T_world_body[:2, 3] - truth[:2, 3])) for m in found if m.status == "ok"]

    own = errors(WideSearchConfig(enabled=True, height_sigma_k=0.0, yaw_sigma_k=0.0, candidate_agl_factor=1.0))
    assert not any(e < 3.0 for e in own), own
    ladders = errors(WideSearchConfig(enabled=True))
    assert ladders and min(ladders) < 3.0, ladders


def test_the_height_and_heading_ladders_span_the_prior_s_uncertainty():
    c = WideSearchConfig(enabled=True, height_sigma_k=3.0, height_step=1.25, max_agl_ratio=10.0, yaw_sigma_k=2.0,
                         yaw_step_deg=10.0)
    h = c.heights(400.0, 100.0, 5.0)  # the band 100-700 m
    assert h[0] == 400.0
    assert sorted(h) == pytest.approx([400.0 * 1.25 ** i for i in range(-6, 3)])
    assert min(c.heights(400.0, 100.0, 200.0)) >= 200.0  # never below the localizer's lowest plausible height
    assert c.heights(400.0, float("nan"), 5.0) == [400.0]
    assert WideSearchConfig(height_sigma_k=0.0).heights(400.0, 100.0, 5.0) == [400.0]
    assert np.degrees(c.yaw_offsets(np.radians(12.0))) == pytest.approx([0.0, 10.0, -10.0, 20.0, -20.0])
    around = np.degrees(c.yaw_offsets(np.radians(150.0)))  # capped at a half turn, +-180 once
    assert len(around) == 36 and len(set(np.round(around % 360.0, 6))) == 36
    assert WideSearchConfig(yaw_sigma_k=0.0).yaw_offsets(np.radians(30.0)) == [0.0]
    for bad in ({"height_step": 1.0}, {"height_sigma_k": -1.0}, {"yaw_step_deg": 0.0}, {"candidate_agl_factor": 0.0},
                {"max_agl_ratio": 1.0}, {"max_hypotheses": 0}, {"max_hypotheses": 2.5},
                {"max_hypotheses": True}, {"candidates": True}):
        with pytest.raises(Exception, match="wide search"):
            WideSearchConfig(**bad)


def test_the_ladders_are_bounded_by_a_height_ratio_and_a_number_of_hypotheses():
    """An f18-like prior (385 m above the DEM, 200 m vertical and 19 deg heading 1-sigma) made
    38 heights down to the localizer's 5 m and 418 retrievals per frame before the bounds."""
    c = WideSearchConfig(enabled=True, max_agl_ratio=3.0, max_hypotheses=120)
    h = c.heights(385.0, 200.0, 5.0)
    assert 385.0 / 3.0 - 1e-6 <= min(h) and max(h) <= 385.0 + 3.0 * 200.0 and len(h) == 14
    assert len(c.yaw_offsets(np.radians(19.0))) == 11
    pairs = c.hypotheses(385.0, 200.0, np.radians(19.0), 5.0)
    assert len(pairs) == 120 and pairs[0] == (385.0, 0.0) and len(set(pairs)) == 120
    # the most likely under the prior first: the dropped pairs are the farthest in its sigmas
    d2 = lambda p: ((p[0] - 385.0) / 200.0) ** 2 + (p[1] / np.radians(19.0)) ** 2
    kept = [d2(p) for p in pairs]
    dropped = [d2((a, y)) for a in h for y in c.yaw_offsets(np.radians(19.0)) if (a, y) not in pairs]
    assert kept == sorted(kept) and len(dropped) == 14 * 11 - 120 and min(dropped) >= max(kept)
    # within the band, the ratio bound acts alone where the sigma reaches further
    assert WideSearchConfig(max_agl_ratio=1.5).heights(100.0, 1000.0, 5.0) == pytest.approx(
        sorted([100.0 * 1.15 ** i for i in (-2, -1, 0, 1, 2)], key=lambda a: abs(a - 100.0)))
    # a localizer that allows any height: the ladder stops at 1 m, not at a division by zero
    assert min(WideSearchConfig(max_agl_ratio=1e6).heights(2.0, 100.0, 0.0)) >= 1.0
    assert WideSearchConfig(height_sigma_k=0.0, yaw_sigma_k=0.0).hypotheses(400.0, 100.0, 0.3, 5.0) == [(400.0, 0.0)]


def test_a_lost_frame_is_decoded_once_for_all_its_searches(wide_flight):
    f, localizer = wide_flight
    frame = f.frames[0]
    truth = interpolate_poses(f.gt.timestamps, f.gt.poses, np.array([frame.t]))[0][0]
    prior = Estimate(frame.t, _off(truth), _claiming(_off(truth), SIGMA_M))
    decoded = []

    class Counting:
        camera = f.camera

        @staticmethod
        def read_image(fr):
            decoded.append(fr.t)
            return f.read_image(fr)

    read = flight_image_reader(Counting)
    localize = flight_localize_fn(Counting, localizer, read)
    localize(frame, prior.T_world_body, prior_cov=prior.cov_xi)
    candidates = flight_wide_fn(Counting, localizer, WideSearchConfig(enabled=True), read)(frame, prior)
    for T, P in candidates:
        localize(frame, T, prior_cov=P)
    assert candidates and decoded == [frame.t]
    localize(f.frames[1], prior.T_world_body, prior_cov=prior.cov_xi)
    assert decoded == [frame.t, f.frames[1].t]


def test_the_loop_re_anchors_a_flight_put_400_m_off(wide_flight, tmp_path):
    f, localizer = wide_flight
    steps = list(ref_odometry(f.gt, seed=1, alpha=(0.01, 0.002, 0.01, 0.02), beta_p=0.01, beta_R_deg=0.1))
    start = initial_estimate(f.gt, steps)
    initial = Estimate(start.t, _off(start.T_world_body), _claiming(_off(start.T_world_body), SIGMA_M))
    est = make_estimator("ekf", load_backend_config("paper"))
    config = OnlineConfig(latency_s=1.0, wide=WideSearchConfig(enabled=True))
    online = run_online(est, initial, steps, f.frames, lambda fr: fr.t, flight_localize_fn(f, localizer), config,
                        progress=False, wide=flight_wide_fn(f, localizer, config.wide))
    causal = est.trajectory("causal")
    ref, _ = interpolate_poses(f.gt.timestamps, f.gt.poses, causal.timestamps)
    e = np.linalg.norm(causal.positions - ref[:, :3, 3], axis=1)
    t = causal.timestamps
    assert e[0] > OFF_M - 1.0
    found = t[np.argmax(e < 10.0)]
    assert (e < 10.0).any() and found - t[0] <= 15.0, found
    assert e[t >= found].max() < 10.0
    assert est.stats()["reanchors"] >= 1
    # the estimator was re-anchored on fixes of the wide search: the prior's own found nothing
    searches = [(m.extras["search"], m.status) for m in online.measurements if m.t_capture < found]
    assert ("wide", "ok") in searches and ("prior", "ok") not in searches
    # the measurements CSV: the core and front-end columns, then the lost mode's two
    from aeromap_fg.io.measurements import read_measurements, write_measurements
    from aeromap_fg.types import EXTRA_COLUMNS

    path = write_measurements(tmp_path / "m.csv", online.measurements, extra_columns=EXTRA_COLUMNS + WIDE_COLUMNS)
    assert path.read_text().splitlines()[0].endswith(",psf_sigma_px,search,search_rank,wide_candidates,wide_cpu_ms")
    wide_rows = [m for m in online.measurements if m.extras["wide_candidates"] > 0]
    assert wide_rows and all(0 < m.extras["wide_candidates"] <= config.wide.candidates for m in wide_rows)
    assert all(m.extras["wide_cpu_ms"] > 0.0 for m in wide_rows)
    back = read_measurements(path, include_failed=True)  # failed rows too: a lost frame searched wide in vain
    assert [m.extras.get("search") for m in back] == [m.extras["search"] for m in online.measurements]


def test_the_lost_mode_is_off_by_default_and_then_the_loop_never_searches_wide(wide_flight):
    f, localizer = wide_flight
    calls = []
    steps = list(ref_odometry(f.gt, seed=1))[:30]
    start = initial_estimate(f.gt, steps)
    initial = Estimate(start.t, _off(start.T_world_body), _claiming(_off(start.T_world_body), SIGMA_M))
    blind = lambda frame, T, prior_cov=None: failed(frame.t)
    online = run_online(make_estimator("ekf", load_backend_config("paper")), initial, steps, f.frames[:3], lambda fr: fr.t,
                        blind, OnlineConfig(latency_s=1.0), progress=False, wide=lambda fr, p: calls.append(fr) or [])
    assert calls == [] and all("search" not in m.extras for m in online.measurements)


def test_a_candidate_s_prior_is_its_height_above_its_own_ground_and_only_the_prior_s_own_ground_is_skipped(monkeypatch):
    """A 10 % slope: 1 km from the prior the ground is 100 m higher.  A candidate's prior height
    is the height it was found at above the ground under it; within the localizer's own search
    radius only the prior's own hypothesis was searched, so a candidate there at another height
    is kept, and the ladders search even where the wide radius does not pass the narrow one."""
    from types import SimpleNamespace

    import aeromap_fg.baselines.retrieval as retrieval
    from aeromap_fg.baselines.retrieval import Candidate

    ground = lambda e, n: 0.1 * e
    localizer = SimpleNamespace(site=None, search_radius_m=lambda T, P: 150.0, ground_height=ground,
                                config=SimpleNamespace(min_agl_m=5.0), camera=SimpleNamespace(T_body_camera=lambda g: np.eye(4)))
    flight = SimpleNamespace(camera=None, read_image=lambda fr: np.zeros((8, 8)))
    seen = []

    class Fixed:
        def __init__(self, site, camera):
            pass

        def candidates_over(self, image, T_wc, hypotheses, centre, radius, k):
            seen.append((list(hypotheses), radius))
            own, other = hypotheses[0], hypotheses[1]
            return [Candidate(1000.0, 0.0, 0.9, 10.0, *own), Candidate(50.0, 0.0, 0.8, 10.0, *own),
                    Candidate(60.0, 0.0, 0.7, 10.0, *other)]

    monkeypatch.setattr(retrieval, "WideRetrieval", Fixed)
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 400.0)  # 400 m above its ground
    P = np.diag([np.radians(10.0) ** 2] * 3 + [25.0 ** 2] * 2 + [100.0 ** 2])  # 5 x 25 m < the 150 m searched
    config = WideSearchConfig(enabled=True, candidate_agl_factor=0.85)
    out = flight_wide_fn(flight, localizer, config)(SimpleNamespace(gimbal_rpy_deg=None), Estimate(0.0, T, P))
    (hyps, radius), = seen
    assert radius < 150.0 and len(hyps) > 1 and hyps[0] == (400.0, 0.0)
    assert [tuple(Tc[:2, 3]) for Tc, _ in out] == [(1000.0, 0.0), (60.0, 0.0)]  # (50, 0) at the prior's own: searched
    far, near = (Tc[2, 3] for Tc, _ in out)
    assert far == pytest.approx(ground(1000.0, 0.0) + 0.85 * 400.0)  # 100 m of slope: not the prior's ground
    assert near == pytest.approx(ground(60.0, 0.0) + 0.85 * hyps[1][0])
