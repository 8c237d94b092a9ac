"""Semantic conditioning and DEM lifting of map matches (the paper's l(m) = [E, N, h_DEM]).

A bare-earth DEM is wrong on roofs: a match on a building lifts to the ground below it,
metres away from the true 3D point.  So matches whose map pixel falls in the OSM building
mask are dropped first (optionally with the mask grown by ``dilate_px`` pixels, since
roof edges and facades leak into neighbouring pixels, and swept along the lean of an
off-nadir orthophoto, whose roofs are displaced off their footprints away from the
sensor), then the rest are lifted on the DEM and those on nodata are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class LiftResult:
    """World points of the kept matches and which input matches they came from."""

    points_world: np.ndarray  # (M, 3) site E, N, U (ellipsoidal)
    keep: np.ndarray  # (N,) bool over the input matches
    n_in: int
    n_building: int  # dropped by the building mask
    n_nodata: int  # dropped on DEM nodata / outside the map
    n_vegetation: int = 0  # dropped by the vegetation mask (and not by the building mask)


def lean_px(satellite_view: dict | None, height_m: float, gsd_m: float) -> tuple[float, float]:
    """Map-pixel shift (columns, rows) of a roof ``height_m`` above the ground in an orthophoto
    seen from ``satellite_view``: h tan(off-nadir), away from the sensor; (0, 0) for a true one."""
    if not satellite_view or height_m <= 0:
        return 0.0, 0.0
    lean_m = height_m * math.tan(math.radians(satellite_view["off_nadir_deg"]))
    az = math.radians(satellite_view["azimuth_deg"])
    # away from the sensor: east -sin(az), north -cos(az); rows grow southwards
    return -lean_m * math.sin(az) / gsd_m, lean_m * math.cos(az) / gsd_m


def sweep(mask: np.ndarray, shift_px: tuple[float, float]) -> np.ndarray:
    """Union of ``mask`` shifted by every fraction of ``shift_px`` (columns, rows), 0 to 1, one-pixel steps."""
    dc, dr = shift_px
    n = int(math.ceil(max(abs(dc), abs(dr))))
    out = mask.copy()
    h, w = mask.shape
    for k in range(1, n + 1):
        c, r = int(round(dc * k / n)), int(round(dr * k / n))
        if abs(c) >= w or abs(r) >= h:
            break
        out[max(r, 0):h + min(r, 0), max(c, 0):w + min(c, 0)] |= mask[max(-r, 0):h - max(r, 0), max(-c, 0):w - max(c, 0)]
    return out


class BuildingMask:
    """The site's building mask, optionally swept along the map's building lean and dilated,
    queried at map pixels (nearest pixel).

    ``lean_px``: where a roof of the tallest height of interest appears in the map relative
    to its footprint (see :func:`lean_px`); the footprints are swept along it, so a roof
    that leans off its footprint in an off-nadir orthophoto stays masked.
    """

    def __init__(self, buildings: np.ndarray, dilate_px: int = 0, lean_px: tuple[float, float] = (0.0, 0.0)):
        mask = np.asarray(buildings, bool)
        if any(lean_px):
            mask = sweep(mask, lean_px)
        if dilate_px > 0:
            k = 2 * int(dilate_px) + 1
            mask = cv2.dilate(mask.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))).astype(bool)
        self.mask = mask

    def __call__(self, map_uv: np.ndarray) -> np.ndarray:
        uv = np.asarray(map_uv, np.float64).reshape(-1, 2)
        j = np.floor(uv[:, 0] + 0.5)
        i = np.floor(uv[:, 1] + 0.5)
        h, w = self.mask.shape
        inside = (j >= 0) & (j < w) & (i >= 0) & (i < h)
        jj = np.where(inside, j, 0).astype(np.int64)
        ii = np.where(inside, i, 0).astype(np.int64)
        return inside & self.mask[ii, jj]


def lift_matches(site, map_uv: np.ndarray, building_mask: BuildingMask | None, vegetation_mask: BuildingMask | None = None) -> LiftResult:
    """Drop matches in buildings and vegetation (when masks are given), lift the rest on the
    DEM, drop NaN.  Tree crowns are to a bare-earth DEM what roofs are: points metres above it.

    ``map_uv`` are full-map pixels (N, 2) of the tile side of the matches.
    """
    uv = np.asarray(map_uv, np.float64).reshape(-1, 2)
    n = len(uv)
    in_building = building_mask(uv) if building_mask is not None else np.zeros(n, bool)
    in_vegetation = (vegetation_mask(uv) & ~in_building) if vegetation_mask is not None else np.zeros(n, bool)
    points = site.lift_pixels(uv[:, 0], uv[:, 1]).reshape(-1, 3)
    finite = np.all(np.isfinite(points), axis=1)
    keep = ~in_building & ~in_vegetation & finite
    return LiftResult(
        points_world=points[keep],
        keep=keep,
        n_in=n,
        n_building=int(in_building.sum()),
        n_nodata=int((~in_building & ~in_vegetation & ~finite).sum()),
        n_vegetation=int(in_vegetation.sum()),
    )
