"""Geometric truth of the simulator: rendered frames agree with the DSM, the GT pose and the camera."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio

from aeromap_fg.flight import load_flight
from aeromap_fg.lie import inv_T
from aeromap_fg.site import load_site


def _truth(site_dir):
    with rasterio.open(site_dir / "truth" / "dsm.tif") as src:
        dsm = src.read(1)
    with rasterio.open(site_dir / "truth" / "frame_appearance.tif") as src:
        tex = np.moveaxis(src.read(), 0, 2)
    return dsm, tex


def _pose_at(flight, t):
    k = int(np.argmin(np.abs(flight.gt.timestamps - t)))
    assert abs(flight.gt.timestamps[k] - t) < 1e-4
    return flight.gt.poses[k]


def test_depth_back_projects_onto_the_dsm(tiny_sim):
    flight = load_flight(tiny_sim.flights["tiny_flight"])
    site = load_site(flight.site_path)
    dsm, _ = _truth(site.path)
    cam = flight.camera
    xy = cam.undistorted_grid()
    checked = 0
    for fr in flight.frames[::3]:
        T_wc = _pose_at(flight, fr.t) @ cam.T_body_camera(fr.gimbal_rpy_deg)
        depth = flight.read_depth(fr)
        ok = np.isfinite(depth)
        assert ok.mean() > 0.999  # the whole image sees the site
        pc = np.concatenate([xy, np.ones(xy.shape[:2] + (1,))], -1) * depth[..., None]
        pw = pc[ok] @ T_wc[:3, :3].T + T_wc[:3, 3]
        u, v = site.grid.enu_to_pixel(pw[:, 0], pw[:, 1])
        # the hit lies on the surface: on a cell top or on the wall of a taller cell
        col, row = np.floor(u + 0.5).astype(int), np.floor(v + 0.5).astype(int)
        err = pw[:, 2] - dsm[row, col]
        # depth PNGs are quantised to 1 cm, which moves the point by up to ~1 cm along the ray
        on_top = np.abs(err) < 0.05
        assert on_top.mean() > 0.7
        # the others are wall points: at a cell boundary, between the heights of the cells meeting there
        walls = ~on_top
        fu, fv = u + 0.5 - np.floor(u + 0.5), v + 0.5 - np.floor(v + 0.5)
        near_edge = np.minimum(np.minimum(fu, 1 - fu), np.minimum(fv, 1 - fv)) < 0.05
        assert near_edge[walls].mean() > 0.99
        r, c = np.clip(row[walls], 1, dsm.shape[0] - 2), np.clip(col[walls], 1, dsm.shape[1] - 2)
        nb = np.stack([dsm[r + dr, c + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
        z = pw[walls, 2]
        assert ((z <= nb.max(0) + 0.05) & (z >= nb.min(0) - 0.05)).mean() > 0.99
        checked += 1
    assert checked >= 2


def test_dsm_points_project_where_the_renderer_drew_them(tiny_sim):
    """Forward check: DSM cell centres projected with the GT pose and intrinsics (with distortion)."""
    flight = load_flight(tiny_sim.flights["tiny_flight"])
    site = load_site(flight.site_path)
    dsm, tex = _truth(site.path)
    cam = flight.camera
    fr = flight.frames[len(flight.frames) // 2]
    T_wc = _pose_at(flight, fr.t) @ cam.T_body_camera(fr.gimbal_rpy_deg)
    depth = flight.read_depth(fr)
    img = flight.read_image(fr).astype(float)
    g = site.grid
    rng = np.random.default_rng(0)
    rows = rng.integers(0, g.height, 60000)
    cols = rng.integers(0, g.width, 60000)
    e, n = g.pixel_to_enu(cols, rows)
    pw = np.column_stack([e, n, dsm[rows, cols]])
    pc = (pw - T_wc[:3, 3]) @ T_wc[:3, :3]
    uv, front = cam.project(pc)
    inside = front & (uv[:, 0] > 1) & (uv[:, 0] < cam.width - 2) & (uv[:, 1] > 1) & (uv[:, 1] < cam.height - 2)
    assert inside.sum() > 500
    uv, pc, rows, cols = uv[inside], pc[inside], rows[inside], cols[inside]
    ui, vi = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    d_img = depth[vi, ui]
    delta = d_img - pc[:, 2]
    # nothing is drawn behind a surface point (tolerance: half a pixel of a sloped/edge neighbourhood)
    assert (delta < 0.5).mean() > 0.97
    visible = np.abs(delta) < 0.3
    assert visible.mean() > 0.75
    # the colour there is that of the frame appearance at the point (after blur, noise, JPEG)
    grey_img = img[vi, ui].mean(1)[visible]
    grey_tex = tex[rows, cols].astype(float).mean(1)[visible]
    assert np.corrcoef(grey_img, grey_tex)[0, 1] > 0.8
    # and the map (other appearance) is correlated but not identical: the appearance gap
    grey_map = site.satellite[rows, cols, :3].astype(float).mean(1)[visible]
    assert np.mean(np.abs(grey_map - grey_tex)) > 5.0


def test_dem_lift_of_roofs_misses_the_building_height(tiny_sim):
    import json

    import cv2

    site = load_site(tiny_sim.sites["tiny_site"])
    dsm, _ = _truth(site.path)
    feats = json.loads((site.path / "truth" / "buildings.geojson").read_text())["features"]
    bid = cv2.imread(str(site.path / "truth" / "building_id.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    flat = [f for f in feats if f["properties"]["roof"] == "flat"]
    assert len(flat) > 20
    rng = np.random.default_rng(1)
    for f in flat[:80]:
        p = f["properties"]
        rows, cols = np.nonzero(bid == p["id"])
        if rows.size == 0:
            continue
        k = rng.integers(rows.size)
        e, n = site.grid.pixel_to_enu(cols[k], rows[k])
        lifted = float(site.lift(e, n)[..., 2])
        true_z = dsm[rows[k], cols[k]]
        # the roof is where the truth says, horizontal at the building's top
        assert true_z == pytest.approx(p["roof_top_m"], abs=0.01)
        # the DEM lift of a roof pixel lands on the ground: off by the building's height (up to terrain slope)
        assert true_z - lifted == pytest.approx(p["height_m"], abs=0.6)
        assert p["height_m"] >= 3.0


def test_ground_truth_flight_dynamics(tiny_sim):
    flight = load_flight(tiny_sim.flights["tiny_flight"])
    gt = flight.gt
    dt = np.diff(gt.timestamps)
    assert np.allclose(dt, 1 / 30.0, atol=1e-5)
    v = np.linalg.norm(np.diff(gt.positions, axis=0), axis=1) / dt
    assert 7.0 < np.median(v) < 11.0 and v.max() < 15.0
    site = load_site(flight.site_path)
    agl = gt.positions[:, 2] - site.lift(gt.positions[:, 0], gt.positions[:, 1])[:, 2]
    assert agl.min() > 55 and agl.max() < 110
    # the gimbal holds the camera nadir despite body roll/pitch; image top along the heading
    tilts, body_tilts = [], []
    for fr in flight.frames:
        T_wb = _pose_at(flight, fr.t)
        T_wc = T_wb @ flight.camera.T_body_camera(fr.gimbal_rpy_deg)
        z_cam = T_wc[:3, 2]
        tilts.append(np.degrees(np.arccos(-z_cam[2])))
        body_tilts.append(np.degrees(np.arccos(T_wb[2, 2])))
        up_in_image = -T_wc[:3, 1]  # image "up" (-y) in the world
        fwd = T_wb[:3, 0]
        assert np.dot(up_in_image[:2], fwd[:2]) / np.linalg.norm(fwd[:2]) / np.linalg.norm(up_in_image[:2]) > 0.98
    assert max(tilts) < 2.5
    assert max(body_tilts) > 1.0  # the body does pitch/roll (drag, turns), the gimbal compensates
    # coordinated turns: the thrust axis leans into the turn (positive yaw rate = left turn = lean left)
    yaw = np.unwrap(np.arctan2(gt.poses[:, 1, 0], gt.poses[:, 0, 0]))
    yaw_rate = np.gradient(yaw, gt.timestamps)
    lean_left = np.einsum("ni,ni->n", gt.poses[:, :3, 2], np.column_stack([-np.sin(yaw), np.cos(yaw), 0 * yaw]))
    turning = np.abs(yaw_rate) > 0.05
    assert turning.sum() > 30
    assert np.corrcoef(yaw_rate[turning], lean_left[turning])[0, 1] > 0.8
    # the dense VO stream: same columns, no depth, on the GT clock
    assert len(flight.vo_frames) > len(flight.frames) and all(f.depth_path is None for f in flight.vo_frames)
    # T_body_camera is not T_world_camera: the relative transform is what frames.csv angles give
    assert np.allclose(inv_T(T_wb) @ T_wc, flight.camera.T_body_camera(flight.frames[-1].gimbal_rpy_deg))
