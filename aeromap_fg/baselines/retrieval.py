"""Retrieval-style baseline: the best-matching 150 m map tile on a 10 m grid gives the position.

The UAV frame is rectified north-up with the prior heading and scaled to the map with the
prior height above the DEM (a nadir approximation), reduced to a small normalised image
and compared by normalised cross-correlation with every candidate tile centred on a
``stride_m`` grid within ``search_radius_m`` of the prior.  The winning tile's centre is a
position-only measurement: orientation and height are copied from the prior with a large
covariance, so an estimator effectively fuses only E and N.

Not a pose solver (``frontend.solvers``): it takes no matches and replaces the whole
``Localizer.localize`` (same call), a coarse fix of its own (docs/architecture.md).

``WideRetrieval`` is the same descriptor searched over a wide region (up to kilometres) for
the online loop's lost mode (``aeromap_fg.pipeline.online``): the map is resampled once
per scale level for the whole site, the region is a slice of it, one ``cv2.matchTemplate``
scores every position, and the best peaks are refined at twice the resolution.  It returns
ranked candidate positions, never a measurement: DEM-PnP decides.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import cv2
import numpy as np

from aeromap_fg.lie import make_T
from aeromap_fg.types import PoseMeasurement

if TYPE_CHECKING:
    from aeromap_fg.flight import Camera
    from aeromap_fg.site import Site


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


def disk(n: int) -> np.ndarray:
    """Compare only the disk inscribed in the frame: rotation leaves the corners empty."""
    yy, xx = np.mgrid[:n, :n] + 0.5 - n / 2.0
    return (np.hypot(xx, yy) <= n / 2.0).astype(np.float32)


def turned_about_up(T: np.ndarray, yaw_rad: float) -> np.ndarray:
    """``T`` turned by ``yaw_rad`` about the world's up axis (its position unchanged)."""
    if yaw_rad == 0.0:
        return T
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    out = np.array(T, dtype=float)
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ out[:3, :3]
    return out


def uav_descriptor(image: np.ndarray, camera, T_world_camera: np.ndarray, agl_m: float, side_m: float, n_px: int) -> np.ndarray:
    """The frame's central ``side_m`` of ground as an ``n_px`` square, north up (prior heading,
    nadir scale from ``agl_m``), normalised; outside the inscribed disk the disk's mean."""
    metres_per_px = agl_m / float(camera.K[0, 0])
    side_px = side_m / metres_per_px
    # image "up" points along the camera's -y axis projected on the ground
    up_world = -T_world_camera[:3, 1]
    heading = float(np.arctan2(up_world[0], up_world[1]))
    centre = (float(camera.K[0, 2]), float(camera.K[1, 2]))
    # rotate so that north is up: the image is rotated clockwise by its heading
    rot = cv2.getRotationMatrix2D(centre, -np.degrees(heading), n_px / side_px)
    rot[:, 2] += np.array([n_px / 2.0, n_px / 2.0]) - np.array(centre)
    shrink = side_px / n_px
    gray = cv2.GaussianBlur(_gray(image), (0, 0), 0.5 * shrink) if shrink > 1.5 else _gray(image)  # anti-alias
    desc = cv2.warpAffine(gray, rot, (n_px, n_px), flags=cv2.INTER_LINEAR).astype(np.float32)
    mask = disk(n_px)
    desc[mask == 0] = desc[mask > 0].mean()
    return _normalise(desc)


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
        return uav_descriptor(image, self.camera, T_world_camera, agl_m, side_m, self.config.descriptor_px)

    def _disk(self) -> np.ndarray:
        return disk(self.config.descriptor_px)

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


@dataclass(frozen=True)
class WideRetrievalConfig:
    """Settings of the wide-region search (``WideRetrieval``)."""

    #: side of the coarse descriptor in pixels: the compared ground is this many map pixels across
    descriptor_px: int = 32
    #: the compared ground side is at most this (as ``RetrievalConfig.tile_m``)
    max_side_m: float = 150.0
    #: peaks kept apart by at least this fraction of the compared side (non-maximum suppression)
    peak_separation: float = 0.5
    #: coarse peaks refined at twice the resolution, per candidate returned
    refine_factor: int = 3


@dataclass(frozen=True)
class Candidate:
    """A ranked position of the frame's centre: ``grid_m`` is the spacing it was found on."""

    e: float
    n: float
    score: float
    grid_m: float
    #: the hypothesis it was found at: height above the DEM (nadir scale) and heading offset (rad)
    agl_m: float | None = None
    yaw_offset_rad: float = 0.0


class WideRetrieval:
    """Coarse-to-fine NCC of a small north-up frame over a wide region of the map.

    The whole site is resampled once per half-octave scale level (``_level_map``), so a
    region of any size is an array slice and one ``cv2.matchTemplate`` scores every
    position on the level's pixel grid; the best ``refine_factor * k`` separated peaks are
    scored again at half the pixel spacing in a small window, and the best ``k`` returned.

    Limits: without a mask, the region's off-map pixels are zeros, so peaks near the map's
    edge are possible (DEM-PnP then decides); and a candidate is the frame centre's ground
    point, where the caller puts the body: exact for a nadir camera, off by
    ``agl x tan(tilt)`` otherwise.
    """

    def __init__(self, site: "Site", camera: "Camera", config: WideRetrievalConfig = WideRetrievalConfig()) -> None:
        self.site = site
        self.camera = camera
        self.config = config
        self._maps: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # level -> (gray map, [E, N, 1] = A @ [u, v, 1])

    def compared_side_m(self, image_shape: tuple[int, ...], agl_m: float) -> float:
        """Side in metres of the ground compared: the frame's central square at the nadir
        scale of ``agl_m`` (inside the image), at most ``max_side_m``."""
        metres_per_px = agl_m / float(self.camera.K[0, 0])
        return min(self.config.max_side_m, 0.98 * min(image_shape[:2]) * metres_per_px)

    def _level_map(self, level: int) -> tuple[np.ndarray, np.ndarray, float]:
        """The whole site's map, gray, at ``gsd * 2**(level / 2)`` m per pixel (cached)."""
        grid = self.site.grid
        m_per_px = grid.gsd_m * 2.0 ** (level / 2.0)
        if level not in self._maps:
            e0, n0, e1, n1 = grid.bounds_enu
            side = max(e1 - e0, n1 - n0)
            out_px = int(np.ceil(side / m_per_px))
            tile = self.site.tile((0.5 * (e0 + e1), 0.5 * (n0 + n1)), out_px * m_per_px, out_px)
            from aeromap_fg.site.tile import tile_to_ground_matrix

            A = tile_to_ground_matrix(tile.center_en, tile.size_m, out_px)
            self._maps[level] = (_gray(tile.image).astype(np.float32), A)
        image, A = self._maps[level]
        return image, A, m_per_px

    def _scores(self, level: int, desc: np.ndarray, e: float, n: float, half_m: float):
        """NCC of ``desc`` centred at every level pixel within ``half_m`` (a square) of (e, n):
        (scores, E, N of each score's centre) or None when the window misses the map."""
        image, A, m_per_px = self._level_map(level)
        size = desc.shape[0]
        Ainv = np.linalg.inv(A)
        u, v = (Ainv @ np.array([e, n, 1.0]))[:2]
        reach = half_m / m_per_px + (size - 1) / 2.0
        c0, c1 = max(int(np.floor(u - reach)), 0), min(int(np.ceil(u + reach)) + 1, image.shape[1])
        r0, r1 = max(int(np.floor(v - reach)), 0), min(int(np.ceil(v + reach)) + 1, image.shape[0])
        if c1 - c0 < size or r1 - r0 < size:
            return None
        scores = cv2.matchTemplate(image[r0:r1, c0:c1], desc, cv2.TM_CCOEFF_NORMED, mask=disk(size))
        scores = np.nan_to_num(scores, nan=-1.0, posinf=-1.0, neginf=-1.0)
        cols = c0 + np.arange(scores.shape[1]) + (size - 1) / 2.0
        rows = r0 + np.arange(scores.shape[0]) + (size - 1) / 2.0
        E = A[0, 0] * cols + A[0, 2]  # north-up: E depends on the column only, N on the row
        N = A[1, 1] * rows + A[1, 2]
        return scores, E, N

    def candidates(self, image: np.ndarray, T_world_camera: np.ndarray, agl_m: float, centre_en, radius_m: float,
                   k: int) -> list[Candidate]:
        """The ``k`` best separated positions of the frame's centre within ``radius_m`` of
        ``centre_en`` (heading and nadir scale from the prior pose), best first."""
        return self.candidates_over(image, T_world_camera, [(agl_m, 0.0)], centre_en, radius_m, k)

    def candidates_over(self, image: np.ndarray, T_world_camera: np.ndarray, hypotheses: Sequence[tuple[float, float]],
                        centre_en, radius_m: float, k: int) -> list[Candidate]:
        """As ``candidates``, with the frame compared at every (height, heading) hypothesis of
        ``hypotheses``: a height above the DEM (the nadir scale) and a heading offset (radians,
        about the up axis) of the prior camera.  The peaks of all hypotheses compete on their
        NCC score; a peak within the separation (a square, as on one grid) of a better one is
        dropped; each candidate carries the hypothesis it was found at.  With one hypothesis
        the result is ``candidates``'s."""
        cfg = self.config
        e0, n0 = (float(x) for x in centre_en)
        T_wc = np.asarray(T_world_camera, float)
        n_keep = max(1, cfg.refine_factor) * k
        pooled = []  # (score, e, n, level, side_m, agl, yaw offset)
        for agl_m, yaw in hypotheses:
            side_m = self.compared_side_m(image.shape, agl_m)
            gsd = self.site.grid.gsd_m
            # the coarsest half-octave level with at least descriptor_px pixels across the compared side
            level = max(0, int(np.floor(2.0 * np.log2(side_m / cfg.descriptor_px / gsd))))
            m_per_px = gsd * 2.0 ** (level / 2.0)
            size = int(round(side_m / m_per_px))
            T = turned_about_up(T_wc, yaw)
            coarse = self._scores(level, uav_descriptor(image, self.camera, T, agl_m, side_m, size), e0, n0, radius_m)
            if coarse is None:
                continue
            scores, E, N = coarse
            scores = np.where(np.hypot(E[None, :] - e0, N[:, None] - n0) <= radius_m, scores, -1.0)
            sep = max(1, int(round(cfg.peak_separation * side_m / m_per_px)))
            for _ in range(n_keep):
                i, j = np.unravel_index(int(np.argmax(scores)), scores.shape)
                if scores[i, j] <= -1.0:
                    break
                pooled.append((float(scores[i, j]), float(E[j]), float(N[i]), level, side_m, sep * m_per_px,
                               float(agl_m), float(yaw)))
                scores[max(0, i - sep):i + sep + 1, max(0, j - sep):j + sep + 1] = -1.0
        # all hypotheses' peaks, best first; within one hypothesis the grid already kept them apart
        pooled.sort(key=lambda p: -p[0])
        peaks = []
        for p in pooled:
            if len(peaks) == n_keep:
                break
            if all(max(abs(p[1] - q[1]), abs(p[2] - q[2])) > max(p[5], q[5]) for q in peaks):
                peaks.append(p)
        out, fine_desc = [], {}
        for score, e, n, level, side_m, _, agl_m, yaw in peaks:
            m_per_px = self.site.grid.gsd_m * 2.0 ** (level / 2.0)
            if level >= 2:  # refine each peak one octave finer, within two coarse pixels
                if (agl_m, yaw) not in fine_desc:
                    fine_desc[agl_m, yaw] = uav_descriptor(image, self.camera, turned_about_up(T_wc, yaw), agl_m, side_m,
                                                           int(round(side_m / (m_per_px / 2.0))))
                fine = self._scores(level - 2, fine_desc[agl_m, yaw], e, n, 2.0 * m_per_px)
                if fine is not None:
                    fs, fE, fN = fine
                    i, j = np.unravel_index(int(np.argmax(fs)), fs.shape)
                    e, n, score = float(fE[j]), float(fN[i]), float(fs[i, j])
                m_per_px /= 2.0
            out.append(Candidate(e, n, score, m_per_px, agl_m, yaw))
        out.sort(key=lambda c: -c.score)
        return out[:k]
