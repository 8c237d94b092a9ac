"""Geometric verification of matches with OpenCV's USAC (MAGSAC++), and the pseudo success test.

The paper's *pseudo success rate* of registration: a pair counts as registered when a
MAGSAC homography from the UAV image to the map is found and maps the UAV image centre to
within ``success_m`` metres of its true ground position.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Minimum correspondences per model (homography 4, fundamental 8).
_MIN_POINTS = {"homography": 4, "fundamental": 8}


@dataclass(frozen=True)
class Verification:
    """A verified geometric model between the two images and its inlier mask."""

    model: str  # "homography" or "fundamental"
    matrix: np.ndarray | None  # 3x3, maps UAV pixels to tile pixels (homography); None on failure
    inliers: np.ndarray  # (N,) bool

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())

    @property
    def ok(self) -> bool:
        return self.matrix is not None and self.n_inliers >= _MIN_POINTS[self.model]


def verify(
    kpts_uav: np.ndarray,
    kpts_tile: np.ndarray,
    model: str = "homography",
    threshold_px: float = 4.0,
    confidence: float = 0.999,
    max_iters: int = 2000,
) -> Verification:
    """Fit ``model`` with ``cv2.USAC_MAGSAC``; returns the matrix and the inlier mask."""
    if model not in _MIN_POINTS:
        raise ValueError(f"unknown verification model {model!r} (homography or fundamental)")
    n = len(kpts_uav)
    none = Verification(model, None, np.zeros(n, bool))
    if n < _MIN_POINTS[model]:
        return none
    p0 = np.asarray(kpts_uav, np.float64).reshape(-1, 1, 2)
    p1 = np.asarray(kpts_tile, np.float64).reshape(-1, 1, 2)
    try:
        if model == "homography":
            matrix, mask = cv2.findHomography(p0, p1, cv2.USAC_MAGSAC, threshold_px, maxIters=max_iters, confidence=confidence)
        else:
            matrix, mask = cv2.findFundamentalMat(p0, p1, cv2.USAC_MAGSAC, threshold_px, confidence, max_iters)
    except cv2.error:
        return none
    if matrix is None or mask is None or matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
        return none
    return Verification(model, matrix, mask.reshape(-1).astype(bool))


def project_points(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 3x3 homography to (N, 2) points (NaN where they go to infinity)."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    ph = np.hstack([points, np.ones((len(points), 1))]) @ np.asarray(H, np.float64).T
    w = ph[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = ph[:, :2] / w
    out[np.abs(w[:, 0]) < 1e-12] = np.nan
    return out


def image_center(width: int, height: int) -> np.ndarray:
    """The principal-point-free image centre in pixel coordinates ((W-1)/2, (H-1)/2)."""
    return np.array([(width - 1) / 2.0, (height - 1) / 2.0])


def centre_error_m(H_uav_to_map_px: np.ndarray, uav_size_wh: tuple[int, int], true_centre_map_px: np.ndarray, gsd_m: float) -> float:
    """Ground distance (m) between the homography-mapped UAV centre and its true map pixel."""
    c = project_points(H_uav_to_map_px, image_center(*uav_size_wh)[None])[0]
    if not np.all(np.isfinite(c)):
        return float("inf")
    return float(np.linalg.norm(c - np.asarray(true_centre_map_px, np.float64)) * gsd_m)


def pseudo_success(
    kpts_uav: np.ndarray,
    kpts_tile: np.ndarray,
    tile_to_map: np.ndarray,
    uav_size_wh: tuple[int, int],
    true_centre_map_px: np.ndarray,
    gsd_m: float,
    success_m: float = 20.0,
    threshold_px: float = 4.0,
) -> tuple[bool, float, int]:
    """(registered, centre error m, inliers) of matches from UAV pixels to tile pixels.

    The homography is fitted in tile pixels (so ``threshold_px`` is in the tile's
    resolution) and composed with ``tile_to_map`` (3x3) to reach the map plane.
    """
    v = verify(kpts_uav, kpts_tile, "homography", threshold_px)
    if not v.ok:
        return False, float("inf"), v.n_inliers
    err = centre_error_m(np.asarray(tile_to_map, np.float64) @ v.matrix, uav_size_wh, true_centre_map_px, gsd_m)
    return bool(err <= success_m), err, v.n_inliers
