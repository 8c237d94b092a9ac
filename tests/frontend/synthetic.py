"""A small self-made world for front-end unit tests: real NAIP texture, smooth relief, boxes.

Independent of the simulator so each stage can be checked against exact ground truth:
the UAV image is ray-marched against DEM + building heights (DSM) and coloured from the
orthophoto at the hit's (E, N), as a true orthophoto would show it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from aeromap_fg.lie import make_T
from aeromap_fg.site import MapGrid, Site, SiteFrame

R_GIMBAL_CAMERA = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    Ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    Rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


class SimCamera:
    """Stand-in with the ``aeromap_fg.flight.Camera`` contract (nadir gimbal mount)."""

    def __init__(self, width: int = 320, height: int = 240, f: float = 260.0, lever_arm=(0.1, 0.0, -0.05)):
        self.width, self.height = width, height
        self.K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
        self.dist = np.zeros(5)
        self.T_body_gimbal = make_T(np.eye(3), lever_arm)
        self.T_gimbal_camera = make_T(R_GIMBAL_CAMERA, np.zeros(3))

    def T_body_camera(self, gimbal_rpy_deg) -> np.ndarray:
        r, p, y = np.radians(np.asarray(gimbal_rpy_deg, float))
        return self.T_body_gimbal @ make_T(rot_zyx(r, p, y), np.zeros(3)) @ self.T_gimbal_camera


def body_pose(e: float, n: float, u: float, heading_rad: float, roll=0.0, pitch=0.0) -> np.ndarray:
    """T_world_body (FLU) at heading psi (clockwise from north): yaw_enu = pi/2 - psi."""
    return make_T(rot_zyx(roll, pitch, math.pi / 2 - heading_rad), [e, n, u])


def make_world(satellite: np.ndarray, gsd: float = 1.0, relief_m: float = 25.0, n_buildings: int = 25, building_h=(15.0, 40.0), seed: int = 0):
    """(site, dsm): a Site with smooth DEM relief plus a DSM with box buildings on it."""
    rng = np.random.default_rng(seed)
    h, w = satellite.shape[:2]
    grid = MapGrid(w, h, gsd, -w * gsd / 2, h * gsd / 2)
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    dem = 400.0 + relief_m * (np.sin(xx / w * 2.1 * np.pi + 0.3) * np.cos(yy / h * 1.7 * np.pi) + 0.3 * np.sin(yy / 37.0))
    buildings = np.zeros((h, w), bool)
    dsm = dem.copy()
    for _ in range(n_buildings):
        bw, bh = rng.integers(12, 30, 2)
        j, i = rng.integers(0, w - bw), rng.integers(0, h - bh)
        buildings[i:i + bh, j:j + bw] = True
        dsm[i:i + bh, j:j + bw] = dem[i:i + bh, j:j + bw].max() + rng.uniform(*building_h)
    site = Site(
        path=None, name="synthetic", frame=SiteFrame(47.0, -99.0, 400.0), grid=grid,
        satellite=np.ascontiguousarray(satellite[:, :, :3]), dem=dem.astype(np.float32), buildings=buildings, metadata={},
    )
    return site, dsm.astype(np.float32)


def render(site: Site, dsm: np.ndarray, camera: "SimCamera", T_world_camera: np.ndarray, texture: np.ndarray | None = None, step_m: float = 0.5) -> np.ndarray:
    """Ray-march the DSM from the camera and colour each hit from ``texture`` (default: the site map)."""
    texture = site.satellite if texture is None else texture
    g = site.grid
    v, u = np.mgrid[0:camera.height, 0:camera.width].astype(float)
    rays = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3) @ np.linalg.inv(camera.K).T
    d = rays @ T_world_camera[:3, :3].T
    c = T_world_camera[:3, 3]
    top, bottom = float(np.nanmax(dsm)) + 1.0, float(np.nanmin(dsm)) - 1.0
    hit = np.full(len(d), np.nan)
    prev_z = None
    for z in np.arange(top, bottom - step_m, -step_m):
        s = (z - c[2]) / d[:, 2]
        e, n = c[0] + s * d[:, 0], c[1] + s * d[:, 1]
        pu, pv = g.enu_to_pixel(e, n)
        j = np.clip(np.floor(pu + 0.5).astype(int), 0, g.width - 1)
        i = np.clip(np.floor(pv + 0.5).astype(int), 0, g.height - 1)
        below = dsm[i, j] >= z
        new = below & np.isnan(hit)
        hit[new] = z if prev_z is None else z + 0.5 * step_m
        prev_z = z
        if not np.isnan(hit).any():
            break
    hit = np.where(np.isnan(hit), bottom, hit)
    s = (hit - c[2]) / d[:, 2]
    pu, pv = g.enu_to_pixel(c[0] + s * d[:, 0], c[1] + s * d[:, 1])
    img = cv2.remap(texture, pu.reshape(camera.height, camera.width).astype(np.float32), pv.reshape(camera.height, camera.width).astype(np.float32), cv2.INTER_LINEAR)
    return img


def read_naip(path, crop=None) -> np.ndarray:
    import rasterio

    with rasterio.open(path) as src:
        rgb = src.read([1, 2, 3]).transpose(1, 2, 0)
    if crop is not None:
        r0, r1, c0, c1 = crop
        rgb = rgb[r0:r1, c0:c1]
    return np.ascontiguousarray(rgb)


class UprightOnlyMatcher:
    """Test double of a yaw-sensitive (learned) matcher: SIFT's matches, returned only when
    the tile is within 45 deg of upright relative to the UAV image, else none."""

    name = "upright-sift"

    def __init__(self):
        from aeromap_fg.frontend.matchers import make_matcher

        self.inner, self.calls = make_matcher("sift"), 0

    def match(self, uav_rgb, tile_rgb):
        from aeromap_fg.frontend.matchers import Matches

        self.calls += 1
        m = self.inner.match(uav_rgb, tile_rgb)
        if len(m) < 3:
            return m
        A, _ = cv2.estimateAffinePartial2D(m.kpts_uav, m.kpts_tile, method=cv2.RANSAC, ransacReprojThreshold=8.0)
        upright = A is not None and abs(math.atan2(A[1, 0], A[0, 0])) < math.pi / 4
        return m if upright else Matches.empty()
