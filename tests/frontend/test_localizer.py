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


@pytest.mark.parametrize("turns", ["tile", "frame"])
def test_yaw_check_recovers_an_adapter_yaw_off_by_a_half_or_quarter_turn(relief_world, camera, relief_frames, turns):
    """The same hypotheses, in the same order, whether the tile is rendered turned or the frame is turned."""
    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    agl = T[2, 3] - site.height(T[0, 3], T[1, 3])
    width_m = agl / camera.K[0, 0] * camera.width
    truth = heading_of(T[:3, :3])

    def localize(adapter_yaw, **config):
        matcher = UprightOnlyMatcher()
        loc = Localizer(site, camera, {"adapter": "oracle", "yaw_check_turns": turns, **config}, matcher=matcher,
                        adapter=OracleAdapter(adapter_yaw, width_m))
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

        def match_features(self, uav, tile):  # every registration, with or without the map feature cache
            self.calls += 1
            return super().match_features(uav, tile)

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


class RecordingMatcher:
    """Records the image sizes it is given and returns no matches (geometry-only tests)."""

    rotation_invariant = False

    def __init__(self):
        self.sizes = []

    def match(self, uav_rgb, tile_rgb):
        from aeromap_fg.frontend.matchers import Matches

        self.sizes.append((uav_rgb.shape[1], uav_rgb.shape[0], tile_rgb.shape[1]))
        return Matches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))


class FixedAdapter:
    def __init__(self, scale, yaw, confidence=0.9):
        self.scale, self.yaw, self.confidence, self.calls = scale, yaw, confidence, []

    def estimate(self, uav_rgb, tile_rgb, prior):
        from types import SimpleNamespace

        self.calls.append(prior)
        return SimpleNamespace(scale=self.scale, yaw_rad=self.yaw, confidence=self.confidence)


def test_an_adapter_scale_outside_the_altitude_band_is_refused(relief_world, camera, relief_frames):
    """Issue 12's crash: near a map corner an adapter said scale 0.016 (a 2 m footprint for a
    69 m one), the match scale fell below the config's own 0.05 and XFeat got a 38 x 21 px image
    (ZeroDivisionError).  The band refuses such a scale and the altitude prior's is used."""
    site = relief_world[0]
    T, g, prior, img = relief_frames[0]
    for scale, expect in ((0.016, "refused"), (5.9, "refused"), (None, "adapter")):
        matcher = RecordingMatcher()
        loc = Localizer(site, camera, {"adapter": "fixed"}, matcher=matcher, adapter=FixedAdapter(1.0, 0.3))
        agl = prior[2, 3] - loc.ground_height(prior[0, 3], prior[1, 3])
        width = loc.nadir_gsd_m(agl) * camera.width
        size0 = loc.config.adapter_tile_margin * loc.nadir_gsd_m(agl) * math.hypot(camera.width, camera.height)
        loc.adapter.scale = 1.1 * width / size0 if scale is None else scale
        m = loc.localize(img, 0.0, g, prior)
        assert m.status == "too_few_matches" and m.extras["rectification"] == f"adapter/{expect}"
        assert m.extras["adapter_scale"] == pytest.approx(loc.adapter.scale)
        w = width * (1.1 if scale is None else 1.0)
        assert m.extras["tile_size_m"] == pytest.approx(1.4 * w + 2 * 25.0)
        assert min(wh for s in matcher.sizes for wh in s[:2]) >= 100  # never a 38 x 21 px image
    # even with the band opened, the UAV image is never shrunk below min_match_image_px
    matcher = RecordingMatcher()
    loc = Localizer(site, camera, {"adapter": "fixed", "adapter_scale_band": [0.001, 1000]}, matcher=matcher, adapter=FixedAdapter(0.016, 0.3))
    m = loc.localize(img, 0.0, g, prior)
    assert m.extras["rectification"] == "adapter/adapter" and min(s[0] for s in matcher.sizes) >= min(camera.width, 512)
    # the frame turned instead of the tile (yaw_check_turns: frame): the unturned frame keeps its width,
    # a quarter-turned one has it as its height
    matcher = RecordingMatcher()
    loc = Localizer(site, camera, {"adapter": "fixed", "adapter_scale_band": [0.001, 1000], "yaw_check_turns": "frame"},
                    matcher=matcher, adapter=FixedAdapter(0.016, 0.3))
    loc.localize(img, 0.0, g, prior)
    assert matcher.sizes[0][0] >= min(camera.width, 512) and min(max(s[:2]) for s in matcher.sizes) >= min(camera.width, 512)
    with pytest.raises(ConfigError, match="yaw_check_turns"):
        LocalizerConfig(yaw_check_turns="both")
    with pytest.raises(ConfigError, match="adapter_scale_band"):
        LocalizerConfig(adapter_scale_band=(1.5, 2.0))


def test_matching_resolution_rule():
    from aeromap_fg.frontend.localizer import match_gsd_m

    cfg = LocalizerConfig()
    # 5 cm frames 1000 px wide over a 0.5 m map: the map upsampled 2x at most, but the frame kept 512 px wide
    assert match_gsd_m(0.05, 0.5, 50.0, cfg) == pytest.approx(50.0 / 512)
    # 640 px frames at 0.22 m over a 0.5 m map: the map upsampled 2x, the frame shrunk a little
    assert match_gsd_m(0.22, 0.5, 0.22 * 640, cfg) == pytest.approx(0.25)
    # without the image floor, 7 cm frames (issue 12's photos) would match at 0.25 m, not 0.14 m
    assert match_gsd_m(0.07, 0.5, 70.0, LocalizerConfig(min_match_image_px=128)) == pytest.approx(0.25)
    # 30 cm frames over a 0.15 m map: the UAV's own resolution, never finer
    assert match_gsd_m(0.30, 0.15, 300.0, cfg) == pytest.approx(0.30)
    assert match_gsd_m(0.30, 0.15, 300.0, LocalizerConfig(match_scale=0.5)) == pytest.approx(0.60)


def test_validity_at_match_points_is_the_tile_mask(relief_world):
    site = relief_world[0]
    e_min, n_min, e_max, n_max = site.grid.bounds_enu
    for yaw in (0.0, 0.4):  # an axis-aligned tile puts pixel centres on the map's edge
        tile = site.tile((e_max - 10.0, n_max - 20.0), 120.0, 301, yaw_rad=yaw)  # part of it off the map
        rng = np.random.default_rng(0)
        kt = rng.integers(0, 301, (5000, 2))
        edges = np.array([[0, 0], [300, 300], [0, 300], [300, 0]] + [[u, 300] for u in rng.integers(0, 301, 50)]
                         + [[300, v] for v in rng.integers(0, 301, 50)])
        kt = np.vstack([kt, edges])
        expected = tile.valid_mask[kt[:, 1], kt[:, 0]]
        assert 0 < expected.sum() < len(kt) and np.array_equal(tile.valid_at(kt), expected)
        # an independent reference (the mask is built on valid_at): the pixel centre in ENU inside the
        # map's extent, away from the edge where rounding decides
        en = tile.tile_px_to_enu(kt.astype(float))
        inside = (en[:, 0] >= e_min) & (en[:, 0] <= e_max) & (en[:, 1] >= n_min) & (en[:, 1] <= n_max)
        clear = np.min(np.abs(np.stack([en[:, 0] - e_min, en[:, 0] - e_max, en[:, 1] - n_min, en[:, 1] - n_max])),
                       axis=0) > 1e-6
        assert clear.sum() > 4000 and np.array_equal(tile.valid_at(kt)[clear], inside[clear])


def test_pnp_threshold_follows_the_matching_resolution(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[0]
    m = Localizer(site, camera, {"matcher": "sift"}).localize(img, 0.0, g, prior)
    assert m.status == "ok"
    ratio = m.extras["match_gsd_m"] / m.extras["uav_gsd_m"]
    assert m.extras["pnp_threshold_uav_px"] == pytest.approx(4.0 * ratio)
    assert m.extras["match_scale"] == pytest.approx(1 / ratio)
    assert m.extras["map_gsd_m"] == site.grid.gsd_m and ratio >= 1.0


def test_no_heading_withholds_every_heading_and_the_yaw_check_turns_the_tile(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    adapter = FixedAdapter(1.0, 0.0, confidence=0.0)  # finds no yaw
    loc = Localizer(site, camera, {"adapter": "fixed", "no_heading": True}, matcher=RecordingMatcher(), adapter=adapter)
    m = loc.localize(img, 0.0, g, prior)
    assert adapter.calls[0].heading_rad is None
    assert m.extras["rectification"].startswith("north/") and m.extras["adapter_yaw_deg"] == 0.0
    assert m.extras["yaw_hypotheses"] == 4  # the check runs for every adapter, none included
    loc = Localizer(site, camera, {"no_heading": True}, matcher=RecordingMatcher())
    m = loc.localize(img, 0.0, g, prior)
    assert m.extras["rectification"] == "north/prior" and m.extras["yaw_hypotheses"] == 4


def test_half_turned_metadata_heading_is_recovered_without_an_adapter(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    flipped = prior.copy()
    flipped[:3, :3] = np.diag([-1.0, -1.0, 1.0]) @ prior[:3, :3]  # heading a half turn off
    matcher = UprightOnlyMatcher()
    m = Localizer(site, camera, {}, matcher=matcher).localize(img, 0.0, g, flipped)
    assert m.status == "ok" and m.extras["yaw_offset_deg"] == 180.0
    assert np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 3.0


def test_trusted_prior_heading_replaces_the_adapter_yaw(relief_world, camera, relief_frames):
    from aeromap_fg.frontend.priors import prior_covariance

    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    adapter = FixedAdapter(1.0, 2.0)
    loc = Localizer(site, camera, {"adapter": "fixed"}, matcher=RecordingMatcher(), adapter=adapter)
    tight = loc.localize(img, 0.0, g, prior, prior_cov=prior_covariance(prior, 20.0, 5.0))
    loose = loc.localize(img, 0.0, g, prior, prior_cov=prior_covariance(prior, 20.0, 60.0))
    none = loc.localize(img, 0.0, g, prior)
    assert tight.extras["heading_sigma_deg"] == pytest.approx(5.0, rel=1e-3)
    assert tight.extras["rectification"].startswith("prior/") and loose.extras["rectification"].startswith("adapter/")
    assert none.extras["rectification"].startswith("adapter/")
    assert loose.extras["adapter_yaw_deg"] == pytest.approx(math.degrees(2.0))


def test_prior_outside_map_is_decided_by_the_footprint(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[0]
    loc = Localizer(site, camera, {}, matcher=RecordingMatcher())
    grid = site.grid
    agl = prior[2, 3] - loc.ground_height(prior[0, 3], prior[1, 3])
    width = loc.nadir_gsd_m(agl) * camera.width
    edge = prior.copy()
    edge[0, 3] = grid.e_max + 0.1 * width  # centre off the map, most of the footprint on it
    m = loc.localize(img, 0.0, g, edge)
    assert m.status != "prior_outside_map" and 0.3 < m.extras["footprint_on_map"] < 0.5
    edge[0, 3] = grid.e_max + 0.45 * width  # a sliver on the map
    assert loc.localize(img, 0.0, g, edge).status == "prior_outside_map"


def test_camera_heading_includes_the_gimbal_yaw(camera):
    from aeromap_fg.frontend.localizer import camera_heading

    T = body_pose(0.0, 0.0, 100.0, 0.4)
    assert camera_heading(T[:3, :3], camera.T_body_camera((0.0, 0.0, 0.0))) == pytest.approx(heading_of(T[:3, :3]))
    turned = camera_heading(T[:3, :3], camera.T_body_camera((0.0, 0.0, 30.0)))
    assert abs(abs(math.remainder(turned - 0.4, 2 * math.pi)) - math.radians(30.0)) < 1e-6


def test_a_large_prior_region_is_searched_as_several_tiles(relief_world, camera, relief_frames):
    from aeromap_fg.frontend.localizer import search_layout

    cfg = LocalizerConfig(max_tile_px=400, max_search_tiles=15)
    single = search_layout(100.0, (20.0, 20.0), 0.5, cfg)
    assert single.mode == "single" and single.offsets_m == ((0.0, 0.0),)
    tiles = search_layout(100.0, (150.0, 60.0), 0.5, cfg)  # capacity (400 x 0.5 - 140) / 2 = 30 m per tile
    assert tiles.mode == "tiles" and tiles.offsets_m[0] == (0.0, 0.0) and len(tiles.offsets_m) == 5 * 3
    assert tiles.half_extent_m <= 30.0 + 1e-9
    fewer = search_layout(100.0, (150.0, 60.0), 0.5, LocalizerConfig(max_tile_px=400, max_search_tiles=9))
    assert fewer.mode == "tiles" and len(fewer.offsets_m) <= 9 and fewer.gsd_m > 0.5  # coarser steps until 9 tiles fit
    coarse = search_layout(100.0, (150.0, 60.0), 0.5, LocalizerConfig(max_tile_px=400, max_search_tiles=1))
    assert coarse.mode == "coarse" and coarse.gsd_m == pytest.approx((140.0 + 300.0) / 400)
    # end to end: a prior 1.5 footprint widths off, with a covariance that says so, is found in a
    # side tile (the centre tile then holds only a sliver of the footprint)
    from aeromap_fg.frontend.localizer import match_gsd_m

    site, dsm = relief_world
    g = (0.0, 0.0, 0.0)
    T = body_pose(-100.0, 50.0, site.height(-100.0, 50.0) + 320.0, 0.8)  # a ~400 m footprint: room to be off on this map
    img = render(site, dsm, camera, T @ camera.T_body_camera(g))
    prior = T.copy()
    probe = Localizer(site, camera, {"matcher": "sift"})
    w = probe.nadir_gsd_m(T[2, 3] - probe.ground_height(T[0, 3], T[1, 3])) * camera.width
    gsd = match_gsd_m(w / camera.width, site.grid.gsd_m, w, probe.config)
    psi = heading_of(prior[:3, :3])
    off = prior.copy()
    off[:2, 3] = T[:2, 3] - 1.5 * w * np.array([math.cos(psi), -math.sin(psi)])  # along the tile's right axis
    cov = np.diag([1e-4, 1e-4, 1e-4, (0.5 * w) ** 2, (0.5 * w) ** 2, 1.0])
    config = {"matcher": "sift", "search_sigma_k": 2.5, "max_search_radius_m": 5 * w, "max_tile_px": int(2.3 * w / gsd)}
    m = Localizer(site, camera, config).localize(img, 0.0, g, off, prior_cov=cov)
    assert m.extras["search_mode"] == "tiles" and m.extras["search_tiles"] >= 2, (m.status, m.extras)
    assert m.status == "ok" and np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 5.0
    coarse = Localizer(site, camera, {**config, "search_mode": "coarse"}).localize(img, 0.0, g, off, prior_cov=cov)
    assert coarse.extras["search_mode"] == "coarse" and coarse.extras["search_tiles"] == 1
    assert coarse.extras["match_gsd_m"] > m.extras["match_gsd_m"]


def test_vegetation_mask_drops_matches_on_tree_crowns(relief_world, camera, relief_frames):
    site = relief_world[0]
    T, g, prior, img = relief_frames[0]
    vegetation = np.zeros(site.grid.shape, bool)
    vegetation[:, : site.grid.width // 2] = True  # the west half is "forest"
    site.vegetation = vegetation
    try:
        with_mask = Localizer(site, camera, {"matcher": "sift"}).localize(img, 0.0, g, prior)
        without = Localizer(site, camera, {"matcher": "sift", "vegetation_mask": False}).localize(img, 0.0, g, prior)
    finally:
        del site.vegetation
    assert without.extras.get("n_vegetation", 0) == 0
    assert with_mask.extras["n_vegetation"] > 0
    assert with_mask.extras["n_masked"] == without.extras["n_masked"] - with_mask.extras["n_vegetation"]


def test_no_heading_flag_reaches_the_config():
    from types import SimpleNamespace

    from aeromap_fg.cli.localize import frontend_overrides

    args = SimpleNamespace(matcher=None, adapter="learned", pose_solver=None, no_osm_mask=False, no_heading=True)
    overrides = frontend_overrides(args)
    assert overrides == {"adapter": "learned", "no_heading": True}
    assert LocalizerConfig.from_mapping(overrides).no_heading is True
    assert LocalizerConfig.from_mapping({"use_prior_heading": False}).use_prior_heading is False


def test_psf_antialias_blurs_to_the_map_and_still_localizes(relief_world, camera, relief_frames):
    from aeromap_fg.frontend.photometric import psf_sigma_px

    plain, _ = run(relief_world, camera, relief_frames[:2])
    # this world's frames are rendered from the map's own texture (no finer detail): the blur
    # costs accuracy here, so only the bookkeeping and a pose are asserted; its gain on frames
    # finer than the map is measured in results/frontend/real_imagery.md
    out, errors = run(relief_world, camera, relief_frames[:2], antialias="psf", map_psf_sigma_px=0.65)
    assert [m.status for m in out] == ["ok", "ok"] and np.all(errors < 10.0), errors
    for m, p in zip(out, plain):
        assert p.extras["psf_sigma_px"] == 0.0  # area: a box resize only
        expected = psf_sigma_px(m.extras["uav_gsd_m"], m.extras["match_gsd_m"], m.extras["map_gsd_m"], 0.65)
        assert m.extras["psf_sigma_px"] == pytest.approx(expected) and expected > 0.3
    for bad in ({"antialias": "gauss"}, {"normalise": "equalise"}, {"map_psf_sigma_px": -1.0}):
        with pytest.raises(ConfigError):
            LocalizerConfig.from_mapping(bad)


def test_baseline_flag_is_the_pose_solver():
    from aeromap_fg.cli import build_parser
    from aeromap_fg.cli.localize import frontend_overrides

    parser = build_parser()
    for flag in ("--baseline", "--pose-solver"):
        args = parser.parse_args(["localize", "--flight", "F", "--out", "m.csv", flag, "homography"])
        overrides = frontend_overrides(args)
        assert overrides == {"pose_solver": "homography"}
        assert LocalizerConfig.from_mapping(overrides).pose_solver == "homography"
    args = parser.parse_args(["localize", "--flight", "F", "--out", "m.csv", "--pose-solver", "nonsense"])
    with pytest.raises(ConfigError, match="nonsense"):
        LocalizerConfig.from_mapping(frontend_overrides(args))


def test_plausible_height_is_the_prior_truncated_to_the_band():
    from aeromap_fg.frontend.localizer import plausible_agl

    cfg = LocalizerConfig(min_agl_m=5.0, max_agl_m=400.0, search_sigma_k=3.0)
    assert plausible_agl(80.0, float("nan"), cfg).agl_m == 80.0  # above min_agl_m: the prior's own
    assert plausible_agl(80.0, float("nan"), cfg).rule == "prior"
    assert plausible_agl(-30.0, float("nan"), cfg).rule == "refused"  # no covariance
    assert plausible_agl(-30.0, 10.0, cfg).rule == "refused"  # 3 sigma reach 0 m < 5 m
    # the mean of N(-30, 50^2) restricted to [5, 120], against a sampled one
    rng = np.random.default_rng(0)
    x = rng.normal(-30.0, 50.0, 2_000_000)
    expected = x[(x >= 5.0) & (x <= 120.0)].mean()
    h = plausible_agl(-30.0, 50.0, cfg)
    assert h.rule == "clamped" and h.agl_m == pytest.approx(expected, abs=0.2)
    # the config's altitude range bounds the band from above
    low_ceiling = LocalizerConfig(min_agl_m=5.0, max_agl_m=20.0)
    assert 5.0 <= plausible_agl(-30.0, 50.0, low_ceiling).agl_m <= 20.0
    with pytest.raises(ConfigError):
        LocalizerConfig(min_agl_m=50.0, max_agl_m=20.0)


def test_typed_extras_are_the_csv_columns_and_old_files_still_read(tmp_path):
    import dataclasses

    from aeromap_fg.io.measurements import CORE_COLUMNS, read_measurements, write_measurements
    from aeromap_fg.types import FrontendExtras, PoseMeasurement

    assert EXTRA_COLUMNS == [f.name for f in dataclasses.fields(FrontendExtras)][:-1]  # all but ``other``
    x = FrontendExtras(n_raw=40, n_masked=31, search_mode="tiles", match_gsd_m=0.25)
    assert x["n_raw"] == 40 and x.get("n_inliers") is None and "n_inliers" not in x and x.get("n_vegetation", 0) == 0
    assert list(x) == ["n_raw", "n_masked", "match_gsd_m", "search_mode"]  # the set fields, in column order
    with pytest.raises(AttributeError):
        x.update(n_inlier=3)  # a misspelt column is refused, not written as a new one
    nan = np.full((4, 4), np.nan), np.full((6, 6), np.nan)
    path = write_measurements(tmp_path / "m.csv", [PoseMeasurement(1.0, *nan, None, "pnp_failed", x)], extra_columns=EXTRA_COLUMNS)
    header, row = path.read_text().splitlines()
    assert header.split(",") == CORE_COLUMNS + EXTRA_COLUMNS
    assert row.split(",")[46:50] == ["40", "31", "", ""]
    back = read_measurements(path, include_failed=True)[0].extras
    assert isinstance(back, FrontendExtras) and back == x and isinstance(back.n_raw, int)
    # a file from before the newer columns, with a column of another front end: still read
    old = tmp_path / "old.csv"
    old.write_text(",".join(CORE_COLUMNS + ["n_raw", "retrieval_score", "search_mode"]) + "\n"
                   + ",".join(["2.0", "", "too_few_matches"] + [""] * 43 + ["7", "0.25", "single"]) + "\n")
    r = read_measurements(old, include_failed=True)[0].extras
    assert r.n_raw == 7 and r.search_mode == "single" and r.height_rule is None and r["retrieval_score"] == 0.25


def test_registrations_per_frame_are_capped(relief_world, camera, relief_frames):
    """A frame that registers weakly everywhere (a blank image) over a search of several tiles
    with the yaw check: at most ``max_registrations`` tile x turn matches, tiles nearest first."""
    from tests.frontend.synthetic import UprightOnlyMatcher

    site = relief_world[0]
    T, g, prior, img = relief_frames[0]
    blank = np.full_like(img, 90)
    cov = np.diag([1e-4, 1e-4, 1e-4, 150.0**2, 150.0**2, 1.0])
    config = {"matcher": "sift", "max_tile_px": 256, "search_mode": "tiles", "max_search_radius_m": 600.0}
    counts = {}
    for cap in (36, 6, 1):
        matcher = UprightOnlyMatcher()
        m = Localizer(site, camera, {**config, "max_registrations": cap}, matcher=matcher).localize(blank, 0.0, g, prior, prior_cov=cov)
        assert m.status == "too_few_matches" and m.extras["search_mode"] == "tiles"
        counts[cap] = (matcher.calls, m.extras["yaw_hypotheses"], m.extras["search_tiles"])
    assert counts[36][0] > 6  # uncapped, the search goes on well past the cap below
    assert counts[6] == (6, 6, 2)  # the centre tile and its three turns, then the next tile and one turn
    assert counts[1] == (1, 1, 1)
    with pytest.raises(ConfigError):
        LocalizerConfig(max_registrations=0)


def test_every_packaged_frontend_preset_is_a_valid_config():
    from importlib.resources import files

    from aeromap_fg.stages.localize import frontend_config

    names = sorted(p.name[:-5] for p in files("aeromap_fg.configs").joinpath("frontend").iterdir() if p.name.endswith(".yaml"))
    assert {"default", "fast", "learned", "lowalt"} <= set(names)
    configs = {name: frontend_config(name) for name in names}
    assert configs["lowalt"].antialias == "psf" and configs["lowalt"].matcher_config == {"contrast_threshold": 0.005}
    assert configs["default"].antialias == "area" and configs["default"].normalise == "none"


def test_a_turned_frame_maps_its_points_back_exactly():
    """The yaw check turns the UAV frame, not the tile: a point found in the turned image is the
    same pixel of the original, exactly for quarter turns (a non-square image) and to within
    interpolation for 45 deg."""
    import cv2

    from aeromap_fg.frontend.localizer import turn_frame

    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (5, 8, 3), dtype=np.uint8)
    for deg in (0.0, 90.0, 180.0, 270.0, -90.0):
        t, back = turn_frame(image, deg)
        assert t.shape[:2] == ((5, 8) if deg % 180 == 0 else (8, 5))
        vv, uu = np.mgrid[: t.shape[0], : t.shape[1]]
        pts = np.stack([uu.ravel(), vv.ravel()], 1) @ back[:, :2].T + back[:, 2]
        idx = np.round(pts).astype(int)
        assert np.allclose(pts, idx, atol=1e-9) and np.array_equal(image[idx[:, 1], idx[:, 0]], t.reshape(-1, 3))
    assert np.array_equal(turn_frame(image, 90.0)[0], np.rot90(image, -1))  # clockwise
    smooth = cv2.GaussianBlur(rng.integers(0, 255, (60, 90), dtype=np.uint8), (0, 0), 4)
    t, back = turn_frame(smooth, 45.0)
    assert t.shape == (107, 107)  # the whole frame on the canvas (ceil of 150 / sqrt 2)
    p = np.array([[53.0, 53.0], [40.0, 60.0]])
    q = p @ back[:, :2].T + back[:, 2]
    assert np.allclose(q[0], [44.5, 29.5])  # centre to centre
    assert abs(float(t[60, 40]) - float(cv2.getRectSubPix(smooth, (1, 1), tuple(q[1]))[0, 0])) <= 2


def test_screening_registers_only_the_best_hypotheses_and_detects_each_tile_once(relief_world, camera, relief_frames):
    """``screen_registrations``: after a weak first registration every (tile, turn) is scored by the
    matcher's cheap matches and only the best is registered in full; the tile is detected once per
    resolution (the yaw check turns the frame).  Without a heading the first registration is skipped."""
    import cv2

    from aeromap_fg.frontend.matchers import Matches
    from aeromap_fg.frontend.matchers.sift import SiftMatcher

    def upright(m):
        if len(m) < 3:
            return m
        A, _ = cv2.estimateAffinePartial2D(m.kpts_uav, m.kpts_tile, method=cv2.RANSAC, ransacReprojThreshold=8.0)
        return m if A is not None and abs(math.atan2(A[1, 0], A[0, 0])) < math.pi / 4 else Matches.empty()

    class UprightFeatures(SiftMatcher):  # a yaw-sensitive matcher with features apart from images
        rotation_invariant = False

        def __init__(self):
            super().__init__()
            self.full, self.tiles = 0, 0

        def tile_features(self, rgb):
            self.tiles += 1
            return super().tile_features(rgb)

        def match_features(self, uav, tile):
            self.full += 1
            return upright(super().match_features(uav, tile))

        def screen_matches(self, uav, tile, budget):
            return upright(super().screen_matches(uav, tile, budget))

    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    agl = T[2, 3] - site.height(T[0, 3], T[1, 3])
    truth = heading_of(T[:3, :3])
    matcher = UprightFeatures()
    adapter = OracleAdapter(truth - math.radians(95.0), agl / camera.K[0, 0] * camera.width)
    loc = Localizer(site, camera, {"adapter": "oracle", "screen_registrations": 2, "screen_keypoints": 2000, "yaw_check_turns": "frame"}, matcher=matcher, adapter=adapter)
    m = loc.localize(img, 0.0, g, prior)
    assert m.status == "ok" and m.extras["yaw_offset_deg"] == 90.0 and np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 2.0
    assert m.extras["yaw_hypotheses"] == 2 and matcher.full == 2  # the prior's hypothesis, then the best screened
    assert matcher.tiles == 2  # one tile, detected at the matching and at the screening resolution
    # the tile rendered turned instead (yaw_check_turns: tile): the same hypothesis wins, each turn a tile of its own
    matcher = UprightFeatures()
    loc = Localizer(site, camera, {"adapter": "oracle", "screen_registrations": 2, "screen_keypoints": 2000}, matcher=matcher, adapter=adapter)
    m = loc.localize(img, 0.0, g, prior)
    assert m.status == "ok" and m.extras["yaw_offset_deg"] == 90.0 and m.extras["yaw_hypotheses"] == 2 and matcher.full == 2
    assert matcher.tiles == 1 + 3 + 1  # the prior's tile at full resolution; the three turned ones at the screening one; the winner's at full
    north = Localizer(site, camera, {"screen_registrations": 2, "screen_keypoints": 2000, "no_heading": True, "yaw_check_turns": "frame"},
                      matcher=UprightFeatures())
    m = north.localize(img, 0.0, g, prior)
    # this frame heads -66 deg: north-up turned by 270 deg leaves 24 deg, the one hypothesis registered
    assert m.extras["rectification"].startswith("north") and m.status == "ok" and m.extras["yaw_offset_deg"] == 270.0
    assert m.extras["yaw_hypotheses"] == 1 and north.matcher.full == 1  # no registration of the unturned north-up tile first


def test_screened_registration_crops_the_tile_to_the_placed_footprint(relief_world, camera, relief_frames, monkeypatch):
    """``screen_crop_margin``: the screened hypothesis is registered against only the tile's features
    inside the footprint its similarity placed (plus the margin), and still finds the pose; without
    screening the screening image is never built."""
    from aeromap_fg.frontend.matchers.sift import SiftMatcher

    class Counting(SiftMatcher):
        rotation_invariant = False  # so that the yaw check and the screening run

        def __init__(self):
            super().__init__()
            self.tile_sizes = []

        def match_features(self, uav, tile):
            self.tile_sizes.append(len(tile))
            return super().match_features(uav, tile)

    site = relief_world[0]
    T, g, prior, img = relief_frames[1]
    sizes, frames = {}, []
    for margin in (-1.0, 0.1):
        cfg = {"screen_registrations": 1, "screen_keypoints": 2000, "no_heading": True, "yaw_check_turns": "frame",
               "screen_crop_margin": margin}
        loc = Localizer(site, camera, cfg, matcher=Counting())
        m = loc.localize(img, 0.0, g, prior)
        assert m.status == "ok" and np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 2.0
        sizes[margin] = loc.matcher.tile_sizes
    assert len(sizes[-1.0]) == len(sizes[0.1]) == 1  # north-up: only the best screened hypothesis, registered once
    assert sizes[0.1][0] < 0.8 * sizes[-1.0][0]  # the tile holds the search region, more than the footprint
    # the guard: a placement scaled outside screen_crop_scale_band is registered on the whole tile
    # (a band of exactly 1 refuses every real similarity)
    loc = Localizer(site, camera, {**cfg, "screen_crop_scale_band": (1.0, 1.0)}, matcher=Counting())
    assert loc.localize(img, 0.0, g, prior).status == "ok" and loc.matcher.tile_sizes == sizes[-1.0]
    loc = Localizer(site, camera, {**cfg, "screen_crop_scale_band": (0.8, 1.25)}, matcher=Counting())
    similarity = lambda k: np.array([[k, 0.0, 3.0], [0.0, k, 4.0]])  # noqa: E731
    assert loc._crop_trusted(similarity(1.1)) and not loc._crop_trusted(similarity(0.7)) and not loc._crop_trusted(None)
    with pytest.raises(ConfigError, match="screen_crop_scale_band"):
        LocalizerConfig(screen_crop_scale_band=(1.1, 2.0))
    import aeromap_fg.frontend.localizer as localizer_module

    resizes = []
    resize = localizer_module.resize_for_matching
    monkeypatch.setattr(localizer_module, "resize_for_matching", lambda *a: resizes.append(a[1]) or resize(*a))
    loc = Localizer(site, camera, {"no_heading": True, "yaw_check_turns": "frame"}, matcher=Counting())
    make = loc._matching_frame
    loc._matching_frame = lambda *a: frames.append(make(*a)) or frames[-1]
    assert loc.localize(img, 0.0, g, prior).status == "ok"
    # no screening: the frame resized once, to the matching resolution, and no screening image
    assert len(frames) == 1 and "screen" not in frames[0]._turns
    assert resizes == ([] if frames[0].image.shape == img.shape else [frames[0].image.shape[1::-1]])
