"""Geodesy: the site's local ENU frame on WGS84, ECEF, CRS conversions and the vertical datum."""

from aeromap_fg.geo.frame import WGS84_CRS, SiteFrame, as_crs, transformer
from aeromap_fg.geo.raster import bilinear, open_raster
from aeromap_fg.geo.vertical import VerticalDatum, sample_geoid_raster
from aeromap_fg.geo.wgs84 import (
    ecef_to_enu,
    ecef_to_geodetic,
    enu_to_ecef,
    enu_to_geodetic,
    geodetic_to_ecef,
    geodetic_to_enu,
)

__all__ = [
    "SiteFrame",
    "VerticalDatum",
    "WGS84_CRS",
    "as_crs",
    "bilinear",
    "ecef_to_enu",
    "ecef_to_geodetic",
    "enu_to_ecef",
    "enu_to_geodetic",
    "geodetic_to_ecef",
    "geodetic_to_enu",
    "open_raster",
    "sample_geoid_raster",
    "transformer",
]
