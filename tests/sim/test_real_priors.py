"""Real GeoTIFF texture and DEM under synthetic buildings (../shared/data; skipped without it)."""

from __future__ import annotations

import numpy as np
import rasterio

from aeromap_fg.flight import load_flight
from aeromap_fg.sim import simulate
from aeromap_fg.site import load_site
from tests.conftest import shared_path


def test_naip_texture_and_real_dem(tmp_path):
    naip12 = shared_path("naip_nd", "m_4709963_se_14_1_20120731.tif")
    naip20 = shared_path("naip_nd", "m_4709963_se_14_1_20200831.tif")
    dtm = shared_path("alexandria_va", "dtm.tif")
    cfg = {
        "name": "real", "seed": 3, "camera": {"width": 160, "height": 120},
        "sites": [
            {"name": "nd", "origin_lat": 47.02035, "origin_lon": -99.15481, "size_m": [500.0, 500.0], "gsd_m": 1.0,
             "layout": {"urban_fraction": 0.3, "water_fraction": 0.0},
             "map_appearance": {"texture_geotiff": str(naip12)}, "frame_appearance": {"texture_geotiff": str(naip20)}},
            {"name": "va", "origin_lat": 38.81059, "origin_lon": -77.05260, "size_m": [400.0, 400.0], "gsd_m": 1.0,
             "terrain": {"dem_geotiff": str(dtm), "base_height_m": 0.0, "dem_is_ellipsoidal": True}},
        ],
        "flights": [{"name": "nd_f", "site": "nd", "pattern": "waypoints", "waypoints": [[-40.0, 0.0], [40.0, 0.0]],
                     "altitude_agl_m": [60.0, 60.0], "frame_rate_hz": 0.5}],
    }  # fmt: skip
    res = simulate(cfg, tmp_path, progress=False)
    site = load_site(res.sites["nd"])
    with rasterio.open(site.path / "truth" / "dsm.tif") as src:
        ground = (src.read(1) - site.dem) < 0.05  # no roof, no tree crown
    from rasterio.warp import Resampling, reproject

    ref = np.zeros((3, site.grid.height, site.grid.width), np.float32)
    with rasterio.open(naip12) as src:
        reproject(rasterio.band(src, [1, 2, 3]), ref, dst_transform=site.grid.transform,
                  dst_crs=rasterio.crs.CRS.from_wkt(site.frame.crs.to_wkt()), resampling=Resampling.bilinear)  # fmt: skip
    sat = site.satellite[..., :3].astype(float).mean(-1)[ground]
    r = ref.mean(0)[ground]
    assert np.corrcoef(sat, r)[0, 1] > 0.45  # the map is the real orthophoto (under hill shading and shadows)
    assert load_flight(res.flights["nd_f"]).frames
    va = load_site(res.sites["va"])
    with rasterio.open(dtm) as src:
        z = src.read(1)
        z = z[z > -1000]
    # the real terrain, ellipsoidal as given: same range as the lidar DTM
    assert abs(np.nanmedian(va.dem) - np.median(z)) < 3.0
    assert np.nanmax(va.dem) - np.nanmin(va.dem) > 5.0
