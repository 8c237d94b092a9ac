"""The site frame: a local ENU frame anchored at a WGS84 origin (the world frame of aeromap_fg).

Horizontal coordinates E, N are those of the site's map grid, the PROJ orthographic
projection on WGS84 centred at the origin (``+proj=ortho``); on the ellipsoid they equal
the exact topocentric E, N, and GIS tools (QGIS, GDAL) read the grid natively. The third
coordinate U is the WGS84 ellipsoidal height. Exact topocentric ENU through ECEF (where U
is the height above the tangent plane) is offered next to it for users who need it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError

from aeromap_fg.errors import InputError
from aeromap_fg.geo import wgs84

WGS84_CRS = CRS.from_epsg(4326)


def as_crs(crs) -> CRS:
    """Any CRS description (pyproj CRS, rasterio CRS, EPSG code, WKT, PROJ string) to pyproj CRS."""
    if isinstance(crs, CRS):
        return crs
    try:
        if hasattr(crs, "to_wkt"):  # rasterio.crs.CRS
            return CRS.from_wkt(crs.to_wkt())
        return CRS.from_user_input(crs)
    except CRSError as exc:
        raise InputError(f"not a valid coordinate reference system: {crs!r} ({exc})") from exc


@lru_cache(maxsize=64)
def _transformer(src_wkt: str, dst_wkt: str) -> Transformer:
    return Transformer.from_crs(CRS.from_wkt(src_wkt), CRS.from_wkt(dst_wkt), always_xy=True)


def transformer(src, dst) -> Transformer:
    """Cached pyproj Transformer between two CRSs with (x=east/lon, y=north/lat) axis order."""
    return _transformer(as_crs(src).to_wkt(), as_crs(dst).to_wkt())


def reproject_geometry(geom, src, dst, *, decimals: int | None = None):
    """A shapely geometry with its (x=east/lon, y=north/lat) coordinates taken from ``src`` to ``dst``.

    ``decimals`` rounds the output coordinates (for files that should not carry float noise).
    """
    import shapely  # only the vector paths need it; keeps the frame importable without it

    tr = transformer(src, dst)

    def fn(xy: np.ndarray) -> np.ndarray:
        x, y = tr.transform(xy[:, 0], xy[:, 1])
        out = np.column_stack([x, y])
        return out if decimals is None else np.round(out, decimals)

    return shapely.transform(geom, fn)


@dataclass(frozen=True)
class SiteFrame:
    """Local frame at WGS84 origin (deg, deg, ellipsoidal m); see the module docstring."""

    origin_lat: float
    origin_lon: float
    origin_h: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.origin_lat) and -90.0 < self.origin_lat < 90.0):
            raise InputError(f"site origin latitude must be in (-90, 90) degrees, got {self.origin_lat}")
        if not (np.isfinite(self.origin_lon) and -180.0 <= self.origin_lon <= 360.0):
            raise InputError(f"site origin longitude must be in [-180, 180] degrees, got {self.origin_lon}")
        if not np.isfinite(self.origin_h):
            raise InputError(f"site origin height must be finite, got {self.origin_h}")

    @property
    def proj_string(self) -> str:
        return (
            f"+proj=ortho +lat_0={self.origin_lat!r} +lon_0={self.origin_lon!r} "
            "+x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs +type=crs"
        )

    @property
    def crs(self) -> CRS:
        """The site's projected CRS (PROJ orthographic on WGS84 at the origin)."""
        return _site_crs(self.proj_string)

    # --- site frame (map grid E, N + ellipsoidal height) ---------------------------------
    def wgs84_to_enu(self, lat, lon, h=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """WGS84 (deg, deg, ellipsoidal m) to site (E, N, U); U is the ellipsoidal height."""
        lat = np.asarray(lat, dtype=float)
        lon = np.asarray(lon, dtype=float)
        e, n = transformer(WGS84_CRS, self.crs).transform(lon, lat)
        u = np.broadcast_to(np.asarray(h, dtype=float), np.shape(e)).copy()
        return np.asarray(e, dtype=float), np.asarray(n, dtype=float), u

    def enu_to_wgs84(self, e, n, u=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Site (E, N, U) to WGS84 (lat deg, lon deg, ellipsoidal h m)."""
        e = np.asarray(e, dtype=float)
        n = np.asarray(n, dtype=float)
        lon, lat = transformer(self.crs, WGS84_CRS).transform(e, n)
        lat = np.asarray(lat, dtype=float)
        if np.any(~np.isfinite(lat) & np.isfinite(e) & np.isfinite(n)):
            raise InputError("site coordinates beyond the orthographic horizon of the site origin")
        h = np.broadcast_to(np.asarray(u, dtype=float), np.shape(lat)).copy()
        return lat, np.asarray(lon, dtype=float), h

    def from_crs(self, crs, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal coordinates in any CRS (x=east/lon, y=north/lat) to site (E, N)."""
        e, n = transformer(crs, self.crs).transform(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.asarray(e, dtype=float), np.asarray(n, dtype=float)

    def to_crs(self, crs, e, n) -> tuple[np.ndarray, np.ndarray]:
        """Site (E, N) to horizontal coordinates in any CRS (x=east/lon, y=north/lat)."""
        x, y = transformer(self.crs, crs).transform(np.asarray(e, dtype=float), np.asarray(n, dtype=float))
        return np.asarray(x, dtype=float), np.asarray(y, dtype=float)

    # --- ECEF and exact topocentric ENU -------------------------------------------------
    def enu_to_ecef(self, e, n, u=0.0):
        """Site (E, N, U) to ECEF (m)."""
        return wgs84.geodetic_to_ecef(*self.enu_to_wgs84(e, n, u))

    def ecef_to_enu(self, x, y, z):
        """ECEF (m) to site (E, N, U)."""
        lat, lon, h = wgs84.ecef_to_geodetic(x, y, z)
        return self.wgs84_to_enu(lat, lon, h)

    def wgs84_to_topocentric(self, lat, lon, h=0.0):
        """WGS84 to exact topocentric ENU at (origin_lat, origin_lon, origin_h) via ECEF."""
        return wgs84.geodetic_to_enu(lat, lon, h, self.origin_lat, self.origin_lon, self.origin_h)

    def topocentric_to_wgs84(self, e, n, u=0.0):
        """Exact topocentric ENU at the origin to WGS84 (lat deg, lon deg, ellipsoidal h m)."""
        return wgs84.enu_to_geodetic(e, n, u, self.origin_lat, self.origin_lon, self.origin_h)

    def to_dict(self) -> dict:
        return {"lat": float(self.origin_lat), "lon": float(self.origin_lon), "h": float(self.origin_h)}

    @classmethod
    def from_dict(cls, d: dict) -> "SiteFrame":
        try:
            return cls(float(d["lat"]), float(d["lon"]), float(d.get("h", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"site origin must be a mapping with lat, lon[, h]: {d!r}") from exc


@lru_cache(maxsize=32)
def _site_crs(proj_string: str) -> CRS:
    return CRS.from_proj4(proj_string)
