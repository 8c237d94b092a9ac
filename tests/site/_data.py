"""Helpers that turn the shared real data into site-build inputs (written under tmp_path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_hillshade(dsm_path: Path, out_path: Path, azimuth_deg: float = 315.0, altitude_deg: float = 45.0) -> Path:
    """A hillshade of a DSM GeoTIFF, written as a 1-band uint8 GeoTIFF on the DSM's own grid."""
    import rasterio

    with rasterio.open(dsm_path) as src:
        z = src.read(1, masked=True).astype(float).filled(np.nan)
        profile = src.profile
        res = src.res
    gy, gx = np.gradient(z, res[1], res[0])
    gy = -gy  # rows run south
    slope = np.arctan(np.hypot(gx, gy))
    aspect = np.arctan2(-gx, -gy)
    az, alt = np.radians(azimuth_deg), np.radians(altitude_deg)
    shade = np.sin(alt) * np.cos(slope) + np.cos(alt) * np.sin(slope) * np.cos(az - aspect)
    img = np.clip(np.nan_to_num(shade * 255.0, nan=0.0), 0, 255).astype(np.uint8)
    profile.update(dtype="uint8", nodata=None, count=1)
    with rasterio.open(out_path, "w", **profile) as dst:
        dst.write(img, 1)
    return out_path


def write_flat_dem(out_path: Path, bounds_lonlat: tuple[float, float, float, float], height: float = 450.0,
                   step_deg: float = 0.002, crs: str = "EPSG:4326") -> Path:  # fmt: skip
    """A constant-height DEM in geographic coordinates covering the given lon/lat box."""
    import rasterio
    from rasterio.transform import Affine

    lon0, lat0, lon1, lat1 = bounds_lonlat
    w = int(np.ceil((lon1 - lon0) / step_deg))
    h = int(np.ceil((lat1 - lat0) / step_deg))
    with rasterio.open(out_path, "w", driver="GTiff", width=w, height=h, count=1, dtype="float32", crs=crs,
                       transform=Affine(step_deg, 0, lon0, 0, -step_deg, lat1), nodata=-9999.0) as dst:  # fmt: skip
        dst.write(np.full((h, w), height, np.float32), 1)
    return out_path
