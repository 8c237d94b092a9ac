"""Vertical datum: orthometric heights H (above the geoid) to WGS84 ellipsoidal h = H + N.

N, the geoid separation, is either one constant for the whole site (the paper's case, a
value stored in the site metadata) or sampled bilinearly from a geoid-undulation raster
(e.g. an EGM2008 or GEOID18 GeoTIFF, any CRS).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError

VERTICAL_INPUTS = ("ellipsoidal", "orthometric")


@dataclass(frozen=True)
class VerticalDatum:
    """How the DEM's heights relate to the WGS84 ellipsoid."""

    input: str = "ellipsoidal"
    geoid_separation_m: float | None = None
    geoid_raster: str | None = None

    def __post_init__(self) -> None:
        if self.input not in VERTICAL_INPUTS:
            raise InputError(f"vertical datum must be one of {', '.join(VERTICAL_INPUTS)}, got {self.input!r}")
        if self.input == "orthometric":
            if self.geoid_separation_m is None and self.geoid_raster is None:
                raise InputError(
                    "an orthometric DEM needs the geoid separation: give --geoid-separation N (m) or a geoid raster"
                )
            if self.geoid_separation_m is not None and self.geoid_raster is not None:
                raise InputError("give either a constant geoid separation or a geoid raster, not both")
            if self.geoid_separation_m is not None and not np.isfinite(self.geoid_separation_m):
                raise InputError(f"geoid separation must be finite, got {self.geoid_separation_m}")
        elif self.geoid_separation_m is not None or self.geoid_raster is not None:
            raise InputError("a geoid separation only applies to an orthometric DEM (--dem-vertical orthometric)")

    def separation(self, lat, lon) -> np.ndarray:
        """Geoid separation N (m) at WGS84 (lat, lon) in degrees; 0 for an ellipsoidal DEM."""
        shape = np.broadcast_shapes(np.shape(lat), np.shape(lon))
        if self.input == "ellipsoidal":
            return np.zeros(shape)
        if self.geoid_separation_m is not None:
            return np.full(shape, float(self.geoid_separation_m))
        return sample_geoid_raster(self.geoid_raster, lat, lon)

    def to_ellipsoidal(self, height, lat, lon) -> np.ndarray:
        """DEM heights (in this datum) at WGS84 (lat, lon) to ellipsoidal heights h = H + N."""
        return np.asarray(height, dtype=float) + self.separation(lat, lon)

    def to_dict(self) -> dict:
        d: dict = {"input": self.input}
        if self.geoid_separation_m is not None:
            d["geoid_separation_m"] = float(self.geoid_separation_m)
        if self.geoid_raster is not None:
            d["geoid_raster"] = str(self.geoid_raster)
        d["output"] = "ellipsoidal (WGS84)"
        return d

    @classmethod
    def from_dict(cls, d: dict | None) -> "VerticalDatum":
        if not d:
            return cls()
        sep = d.get("geoid_separation_m")
        return cls(
            input=str(d.get("input", "ellipsoidal")),
            geoid_separation_m=None if sep is None else float(sep),
            geoid_raster=d.get("geoid_raster"),
        )


def sample_geoid_raster(path: str | Path, lat, lon) -> np.ndarray:
    """Bilinear sample of a geoid-undulation GeoTIFF (metres, any CRS) at WGS84 (lat, lon)."""
    from aeromap_fg.geo.frame import WGS84_CRS, transformer
    from aeromap_fg.geo.raster import apply_affine, bilinear, open_raster

    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    with open_raster(path, "geoid raster") as src:
        grid = src.read(1, masked=True).astype(float).filled(np.nan)
        x, y = transformer(WGS84_CRS, src.crs).transform(lon, lat)
        col, row = apply_affine(~src.transform, x, y)
    # rasterio's inverse transform gives corner-based pixel coordinates; centres sit at +0.5.
    values = bilinear(grid, np.asarray(col) - 0.5, np.asarray(row) - 0.5)
    if np.any(~np.isfinite(values)):
        raise InputError(f"geoid raster {path} does not cover every point of the site (or has nodata there)")
    return values
