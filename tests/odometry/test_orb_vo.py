"""orb-vo on a small self-rendered flight: nadir frames of a real NAIP image over a flat DEM."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from aeromap_fg import lie
from aeromap_fg.lie import make_T
from tests.conftest import shared_path

cv2 = pytest.importorskip("cv2")


def _make_world(tmp_path, n_frames=25, step_m=90.0, yaw_step_deg=1.5, agl_m=900.0, ground_m=250.0, frame_dt_s=1.0):
    import rasterio

    from aeromap_fg.flight import Camera, write_frames_csv
    from aeromap_fg.geo.frame import SiteFrame
    from aeromap_fg.io.trajectory import write_tum
    from aeromap_fg.site import MapGrid, write_site

    with rasterio.open(shared_path("naip_nd", "m_4709963_se_14_1_20200831.tif")) as ds:
        sat = np.moveaxis(ds.read([1, 2, 3]), 0, -1).copy()
        gsd = float(ds.res[0])
    h, w = sat.shape[:2]
    grid = MapGrid(width=w, height=h, gsd_m=gsd, e_min=-w * gsd / 2, n_max=h * gsd / 2)
    dem = np.full((h, w), ground_m, dtype=np.float32)
    site = write_site(tmp_path / "site", name="naip-flat", frame=SiteFrame(47.4, -99.1, 0.0), grid=grid, satellite=sat,
                      dem=dem, buildings=np.zeros((h, w), bool), provenance={"satellite": "NAIP 2020 (test)"})
    cam = Camera(width=320, height=240, K=np.array([[200.0, 0, 159.5], [0, 200.0, 119.5], [0, 0, 1]]))
    flight = tmp_path / "flight"
    (flight / "frames").mkdir(parents=True)
    times, poses, rows = [], [], []
    uu, vv = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    rays_c = np.stack([(uu - cam.cx) / cam.fx, (vv - cam.cy) / cam.fy, np.ones_like(uu)], -1)
    for i in range(n_frames):
        yaw = math.radians(20.0 + yaw_step_deg * i)
        c, s = math.cos(yaw), math.sin(yaw)
        pos = np.array([-400.0 + step_m * i * c, -300.0 + step_m * i * s, ground_m + agl_m + 5 * math.sin(i / 4)])
        T_wb = make_T(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), pos)
        rpy = np.array([0.0, 0.0, 0.0])
        T_wc = T_wb @ cam.T_body_camera(rpy)
        rw = rays_c @ T_wc[:3, :3].T
        lam = (ground_m - T_wc[2, 3]) / rw[..., 2]
        E = T_wc[0, 3] + lam * rw[..., 0]
        N = T_wc[1, 3] + lam * rw[..., 1]
        mu, mv = grid.enu_to_pixel(E, N)
        img = cv2.remap(sat, mu.astype(np.float32), mv.astype(np.float32), cv2.INTER_LINEAR)
        name = f"{i:04d}.png"
        cv2.imwrite(str(flight / "frames" / name), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        times.append(10.0 + frame_dt_s * i)
        poses.append(T_wb)
        rows.append((10.0 + frame_dt_s * i, name, rpy, None))
    write_frames_csv(flight / "frames" / "frames.csv", rows)
    (flight / "camera.yaml").write_text(yaml.safe_dump(cam.to_dict()))
    (flight / "flight.yaml").write_text(yaml.safe_dump({"name": "naip-line", "site": "../site"}))
    write_tum(flight / "gt.tum", np.array(times), np.array(poses))
    return flight, site, np.array(poses)


def test_orb_vo_recovers_metric_increments(tmp_path):
    from aeromap_fg.odometry import make_odometry

    flight, _, poses = _make_world(tmp_path)
    src = make_odometry("orb-vo", flight=flight)  # auto: the planar scene selects the homography
    steps = src.steps()
    assert src.stats["failures"] == 0 and src.stats["inliers_median"] > 100
    assert src.stats["chosen"]["homography"] > 0.8 * len(steps)
    assert len(steps) == len(poses) - 1
    t_err, r_err = [], []
    for i, s in enumerate(steps):
        true = lie.inv_T(poses[i]) @ poses[i + 1]
        xi = lie.log_se3(lie.inv_T(true) @ s.T_from_to)
        t_err.append(np.linalg.norm(xi[3:]) / np.linalg.norm(true[:3, 3]))
        r_err.append(math.degrees(np.linalg.norm(xi[:3])))
        assert np.all(np.linalg.eigvalsh(s.cov_xi) > 0)
    # monocular nadir VO at 900 m with 90 m steps: a few percent per step (tilt-translation
    # ambiguity), never a wrong scale or direction
    assert np.median(t_err) < 0.06 and max(t_err) < 0.3, (np.median(t_err), max(t_err))
    assert np.median(r_err) < 0.5 and max(r_err) < 2.0, (np.median(r_err), max(r_err))
    # dead-reckoned end point within a few percent of the distance flown
    T = poses[0]
    for s in steps:
        T = T @ s.T_from_to
    flown = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum()
    assert np.linalg.norm(T[:3, 3] - poses[-1][:3, 3]) < 0.05 * flown
    # scale from the DEM: a DEM 300 m higher (600 m above ground) shrinks every step by 2/3
    from aeromap_fg.site import load_site

    site = load_site(tmp_path / "site")
    site.dem[...] += 300.0
    low = make_odometry("orb-vo", flight=flight, site=site, method="homography", max_frames=6).steps()
    for s_hi, s_lo in zip(steps, low):
        ratio = np.linalg.norm(s_lo.T_from_to[:3, 3]) / np.linalg.norm(s_hi.T_from_to[:3, 3])
        assert abs(ratio - 600.0 / 900.0) < 0.05, ratio


def test_orb_vo_covariance_is_per_frame_pair_whatever_the_time_between_frames(tmp_path):
    """The same frames 1 s and 4 s apart: the same increments and covariances (the module
    docstring says why VO's error is per frame pair, unlike ref-odom's density)."""
    from aeromap_fg.odometry import make_odometry

    runs = {}
    for dt in (1.0, 4.0):
        flight, _, _ = _make_world(tmp_path / f"dt{dt:g}", n_frames=5, frame_dt_s=dt)
        runs[dt] = make_odometry("orb-vo", flight=flight, method="homography").steps()
    assert len(runs[1.0]) == len(runs[4.0]) == 4
    for a, b in zip(runs[1.0], runs[4.0]):
        assert b.t_to - b.t_from == pytest.approx(4.0 * (a.t_to - a.t_from))
        assert np.allclose(a.T_from_to, b.T_from_to, atol=1e-9)
        # a density beta would make the 4 s pairs' beta terms twice as large
        assert np.allclose(a.cov_xi, b.cov_xi, rtol=1e-9, atol=0)


def test_orb_vo_feeds_the_fuse_cli(tmp_path):
    from aeromap_fg.backend.simulate import simulate_measurements
    from aeromap_fg.cli import main
    from aeromap_fg.io.measurements import write_measurements
    from aeromap_fg.io.trajectory import read_tum

    flight, _, _ = _make_world(tmp_path, n_frames=12)
    gt = read_tum(flight / "gt.tum")
    write_measurements(tmp_path / "M.csv", simulate_measurements(gt, rate_hz=0.5, sigma_pos_m=5.0, seed=1))
    out = tmp_path / "run"
    assert main(["fuse", "--odometry", "orb-vo", "--flight", str(flight), "--gt", str(flight / "gt.tum"),
                 "--measurements", str(tmp_path / "M.csv"), "--estimator", "isam2", "--out", str(out)]) == 0
    import json

    info = json.loads((out / "run.json").read_text())
    assert info["flight"] == "flight" and info["estimator"] == "isam2"
    est = read_tum(out / "smoothed.tum")
    assert np.linalg.norm(est.positions - gt.positions, axis=1).max() < 20.0  # 5 m measurements every 2 frames


def test_degenerate_matches_are_a_failed_pair_not_a_crash():
    """OpenCV's five-point solver asserts on degenerate samples; orb-vo treats it as a failed pair."""
    import cv2

    from aeromap_fg.odometry.orb_vo import OrbVisualOdometry

    vo = OrbVisualOdometry.__new__(OrbVisualOdometry)

    def boom(*args, **kwargs):
        raise cv2.error("solvePoly")

    vo._motion_unguarded = boom
    assert vo._motion("essential", None, None, None, 1.0) == (None, 0)
