"""Each front-end stage on the simulator's tiny world (true poses and depth from the simulator)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from aeromap_fg.cli import main
from aeromap_fg.frontend.covariance import pose_error_xi
from aeromap_fg.frontend.lifting import BuildingMask, lift_matches
from aeromap_fg.frontend.localizer import EXTRA_COLUMNS, Localizer
from aeromap_fg.frontend.matchers import make_matcher
from aeromap_fg.frontend.priors import interpolate_pose
from aeromap_fg.frontend.verification import verify
from aeromap_fg.io.measurements import CORE_COLUMNS, read_measurements
from aeromap_fg.lie import inv_T


def truth(flight, frame):
    return interpolate_pose(flight.gt.timestamps, flight.gt.poses, frame.t)


def matched_frame(site, flight, index=3):
    """Run the localizer's rectification + matching on one frame; returns what the stages need."""
    frame = flight.frames[index]
    T = truth(flight, frame)
    loc = Localizer(site, flight.camera, {"matcher": "sift"})
    image = flight.read_image(frame)
    agl = T[2, 3] - loc.ground_height(T[0, 3], T[1, 3])
    width_m, yaw, _, _ = loc.rectification(image, T, agl)
    side = 1.4 * width_m + 50.0
    tile = site.tile(T[:2, 3], side, int(round(side / (width_m / flight.camera.width))), yaw_rad=yaw)
    matches = loc.matcher.match(image, tile.image)
    return frame, T, image, tile, matches


def true_points(flight, frame, T_world_body, pixels):
    """World points seen at ``pixels`` from the simulator's depth and the true pose."""
    depth = flight.read_depth(frame)
    cam = flight.camera
    T_wc = T_world_body @ cam.T_body_camera(frame.gimbal_rpy_deg)
    ij = np.round(pixels).astype(int)
    z = depth[ij[:, 1].clip(0, depth.shape[0] - 1), ij[:, 0].clip(0, depth.shape[1] - 1)]
    import cv2

    ideal = cv2.undistortPoints(pixels.reshape(-1, 1, 2), cam.K, cam.dist).reshape(-1, 2)
    p_c = np.c_[ideal * z[:, None], z]
    return p_c @ T_wc[:3, :3].T + T_wc[:3, 3], z > 0


def test_matches_map_back_to_the_true_ground(tiny_world):
    site, flight = tiny_world
    frame, T, image, tile, m = matched_frame(site, flight)
    assert len(m) >= 40
    v = verify(m.kpts_uav, m.kpts_tile, "homography", 4.0)
    assert v.ok and v.n_inliers >= 0.5 * len(m)
    en = tile.tile_px_to_enu(m.kpts_tile[v.inliers])
    X, valid = true_points(flight, frame, T, m.kpts_uav[v.inliers])
    # horizontal disagreement of matched ground points: map pixels vs true 3D points
    d = np.linalg.norm(en[valid] - X[valid, :2], axis=1)
    assert np.median(d) < 1.5


def test_osm_mask_and_dem_lifting_against_true_depth(tiny_world):
    site, flight = tiny_world
    dz_all, dz_kept, n_building = [], [], 0
    for index in range(len(flight.frames)):
        frame, T, image, tile, m = matched_frame(site, flight, index)
        map_uv = tile.tile_px_to_map_px(m.kpts_tile)
        X, valid = true_points(flight, frame, T, m.kpts_uav)
        mask = BuildingMask(site.buildings)
        masked = lift_matches(site, map_uv, mask)
        plain = lift_matches(site, map_uv, None)
        in_b = mask(map_uv)
        assert masked.n_building == int(in_b.sum()) and plain.n_building == 0
        assert not np.any(in_b[masked.keep]) and np.array_equal(masked.keep, plain.keep & ~in_b)
        # heights of the lifted points vs the true 3D points seen by the UAV (depth maps)
        dz = np.abs(plain.points_world[:, 2] - X[plain.keep, 2])
        dz_all += list(dz[valid[plain.keep]])
        kept = masked.keep[plain.keep]
        dz_kept += list(dz[kept & valid[plain.keep]])
        n_building += int(in_b.sum())
    assert n_building > 0
    assert np.median(dz_kept) < 1.0  # bare-earth lifting is right off the buildings
    assert np.mean(dz_kept) < np.mean(dz_all)  # and the mask removes the worst lifts


def test_localize_frames_against_truth(tiny_world):
    site, flight = tiny_world
    loc = Localizer(site, flight.camera, {"matcher": "sift"})
    rng = np.random.default_rng(0)
    pos, rot = [], []
    for frame in flight.frames:
        T = truth(flight, frame)
        prior = T.copy()
        prior[:2, 3] += rng.normal(0, 10, 2)
        m = loc.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, prior)
        if m.status == "ok":
            pos.append(np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]))
            rot.append(np.degrees(np.linalg.norm(pose_error_xi(m.T_world_body, T)[:3])))
            # the body pose really went through the gimbal: the camera pose agrees too
            T_wc_true = T @ flight.camera.T_body_camera(frame.gimbal_rpy_deg)
            T_wc = m.T_world_body @ flight.camera.T_body_camera(frame.gimbal_rpy_deg)
            assert np.linalg.norm((inv_T(T_wc) @ T_wc_true)[:3, 3]) < 5.0
    assert len(pos) >= len(flight.frames) - 1
    assert np.median(pos) < 1.5 and np.max(pos) < 5.0
    assert np.median(rot) < 1.0


def test_baselines_on_tiny_are_worse_than_dense(tiny_world):
    site, flight = tiny_world
    errors = {}
    for name, cfg in {"dense": {}, "homography": {"baseline": "homography"}}.items():
        loc = Localizer(site, flight.camera, {"matcher": "sift", **cfg})
        e = []
        for frame in flight.frames[1:7]:
            T = truth(flight, frame)
            m = loc.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, T)
            e.append(np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) if m.status == "ok" else 1e3)
        errors[name] = np.mean(e)
    assert errors["dense"] < errors["homography"]


def test_cli_localize_writes_the_measurements_csv(tiny_world, tmp_path):
    site, flight = tiny_world
    out = tmp_path / "m.csv"
    rc = main(["localize", "--flight", str(flight.path), "--matcher", "sift", "--every", "2", "--seed", "3", "--out", str(out)])
    assert rc == 0
    with out.open() as fh:
        header = next(csv.reader(fh))
    assert header == CORE_COLUMNS + EXTRA_COLUMNS
    rows = read_measurements(out, include_failed=True)
    assert [r.t_capture for r in rows] == [f.t for f in flight.frames[::2]]
    ok = [r for r in rows if r.status == "ok"]
    assert len(ok) >= len(rows) - 1
    for r in ok:
        T = interpolate_pose(flight.gt.timestamps, flight.gt.poses, r.t_capture)
        assert np.linalg.norm(r.T_world_body[:3, 3] - T[:3, 3]) < 5.0
        assert r.extras["n_inliers"] >= 12 and r.extras["ms_total"] > 0
        # the CLI runs the localize stage: arrival = capture + the measured front-end time
        assert r.t_arrival == pytest.approx(r.t_capture + r.extras["ms_total"] / 1000.0, abs=1e-6)
    assert (tmp_path / "m.yaml").is_file()


def test_cli_localize_bad_input_is_one_line(tmp_path, capsys):
    assert main(["localize", "--flight", str(tmp_path / "nope"), "--out", str(tmp_path / "m.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "localize" in err[0]


@pytest.mark.learned
def test_learned_matcher_on_one_tiny_frame(tiny_world):
    from tests.frontend.helpers import learned_or_skip

    learned_or_skip()
    site, flight = tiny_world
    frame = flight.frames[3]
    T = truth(flight, frame)
    loc = Localizer(site, flight.camera, {"matcher": "xfeat-lighterglue", "matcher_config": {"top_k": 1024}})
    m = loc.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, T)
    assert m.status == "ok" and np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 3.0


def test_a_prior_below_ground_localizes_when_its_vertical_sigma_reaches_the_air(tiny_world):
    """An estimator's predicted height drifts below the DEM: 30 m under ground with a 50 m
    vertical sigma is localized at a height the prior admits, and PnP measures the real one;
    without a covariance, or with a sigma too small to reach min_agl_m, it is refused."""
    site, flight = tiny_world
    loc = Localizer(site, flight.camera, {"matcher": "sift"})
    frame = flight.frames[3]
    T = truth(flight, frame)
    image = flight.read_image(frame)
    ground = loc.ground_height(T[0, 3], T[1, 3])
    prior = T.copy()
    prior[2, 3] = ground - 30.0

    def cov(sigma_up):
        return np.diag([0.02**2, 0.02**2, 0.05**2, 5.0**2, 5.0**2, sigma_up**2])

    m = loc.localize(image, frame.t, frame.gimbal_rpy_deg, prior, prior_cov=cov(50.0))
    assert m.extras["height_rule"] == "clamped" and m.extras["agl_prior_m"] == pytest.approx(-30.0)
    assert loc.config.min_agl_m < m.extras["agl_m"] <= -30.0 + loc.config.search_sigma_k * 50.0
    assert m.status == "ok"
    assert np.linalg.norm(m.T_world_body[:2, 3] - T[:2, 3]) < 5.0
    assert abs(m.T_world_body[2, 3] - T[2, 3]) < 5.0  # the height is PnP's, not the clamped one
    for refused in (loc.localize(image, frame.t, frame.gimbal_rpy_deg, prior),
                    loc.localize(image, frame.t, frame.gimbal_rpy_deg, prior, prior_cov=cov(10.0))):
        assert refused.status == "prior_below_ground" and refused.extras["height_rule"] == "refused"
