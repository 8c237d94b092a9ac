"""Semantic conditioning and DEM lifting of map matches (the paper's l(m) = [E, N, h_DEM]).

A bare-earth DEM is wrong on roofs: a match on a building lifts to the ground below it,
metres away from the true 3D point.  So matches whose map pixel falls in the OSM building
mask are dropped first (optionally with the mask grown by ``dilate_px`` pixels, since
roof edges and facades leak into neighbouring pixels, and swept along the lean of an
off-nadir orthophoto, whose roofs are displaced off their footprints away from the
sensor), then the rest are lifted on the DEM and those on nodata are dropped.

Where the site has a surface model (``dsm.tif``), :class:`SurfaceLift` can lift the
building matches, the vegetation matches, or both onto it instead of dropping them (options;
the drop rule stays the default).  In an off-nadir orthophoto a map pixel shows the first
surface met by the satellite's line of sight through the pixel's bare-earth point, so the
match is lifted to where that line meets the DSM, not to the DSM straight above the pixel.
A tree crown leans in the map as a roof does, and a first-return DSM holds its top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from aeromap_fg.errors import InputError


@dataclass(frozen=True)
class LiftResult:
    """World points of the kept matches and which input matches they came from."""

    points_world: np.ndarray  # (M, 3) site E, N, U (ellipsoidal)
    keep: np.ndarray  # (N,) bool over the input matches
    n_in: int
    n_building: int  # dropped by the building mask
    n_nodata: int  # dropped on DEM nodata / outside the map
    n_vegetation: int = 0  # dropped by the vegetation mask (and not by the building mask)
    n_surface: int = 0  # building and vegetation matches lifted on the surface model instead of dropped


#: the mask layers whose matches a surface model can lift (``lift_matches(surface_layers=...)``)
SURFACE_LAYERS = ("buildings", "vegetation")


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


class SurfaceLift:
    """Lift map pixels onto a surface model along the orthophoto's line of sight.

    The map pixel's ground point G = (E, N, h_DEM) lies on the sensor's line of sight
    (rays parallel: the sensor is far away); the pixel shows the first surface that line
    meets coming from the sensor.  Scanning the horizontal distance r toward the sensor
    from far to near in ``step_m`` steps, the first r where the DSM stands at or above the
    line is the hit; a hit through a flat top is placed where the line crosses the top, a
    hit through a facade at the scan step.  The view is the site's ``satellite_view``; a
    true orthophoto (none) looks straight down: the DSM above the pixel.  The same geometry as the simulator's
    orthophoto (:mod:`aeromap_fg.sim.orthophoto`), run on the site's DEM and DSM.
    """

    def __init__(self, site, step_m: float | None = None):
        if site.dsm is None:
            raise InputError(f"site {site.name} has no surface model (dsm.tif): lifting on it needs one")
        self.site = site
        self.view = satellite_view = site.satellite_view
        self.step_m = float(step_m) if step_m is not None else 0.5 * site.grid.gsd_m
        if satellite_view:
            t = math.radians(satellite_view["off_nadir_deg"])
            az = math.radians(satellite_view["azimuth_deg"])
            self.tan_t = math.tan(t)
            self.to_sensor = (math.sin(az), math.cos(az))  # horizontal unit (E, N)
            above = site.dsm - site.dem
            top = float(np.nanmax(above)) if np.isfinite(above).any() else 0.0
            # hits lie within the tallest object's lean, plus a margin for ground rising toward the sensor
            self.r_max = (max(top, 0.0) + 5.0) * self.tan_t

    def _dsm(self, e: np.ndarray, n: np.ndarray) -> np.ndarray:
        from aeromap_fg.geo.raster import bilinear

        u, v = self.site.grid.enu_to_pixel(e, n)
        return bilinear(self.site.dsm, u, v).reshape(np.shape(e))

    def __call__(self, map_uv: np.ndarray) -> np.ndarray:
        """(N, 3) site E, N, U of the surface each map pixel shows; NaN where the DSM has no data."""
        uv = np.asarray(map_uv, np.float64).reshape(-1, 2)
        e, n = self.site.grid.pixel_to_enu(uv[:, 0], uv[:, 1])
        e, n = np.asarray(e, float), np.asarray(n, float)
        if not self.view or self.tan_t == 0.0:
            return np.stack([e, n, self._dsm(e, n)], axis=-1)
        z0 = self.site.height(e, n)
        z0 = np.where(np.isfinite(z0), z0, self._dsm(e, n))  # DEM nodata: the pixel's own surface
        cot = 1.0 / self.tan_t
        hit_r = np.full(len(uv), -1.0)
        k_max = int(math.ceil(self.r_max / self.step_m))
        for k in range(k_max, -1, -1):
            r = k * self.step_m
            h = self._dsm(e + r * self.to_sensor[0], n + r * self.to_sensor[1])
            line = z0 + r * cot
            new = (hit_r < 0) & (h >= line)
            if new.any():
                # entered through the top when the line was still above it one step farther out
                top = (h < line + self.step_m * cot) if k < k_max else np.ones(len(uv), bool)
                hit_r[new] = np.where(top, (h - z0) * self.tan_t, r)[new]
        lost = hit_r < 0  # no hit even at r = 0: DSM nodata (or below the DEM) at the pixel
        hit_r = np.where(lost, 0.0, hit_r)
        z = np.where(lost, self._dsm(e, n), z0 + hit_r * cot)
        return np.stack([e + hit_r * self.to_sensor[0], n + hit_r * self.to_sensor[1], z], axis=-1)


def lift_matches(site, map_uv: np.ndarray, building_mask: BuildingMask | None, vegetation_mask: BuildingMask | None = None,
                 surface: SurfaceLift | None = None, surface_layers: tuple[str, ...] = ("buildings",)) -> LiftResult:
    """Drop matches in buildings and vegetation (when masks are given), lift the rest on the
    DEM, drop NaN.  Tree crowns are to a bare-earth DEM what roofs are: points metres above it.

    ``surface``: lift the matches of the mask layers named in ``surface_layers`` (of
    :data:`SURFACE_LAYERS`) on the surface model instead of dropping them; a match in both
    masks counts as a building match.  ``map_uv`` are full-map pixels (N, 2) of the tile side
    of the matches.
    """
    unknown = set(surface_layers) - set(SURFACE_LAYERS)
    if unknown:
        raise ValueError(f"surface_layers: unknown layer(s) {sorted(unknown)}; known: {', '.join(SURFACE_LAYERS)}")
    uv = np.asarray(map_uv, np.float64).reshape(-1, 2)
    n = len(uv)
    in_building = building_mask(uv) if building_mask is not None else np.zeros(n, bool)
    in_vegetation = (vegetation_mask(uv) & ~in_building) if vegetation_mask is not None else np.zeros(n, bool)
    points = site.lift_pixels(uv[:, 0], uv[:, 1]).reshape(-1, 3)
    on_surface = np.zeros(n, bool)
    if surface is not None:
        for layer, inside in (("buildings", in_building), ("vegetation", in_vegetation)):
            if layer in surface_layers:
                on_surface |= inside
        if on_surface.any():
            points[on_surface] = surface(uv[on_surface])
    finite = np.all(np.isfinite(points), axis=1)
    dropped = (in_building | in_vegetation) & ~on_surface
    keep = ~dropped & finite
    return LiftResult(
        points_world=points[keep],
        keep=keep,
        n_in=n,
        n_building=int((in_building & ~on_surface).sum()),
        n_nodata=int((~dropped & ~finite).sum()),
        n_vegetation=int((in_vegetation & ~on_surface).sum()),
        n_surface=int((on_surface & finite).sum()),
    )
