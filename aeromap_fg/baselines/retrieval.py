"""Retrieval-style baseline: the best-matching 150 m map tile on a 10 m grid gives the position.

The UAV frame is rectified north-up with the prior heading and scaled to the map with the
prior height above the DEM (a nadir approximation), reduced to a small normalised image
and compared by normalised cross-correlation with every candidate tile centred on a
``stride_m`` grid within ``search_radius_m`` of the prior.  The winning tile's centre is a
position-only measurement: orientation and height are copied from the prior with a large
covariance, so an estimator effectively fuses only E and N.

Not a pose solver (``frontend.solvers``): it takes no matches and replaces the whole
``Localizer.localize`` (same call), a coarse fix of its own (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aeromap_fg.lie import make_T
from aeromap_fg.types import PoseMeasurement


@dataclass(frozen=True)
class RetrievalConfig:
    tile_m: float = 150.0
    stride_m: float = 10.0
    search_radius_m: float = 60.0  # 3 sigma of the default 20 m prior
    descriptor_px: int = 32
    min_score: float = 0.2
    #: one-sigma of the position measurement beyond the grid quantisation
    sigma_position_m: float = 10.0
    sigma_height_m: float = 30.0
    sigma_rotation_rad: float = 1.0


def _normalise(gray: np.ndarray) -> np.ndarray:
    gray = gray.astype(np.float32)
    return (gray - gray.mean()) / (gray.std() + 1e-6)


def _gray(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image[..., :3], cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image


class RetrievalLocalizer:
    """Tile retrieval by NCC over a stride grid around the prior (position-only measurements)."""

    def __init__(self, site, camera, config: RetrievalConfig = RetrievalConfig()):
        self.site = site
        self.camera = camera
        self.config = config

    def compared_side_m(self, image_shape: tuple[int, ...], agl_m: float) -> float:
        """Ground side compared: the tile, or the frame's inscribed footprint when flying lower."""
        metres_per_px = agl_m / float(self.camera.K[0, 0])
        return min(self.config.tile_m, 0.98 * min(image_shape[:2]) * metres_per_px)

    def _uav_descriptor(self, image: np.ndarray, T_world_camera: np.ndarray, agl_m: float, side_m: float) -> np.ndarray:
        cfg = self.config
        metres_per_px = agl_m / float(self.camera.K[0, 0])
        side_px = side_m / metres_per_px
        # image "up" points along the camera's -y axis projected on the ground
        up_world = -T_world_camera[:3, 1]
        heading = float(np.arctan2(up_world[0], up_world[1]))
        centre = (float(self.camera.K[0, 2]), float(self.camera.K[1, 2]))
        # rotate so that north is up: the image is rotated clockwise by its heading
        rot = cv2.getRotationMatrix2D(centre, -np.degrees(heading), cfg.descriptor_px / side_px)
        rot[:, 2] += np.array([cfg.descriptor_px / 2.0, cfg.descriptor_px / 2.0]) - np.array(centre)
        shrink = side_px / cfg.descriptor_px
        gray = cv2.GaussianBlur(_gray(image), (0, 0), 0.5 * shrink) if shrink > 1.5 else _gray(image)  # anti-alias
        desc = cv2.warpAffine(gray, rot, (cfg.descriptor_px, cfg.descriptor_px), flags=cv2.INTER_LINEAR).astype(np.float32)
        mask = self._disk()
        desc[mask == 0] = desc[mask > 0].mean()
        return _normalise(desc)

    def _disk(self) -> np.ndarray:
        """Compare only the disk inscribed in the frame: rotation leaves the corners empty."""
        n = self.config.descriptor_px
        yy, xx = np.mgrid[:n, :n] + 0.5 - n / 2.0
        return (np.hypot(xx, yy) <= n / 2.0).astype(np.float32)

    def localize(self, image: np.ndarray, t_capture: float, gimbal_rpy_deg, prior_T_world_body: np.ndarray) -> PoseMeasurement:
        cfg = self.config
        T_world_camera = prior_T_world_body @ self.camera.T_body_camera(gimbal_rpy_deg)
        E0, N0, U0 = prior_T_world_body[:3, 3]
        ground = self.site.lift(np.array([E0]), np.array([N0]))[0, 2]
        if not np.isfinite(ground):
            return PoseMeasurement(t_capture, prior_T_world_body, np.eye(6), None, "prior_outside_dem")
        agl = float(T_world_camera[2, 3] - ground)
        if agl <= 1.0:
            return PoseMeasurement(t_capture, prior_T_world_body, np.eye(6), None, "prior_below_ground")
        side_m = self.compared_side_m(image.shape, agl)
        desc = self._uav_descriptor(image, T_world_camera, agl, side_m)
        # the map region around the prior, at the descriptor's metres per pixel, north-up
        m_per_px = side_m / cfg.descriptor_px
        region_m = 2 * cfg.search_radius_m + side_m
        region_px = int(round(region_m / m_per_px))
        region = self.site.tile((E0, N0), region_m, region_px)
        scores = cv2.matchTemplate(_normalise(_gray(region.image)), desc, cv2.TM_CCOEFF_NORMED, mask=self._disk())
        scores = np.nan_to_num(scores, nan=-1.0, posinf=-1.0, neginf=-1.0)
        # candidate centres on the stride grid (offsets in metres from the prior)
        offsets = np.arange(-cfg.search_radius_m, cfg.search_radius_m + 1e-6, cfg.stride_m)
        best = (-np.inf, 0.0, 0.0)
        for dx in offsets:
            for dy in offsets:
                col = int(round((dx + cfg.search_radius_m) / m_per_px))
                row = int(round((cfg.search_radius_m - dy) / m_per_px))
                if 0 <= row < scores.shape[0] and 0 <= col < scores.shape[1] and scores[row, col] > best[0]:
                    best = (float(scores[row, col]), dx, dy)
        score, dx, dy = best
        extras = {"retrieval_score": score, "retrieval_side_m": side_m}
        if score < cfg.min_score:
            return PoseMeasurement(t_capture, prior_T_world_body, np.eye(6), None, "low_retrieval_score", extras)
        T = make_T(prior_T_world_body[:3, :3], [E0 + dx, N0 + dy, U0])
        sigma_xy2 = cfg.sigma_position_m**2 + cfg.stride_m**2 / 12.0
        cov_world = np.diag([sigma_xy2, sigma_xy2, cfg.sigma_height_m**2])
        R = prior_T_world_body[:3, :3]
        cov = np.zeros((6, 6))
        cov[:3, :3] = np.eye(3) * cfg.sigma_rotation_rad**2
        cov[3:, 3:] = R.T @ cov_world @ R  # the tangent translation is expressed in the body frame
        return PoseMeasurement(t_capture, T, cov, None, "ok", extras)
