"""The localizer end to end on the self-made world: accuracy, covariance, failures, baselines, adapter path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromap_fg.errors import ConfigError
from aeromap_fg.frontend.covariance import pose_error_xi
from aeromap_fg.frontend.localizer import EXTRA_COLUMNS, Localizer, LocalizerConfig, heading_of
from aeromap_fg.io.measurements import check_covariance
from tests.frontend.synthetic import UprightOnlyMatcher, body_pose, render


def make_frames(world, camera, n=4, seed=0):
    site, dsm = world
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n):
        psi = rng.uniform(0, 2 * np.pi)
        e, n_ = rng.uniform(-700, 700), rng.uniform(-500, 500)
        T = body_pose(e, n_, 430 + rng.uniform(400, 600), psi, rng.normal(0, 0.03), rng.normal(0, 0.03))
        gimbal = (rng.normal(0, 2), rng.normal(0, 2), 0.0)
        prior = T.copy()
        prior[:2, 3] += rng.normal(0, 15, 2)
        frames.append((T, gimbal, prior, render(site, dsm, camera, T @ camera.T_body_camera(gimbal))))
    return frames


@pytest.fixture(scope="module")
def relief_frames(relief_world, camera):
    return make_frames(relief_world, camera)


@pytest.fixture(scope="module")
def building_frames(building_world, camera):
    return make_frames(building_world, camera, seed=1)


def run(world, camera, frames, **config):
    loc = Localizer(world[0], camera, {"matcher": "sift", **config})
    out = [loc.localize(img, float(k), g, prior) for k, (T, g, prior, img) in enumerate(frames)]
    errors = [np.linalg.norm(m.T_world_body[:3, 3] - f[0][:3, 3]) if m.status == "ok" else np.inf for m, f in zip(out, frames)]
    return out, np.array(errors)


def test_dense_dem_pnp_recovers_the_body_pose(relief_world, camera, relief_frames):
    out, errors = run(relief_world, camera, relief_frames)
    assert [m.status for m in out] == ["ok"] * len(out)
    assert np.all(errors < 2.0), errors
    for m, (T, *_rest) in zip(out, relief_frames):
        assert np.degrees(np.linalg.norm(pose_error_xi(m.T_world_body, T)[:3])) < 0.5
        check_covariance(m.cov_xi, "measurement")
        assert set(EXTRA_COLUMNS) <= set(m.extras)
        assert m.extras["n_raw"] >= m.extras["n_masked"] >= m.extras["n_inliers"] >= 12
        assert m.extras["ms_total"] >= m.extras["ms_matching"]
        assert abs(m.extras["lat"] - 47.0) < 0.1 and abs(m.extras["lon"] + 99.0) < 0.1
        # covariance scale is plausible: the 3-sigma translation ellipsoid holds the error
        xi = pose_error_xi(m.T_world_body, T)
        assert xi[3:] @ np.linalg.solve(m.cov_xi[3:, 3:], xi[3:]) < 50.0


def test_osm_mask_removes_building_matches(building_world, camera, building_frames):
    site = building_world[0]
    out, errors = run(building_world, camera, building_frames, osm_mask=True, osm_dilate_m=0.0)
    out_nomask, _ = run(building_world, camera, building_frames, osm_mask=False)
    assert np.all(errors < 3.0), errors
    dropped = [m.extras["n_raw"] - m.extras["n_masked"] for m in out]
    assert sum(dropped) > 0
    assert all(m.extras["n_raw"] == m.extras["n_masked"] for m in out_nomask)
    assert site.buildings.mean() > 0.02


def test_baselines_rank_as_in_the_paper_on_relief(relief_world, camera, relief_frames):
    _, dense = run(relief_world, camera, relief_frames)
    _, homography = run(relief_world, camera, relief_frames, baseline="homography")
    _, footprint = run(relief_world, camera, relief_frames, baseline="footprint-pnp")
    assert np.all(np.isfinite(homography)) and np.all(np.isfinite(footprint))
    # flat-ground homography ignores 30 m of relief; four lifted corners use it coarsely
    assert np.mean(dense) < np.mean(footprint) < np.mean(homography)
    assert np.mean(homography) < 80.0


def test_failures_keep_the_timestamp_and_give_a_reason(relief_world, camera, relief_frames):
    site = relief_world[0]
    loc = Localizer(site, camera, {"matcher": "sift"})
    T, g, prior, img = relief_frames[0]
    far = prior.copy()
    far[0, 3] += 1e5
    low = prior.copy()
    low[2, 3] = 100.0
    blank = np.full_like(img, 90)
    cases = {"prior_outside_map": (img, far), "prior_below_ground": (img, low), "too_few_matches": (blank, prior)}
    for reason, (image, p) in cases.items():
        m = loc.localize(image, 12.5, g, p)
        assert m.status == reason and m.t_capture == 12.5
        assert np.all(np.isnan(m.T_world_body))
    wrong_place = prior.copy()
    wrong_place[:2, 3] += [600.0, 400.0]  # the tile then shows other ground
    assert loc.localize(img, 1.0, g, wrong_place).status != "ok"


class OracleAdapter:
    """Returns the true rectification under the adapter contract (tile(c, size0, yaw, scale) = UAV ground)."""

    def __init__(self, truth_heading, width_m):
        self.truth_heading, self.width_m, self.calls = truth_heading, width_m, []

    def estimate(self, uav_rgb, tile_rgb, prior):
        self.calls.append(prior)
        from types import SimpleNamespace

        return SimpleNamespace(scale=self.width_m / prior.tile_size_m, yaw_rad=self.truth_heading, confidence=0.9)


def test_adapter_rectification_replaces_the_prior_heading(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    bad_heading = prior.copy()
    R = bad_heading[:3, :3]
    c, s = math.cos(2.0), math.sin(2.0)
    bad_heading[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ R  # prior heading 115 deg off
    agl = T[2, 3] - site.height(T[0, 3], T[1, 3])
    oracle = OracleAdapter(heading_of(T[:3, :3]), agl / camera.K[0, 0] * camera.width)
    loc = Localizer(site, camera, {"matcher": "sift", "adapter": "oracle"}, adapter=oracle)
    m = loc.localize(img, 0.0, g, bad_heading)
    assert m.status == "ok" and len(oracle.calls) == 1
    assert abs(m.extras["adapter_yaw_deg"] - math.degrees(heading_of(T[:3, :3]))) < 1e-6
    assert np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 2.0


def test_yaw_check_recovers_an_adapter_yaw_off_by_a_half_or_quarter_turn(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    agl = T[2, 3] - site.height(T[0, 3], T[1, 3])
    width_m = agl / camera.K[0, 0] * camera.width
    truth = heading_of(T[:3, :3])

    def localize(adapter_yaw, **config):
        matcher = UprightOnlyMatcher()
        loc = Localizer(site, camera, {"adapter": "oracle", **config}, matcher=matcher, adapter=OracleAdapter(adapter_yaw, width_m))
        return loc.localize(img, 0.0, g, prior), matcher.calls

    flipped, calls = localize(truth + math.pi, yaw_check_offsets_deg=[180])
    assert flipped.status == "ok" and calls == 2
    assert flipped.extras["yaw_hypotheses"] == 2 and flipped.extras["yaw_offset_deg"] == 180.0
    assert np.linalg.norm(flipped.T_world_body[:3, 3] - T[:3, 3]) < 2.0
    unchecked, calls = localize(truth + math.pi, yaw_check_inliers=0)
    assert unchecked.status != "ok" and calls == 1 and unchecked.extras["yaw_hypotheses"] == 1
    quarter, calls = localize(truth - math.radians(95.0))  # default turns 90, 180, 270: stops at the first strong one
    assert quarter.status == "ok" and quarter.extras["yaw_offset_deg"] == 90.0 and calls == 2
    assert np.linalg.norm(quarter.T_world_body[:3, 3] - T[:3, 3]) < 2.0
    half, calls = localize(truth + math.pi)  # 90 is tried first, then 180 wins
    assert half.status == "ok" and half.extras["yaw_offset_deg"] == 180.0 and calls == 3 and half.extras["yaw_hypotheses"] == 3
    right, calls = localize(truth)  # a strong registration is not matched twice
    assert right.status == "ok" and right.extras["n_inliers"] >= 30 and calls == 1 and right.extras["yaw_offset_deg"] == 0.0
    with pytest.raises(ConfigError, match="yaw_check_offsets_deg"):
        LocalizerConfig(yaw_check_offsets_deg=["half"])


def test_yaw_check_is_skipped_for_a_rotation_invariant_matcher(relief_world, camera, relief_frames):
    from aeromap_fg.frontend.matchers.sift import SiftMatcher

    class CountingSift(SiftMatcher):
        calls = 0

        def match(self, uav_rgb, tile_rgb):
            self.calls += 1
            return super().match(uav_rgb, tile_rgb)

    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    agl = T[2, 3] - site.height(T[0, 3], T[1, 3])
    matcher = CountingSift()
    adapter = OracleAdapter(heading_of(T[:3, :3]) + math.pi, agl / camera.K[0, 0] * camera.width)
    loc = Localizer(site, camera, {"adapter": "oracle", "yaw_check_inliers": 10**6}, matcher=matcher, adapter=adapter)
    m = loc.localize(img, 0.0, g, prior)  # SIFT registers the upside-down tile as well
    assert m.status == "ok" and matcher.calls == 1 and m.extras["yaw_hypotheses"] == 1
    assert np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 2.0


def test_config_is_validated():
    with pytest.raises(ConfigError):
        LocalizerConfig.from_mapping({"baseline": "nope"})
    with pytest.raises(ConfigError):
        LocalizerConfig.from_mapping({"no_such_key": 1})
    with pytest.raises(ConfigError):
        LocalizerConfig.from_mapping({"pnp_solver": "x"})


def test_heading_convention():
    assert abs(heading_of(body_pose(0, 0, 0, 0.3)[:3, :3]) % (2 * np.pi) - 0.3) < 1e-9


def test_prior_covariance_sizes_the_search_region(relief_world, camera, relief_frames):
    from aeromap_fg.errors import InputError
    from aeromap_fg.frontend.localizer import prior_heading_sigma, prior_horizontal_cov

    loc = Localizer(relief_world[0], camera, {"matcher": "sift", "search_sigma_k": 3.0, "max_search_radius_m": 100.0})
    T = body_pose(0.0, 0.0, 800.0, 0.7, 0.0, 0.0)
    assert loc.search_radius_m(T, None) == loc.config.prior_radius_m
    cov = np.diag([1e-4, 1e-4, np.radians(10) ** 2, 10.0**2, 4.0**2, 1.0])
    # the body's x axis (sigma 10 m) is horizontal: the semi-major axis is 10 m whatever the heading
    assert loc.search_radius_m(T, cov) == pytest.approx(30.0)
    H = prior_horizontal_cov(T, cov)
    assert np.trace(H) == pytest.approx(116.0) and np.linalg.eigvalsh(H)[0] == pytest.approx(16.0)
    assert prior_heading_sigma(T, cov) == pytest.approx(np.radians(10))
    assert loc.search_radius_m(T, np.diag([0, 0, 0, 1e4, 1e4, 1.0])) == 100.0  # capped
    assert loc.search_radius_m(T, np.zeros((6, 6))) == loc.config.min_search_radius_m
    Tt, g, prior, img = relief_frames[0]
    m = loc.localize(img, 0.0, g, prior, prior_cov=np.diag([1e-4, 1e-4, 1e-3, 225.0, 225.0, 1.0]))
    assert m.status == "ok" and m.extras["search_radius_m"] == pytest.approx(45.0)
    with pytest.raises(InputError):
        loc.localize(img, 0.0, g, prior, prior_cov=np.eye(3))
