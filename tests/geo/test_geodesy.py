"""WGS84 <-> ECEF <-> ENU conversions, CRS <-> site frame, and the vertical datum."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import Transformer

from aeromap_fg.errors import InputError
from aeromap_fg.geo import (
    SiteFrame,
    VerticalDatum,
    ecef_to_geodetic,
    enu_to_geodetic,
    geodetic_to_ecef,
    geodetic_to_enu,
)


def _disc(frame: SiteFrame, radius_m: float, n: int, seed: int):
    rng = np.random.default_rng(seed)
    r = radius_m * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    return r * np.cos(a), r * np.sin(a), frame.origin_h + rng.uniform(-200, 3000, n)


def test_ecef_matches_pyproj_and_round_trips():
    rng = np.random.default_rng(0)
    lat = rng.uniform(-89.9, 89.9, 2000)
    lon = rng.uniform(-180, 180, 2000)
    h = rng.uniform(-500, 20000, 2000)
    x, y, z = geodetic_to_ecef(lat, lon, h)
    ref = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True).transform(lon, lat, h)
    np.testing.assert_allclose(np.c_[x, y, z], np.c_[ref], atol=1e-6)
    lat2, lon2, h2 = ecef_to_geodetic(x, y, z)
    assert np.max(np.abs(lat2 - lat)) < 1e-11 and np.max(np.abs(lon2 - lon)) < 1e-11
    assert np.max(np.abs(h2 - h)) < 1e-6


def test_topocentric_enu_against_pyproj_topocentric():
    frame = SiteFrame(60.17, 24.94, 35.0)
    e, n, u = _disc(frame, 10_000.0, 500, 1)
    lat, lon, h = frame.topocentric_to_wgs84(e, n, u)
    x, y, z = geodetic_to_ecef(lat, lon, h)
    # PROJ's topocentric conversion as an independent reference
    topo = Transformer.from_pipeline(
        f"+proj=topocentric +ellps=WGS84 +lat_0={frame.origin_lat} +lon_0={frame.origin_lon} +h_0={frame.origin_h}"
    )
    ref = np.c_[topo.transform(x, y, z)]
    np.testing.assert_allclose(ref, np.c_[e, n, u], atol=1e-6)


@pytest.mark.parametrize("lat0,lon0", [(38.81, -77.05), (47.02, -99.15), (60.17, 24.94), (-33.9, 151.2), (0.0, 179.9)])
def test_round_trips_under_a_millimetre_over_10_km(lat0, lon0):
    frame = SiteFrame(lat0, lon0, 120.0)
    e, n, u = _disc(frame, 10_000.0, 4000, 2)
    # site frame (ortho grid + ellipsoidal height)
    lat, lon, h = frame.enu_to_wgs84(e, n, u)
    e2, n2, u2 = frame.wgs84_to_enu(lat, lon, h)
    err_site = np.sqrt((e2 - e) ** 2 + (n2 - n) ** 2 + (u2 - u) ** 2)
    # exact topocentric ENU via ECEF
    lat, lon, h = frame.topocentric_to_wgs84(e, n, u)
    e3, n3, u3 = frame.wgs84_to_topocentric(lat, lon, h)
    err_topo = np.sqrt((e3 - e) ** 2 + (n3 - n) ** 2 + (u3 - u) ** 2)
    # ECEF leg of the site frame
    e4, n4, u4 = frame.ecef_to_enu(*frame.enu_to_ecef(e, n, u))
    err_ecef = np.sqrt((e4 - e) ** 2 + (n4 - n) ** 2 + (u4 - u) ** 2)
    assert err_site.max() < 1e-3 and err_topo.max() < 1e-3 and err_ecef.max() < 1e-3
    # in fact all three are at the micrometre level
    assert max(err_site.max(), err_topo.max(), err_ecef.max()) < 1e-5


def test_site_grid_equals_topocentric_on_the_ellipsoid():
    """The ortho grid E, N are the topocentric E, N of the point on the ellipsoid (h = 0)."""
    frame = SiteFrame(47.02, -99.15, 0.0)
    e, n, _ = _disc(frame, 5_000.0, 300, 3)
    lat, lon, _ = frame.enu_to_wgs84(e, n, 0.0)
    et, nt, ut = geodetic_to_enu(lat, lon, 0.0, frame.origin_lat, frame.origin_lon, 0.0)
    np.testing.assert_allclose(np.c_[et, nt], np.c_[e, n], atol=1e-6)
    assert np.all(ut <= 0) and ut.min() < -1.0  # the ellipsoid falls below the tangent plane
    lat2, lon2, h2 = enu_to_geodetic(et, nt, ut, frame.origin_lat, frame.origin_lon, 0.0)
    assert np.max(np.abs(lat2 - lat)) < 1e-11 and np.max(np.abs(h2)) < 1e-6


def test_projected_crs_round_trip_and_distances():
    frame = SiteFrame(38.81, -77.05, 0.0)
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:26918", always_xy=True)
    x0, y0 = to_utm.transform(frame.origin_lon, frame.origin_lat)
    e, n = frame.from_crs("EPSG:26918", [x0, x0 + 1000.0], [y0, y0])
    assert abs(e[0]) < 1e-6 and abs(n[0]) < 1e-6  # the origin maps to (0, 0)
    # 1 km along UTM easting is 1 km / k on the ground (k = UTM point scale at the site)
    k = 0.9996 * (1.0 + (np.radians(frame.origin_lon + 75.0) * np.cos(np.radians(frame.origin_lat))) ** 2 / 2)
    assert np.hypot(e[1] - e[0], n[1] - n[0]) == pytest.approx(1000.0 / k, abs=0.01)
    x, y = frame.to_crs("EPSG:26918", e, n)
    np.testing.assert_allclose([x, y], [[x0, x0 + 1000.0], [y0, y0]], atol=1e-6)


def test_site_crs_and_origin_validation():
    frame = SiteFrame(10.0, 20.0)
    assert frame.crs.is_projected and "ortho" in frame.proj_string
    assert SiteFrame.from_dict(frame.to_dict()) == frame
    with pytest.raises(InputError):
        SiteFrame(95.0, 0.0)
    with pytest.raises(InputError):
        SiteFrame.from_dict({"lon": 1.0})


def test_vertical_datum(tmp_path):
    import rasterio
    from rasterio.transform import Affine

    assert np.all(VerticalDatum().to_ellipsoidal([10.0, 20.0], 0.0, 0.0) == [10.0, 20.0])
    const = VerticalDatum("orthometric", geoid_separation_m=-33.2)
    np.testing.assert_allclose(const.to_ellipsoidal([10.0, 20.0], 38.0, -77.0), [-23.2, -13.2])
    assert VerticalDatum.from_dict(const.to_dict()) == const
    # a geoid raster: N = lon + 2 lat on a 0.5 deg grid, bilinear reproduces the plane exactly
    lons = -80.0 + 0.5 * (np.arange(20) + 0.5)
    lats = 42.0 - 0.5 * (np.arange(16) + 0.5)
    grid = (lons[None, :] + 2.0 * lats[:, None]).astype(np.float32)
    path = tmp_path / "geoid.tif"
    with rasterio.open(path, "w", driver="GTiff", width=20, height=16, count=1, dtype="float32",
                       crs="EPSG:4326", transform=Affine(0.5, 0.0, -80.0, 0.0, -0.5, 42.0)) as dst:  # fmt: skip
        dst.write(grid, 1)
    geoid = VerticalDatum("orthometric", geoid_raster=str(path))
    lat = np.array([38.81, 36.3, 40.0])
    lon = np.array([-77.05, -74.2, -79.1])
    np.testing.assert_allclose(geoid.separation(lat, lon), lon + 2.0 * lat, atol=1e-4)
    with pytest.raises(InputError, match="does not cover"):
        geoid.separation(np.array([10.0]), np.array([0.0]))
    with pytest.raises(InputError, match="geoid separation"):
        VerticalDatum("orthometric")
    with pytest.raises(InputError):
        VerticalDatum("ellipsoidal", geoid_separation_m=3.0)
    with pytest.raises(InputError):
        VerticalDatum("dynamic")
