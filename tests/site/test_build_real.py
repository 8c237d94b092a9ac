"""site build on real map priors: the Alexandria lidar block and NAIP imagery."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from pyproj import Transformer
from shapely.geometry import shape

from aeromap_fg.geo import bilinear
from aeromap_fg.geo.raster import apply_affine
from aeromap_fg.site import load_site
from aeromap_fg.site.build import build_site
from tests.conftest import shared_path
from tests.site._data import write_flat_dem, write_hillshade

UTM18 = "EPSG:26918"


def _read(path):
    import rasterio

    with rasterio.open(path) as src:
        z = src.read(1).astype(float)
        if src.nodata is not None:
            z[z == src.nodata] = np.nan
        return z, src.transform, src.crs


def _site_outline(site, n=65):
    e0, n0, e1, n1 = site.grid.bounds_enu
    t = np.linspace(0, 1, n)
    e = np.r_[e0 + (e1 - e0) * t, np.full(n, e1), e1 - (e1 - e0) * t, np.full(n, e0)]
    nn = np.r_[np.full(n, n0), n0 + (n1 - n0) * t, np.full(n, n1), n1 - (n1 - n0) * t]
    return e, nn


@pytest.fixture(scope="module")
def alexandria(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("alexandria")
    sat = write_hillshade(shared_path("alexandria_va", "dsm.tif"), tmp / "hillshade.tif")
    site_dir = build_site(sat, shared_path("alexandria_va", "dtm.tif"), tmp / "site",
                          buildings=shared_path("alexandria_va", "buildings.geojson"), progress=False,
                          dsm=shared_path("alexandria_va", "dsm.tif"))  # fmt: skip
    # footprints in UTM 18N straight from the GeoJSON (lon/lat), independently of the site code
    doc = json.loads(shared_path("alexandria_va", "buildings.geojson").read_text())
    to_utm = Transformer.from_crs("OGC:CRS84", UTM18, always_xy=True)
    fps = [shapely.transform(shape(f["geometry"]), lambda xy: np.column_stack(to_utm.transform(xy[:, 0], xy[:, 1])))
           for f in doc["features"]]  # fmt: skip
    return load_site(site_dir), shapely.union_all(fps), len(doc["features"])


def test_alexandria_site_metadata(alexandria):
    site, _, n_features = alexandria
    assert site.grid.gsd_m == 2.0  # the satellite's native resolution
    # origin at the centre of the satellite extent (UTM 18N box centre)
    lon, lat = Transformer.from_crs(UTM18, "EPSG:4326", always_xy=True).transform(321781.0, 4297759.0)
    assert site.frame.origin_lat == pytest.approx(lat, abs=1e-9) and site.frame.origin_lon == pytest.approx(lon, abs=1e-9)
    prov = site.provenance
    assert prov["dem"]["crs"] == "EPSG:26918" and prov["dem"]["resolution"] == [2.0, 2.0]
    assert len(prov["satellite"]["sha256"]) == 64 and prov["buildings"]["counts"]["features"] == n_features
    assert len(site.footprints) == n_features
    info = site.info()
    assert info["dem_min_m"] < info["dem_max_m"] and 0.05 < info["building_fraction"] < 0.12


def test_alexandria_building_fraction_matches_footprint_area(alexandria):
    site, union_utm, _ = alexandria
    e, n = _site_outline(site)
    x, y = site.frame.to_crs(UTM18, e, n)
    extent = shapely.Polygon(np.c_[x, y])
    expected = union_utm.intersection(extent).area / extent.area  # shapely, metric CRS
    got = float(site.buildings.mean())
    assert abs(got - expected) / expected < 0.02, (got, expected)


def test_alexandria_lift_equals_dtm_off_buildings(alexandria):
    site, union_utm, _ = alexandria
    dtm, t, _ = _read(shared_path("alexandria_va", "dtm.tif"))
    inv = ~t
    # at site pixel centres the resampled DEM is the DTM's bilinear value
    vv, uu = np.nonzero(np.isfinite(site.dem))
    e, n = site.grid.pixel_to_enu(uu, vv)
    x, y = site.frame.to_crs(UTM18, e, n)
    col, row = apply_affine(inv, x, y)
    ref = bilinear(dtm, col - 0.5, row - 0.5)
    free = ~shapely.contains_xy(union_utm.buffer(6.0), x, y) & np.isfinite(ref)
    assert free.sum() > 30_000
    err = site.lift(e[free], n[free])[:, 2] - ref[free]
    assert np.max(np.abs(err)) < 2e-3
    # at arbitrary points (double interpolation on a 2 m lidar DTM): centimetres
    rng = np.random.default_rng(0)
    e0, n0, e1, n1 = site.grid.bounds_enu
    e, n = rng.uniform(e0, e1, 4000), rng.uniform(n0, n1, 4000)
    x, y = site.frame.to_crs(UTM18, e, n)
    col, row = apply_affine(inv, x, y)
    ref = bilinear(dtm, col - 0.5, row - 0.5)
    h = site.height(e, n)
    ok = ~shapely.contains_xy(union_utm.buffer(6.0), x, y) & np.isfinite(ref) & np.isfinite(h)
    assert ok.sum() > 2500
    err = h[ok] - ref[ok]
    assert np.median(np.abs(err)) < 0.02 and np.sqrt(np.mean(err**2)) < 0.1


def test_alexandria_dsm_stands_above_dtm_inside_footprints(alexandria):
    site, _, _ = alexandria
    dsm, t, _ = _read(shared_path("alexandria_va", "dsm.tif"))
    vv, uu = np.nonzero(site.buildings)
    e, n = site.grid.pixel_to_enu(uu, vv)
    x, y = site.frame.to_crs(UTM18, e, n)
    col, row = apply_affine(~t, x, y)
    above = bilinear(dsm, col - 0.5, row - 0.5) - site.height(e, n)
    above = above[np.isfinite(above)]
    assert above.size > 3000
    assert np.median(above) > 2.0 and np.mean(above > 2.0) > 0.9
    # off the buildings the DSM is ground, cars and trees: clearly lower, so the mask is where buildings are
    vv, uu = np.nonzero(~site.buildings & np.isfinite(site.dem))
    e, n = site.grid.pixel_to_enu(uu, vv)
    x, y = site.frame.to_crs(UTM18, e, n)
    col, row = apply_affine(~t, x, y)
    off = bilinear(dsm, col - 0.5, row - 0.5) - site.height(e, n)
    assert np.median(above) > np.nanmedian(off) + 3.0


def test_alexandria_dsm_layer_is_the_lidar_dsm_on_the_site_grid(alexandria):
    site, union_utm, _ = alexandria
    assert site.has_dsm and site.provenance["dsm"]["crs"] == "EPSG:26918"
    dsm, t, _ = _read(shared_path("alexandria_va", "dsm.tif"))
    rows, cols = np.meshgrid(np.arange(5, site.grid.height - 5, 7), np.arange(5, site.grid.width - 5, 7), indexing="ij")
    e, n = site.grid.pixel_to_enu(cols.ravel(), rows.ravel())
    x, y = site.frame.to_crs(UTM18, e, n)
    col, row = apply_affine(~t, x, y)
    ref = bilinear(dsm, col - 0.5, row - 0.5)
    got = site.dsm[rows.ravel(), cols.ravel()]
    ok = np.isfinite(ref) & np.isfinite(got) & ~shapely.contains_xy(union_utm.buffer(4.0).boundary.buffer(4.0), x, y)
    assert ok.sum() > 1000 and np.median(np.abs(got[ok] - ref[ok])) < 0.05  # away from roof edges: the same surface
    inside = site.buildings & np.isfinite(site.dsm) & np.isfinite(site.dem)
    assert np.median((site.dsm - site.dem)[inside]) > 2.0


@pytest.fixture(scope="module")
def naip(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("naip")
    image = shared_path("naip_nd", "m_4709963_se_14_1_20150926.tif")
    dem = write_flat_dem(tmp / "flat_wgs84.tif", (-99.2, 46.98, -99.1, 47.06))  # DEM in EPSG:4326
    return image, build_site(image, dem, tmp / "site", progress=False)


def _phase_shifts(a: np.ndarray, b: np.ndarray, centres, half: int = 64):
    import cv2

    win = cv2.createHanningWindow((2 * half, 2 * half), cv2.CV_32F)
    out = []
    for i, j in centres:
        pa = np.ascontiguousarray(a[i - half : i + half, j - half : j + half], dtype=np.float32)
        pb = np.ascontiguousarray(b[i - half : i + half, j - half : j + half], dtype=np.float32)
        (dx, dy), resp = cv2.phaseCorrelate(pa, pb, win)
        assert resp > 0.3
        out.append(np.hypot(dx, dy))
    return np.array(out)


def test_naip_reprojection_keeps_the_image_in_place(naip):
    import rasterio

    image, site_dir = naip
    site = load_site(site_dir)
    assert site.satellite.shape[2] == 4 and site.grid.gsd_m == 5.0  # RGBN, native GSD
    with rasterio.open(image) as src:
        raw = src.read().astype(np.float32)
        t, crs = src.transform, src.crs
    # (1) the site layer against the original sampled at the site pixels' known UTM coordinates
    uu, vv = np.meshgrid(np.arange(site.grid.width), np.arange(site.grid.height))
    e, n = site.grid.pixel_to_enu(uu, vv)
    x, y = site.frame.to_crs(crs, e, n)
    col, row = apply_affine(~t, x, y)
    h, w = site.grid.shape
    centres = [(h // 4, w // 4), (h // 4, 3 * w // 4), (3 * h // 4, w // 4), (3 * h // 4, 3 * w // 4), (h // 2, w // 2)]
    for band in (0, 3):
        ref = np.nan_to_num(bilinear(raw[band], col - 0.5, row - 0.5))
        shifts = _phase_shifts(site.satellite[:, :, band].astype(np.float32), ref, centres)
        assert shifts.max() < 0.25, shifts
    # (2) end to end against raw native pixels: a site tile aligned with the UTM grid at a known
    # UTM point must reproduce the untouched native crop around that point
    x0, y0 = apply_affine(t, np.array([0.0, 0.0]), np.array([0.0, 100.0]))
    e_ax, n_ax = site.frame.from_crs(crs, x0, y0)
    heading_of_utm_south = np.arctan2(e_ax[1] - e_ax[0], n_ax[1] - n_ax[0])
    yaw = heading_of_utm_south + np.pi  # tile up = UTM north
    errors = []
    for r0, c0 in ((150, 200), (400, 600), (500, 150)):
        k = 128
        crop = raw[0, r0 : r0 + k, c0 : c0 + k]
        px, py = apply_affine(t, c0 + k / 2.0, r0 + k / 2.0)
        center = np.ravel(site.frame.from_crs(crs, px, py))
        tile = site.tile(center, k * 5.0, k, yaw_rad=yaw)
        errors.append(_phase_shifts(tile.image[:, :, 0].astype(np.float32), crop, [(k // 2, k // 2)], half=k // 2)[0])
    assert max(errors) < 0.5, errors


def test_geoid_raster_geographic_uint16_satellite_and_explicit_origin(alexandria, tmp_path):
    """Orthometric DEM + geoid raster, a uint16 satellite in EPSG:4326, a given origin and GSD."""
    import rasterio
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    site_ell, _, _ = alexandria
    hill = write_hillshade(shared_path("alexandria_va", "dsm.tif"), tmp_path / "hs.tif")
    with rasterio.open(hill) as src:
        t, w, h = calculate_default_transform(src.crs, "EPSG:4326", src.width, src.height, *src.bounds)
        geo = np.zeros((h, w), np.uint16)
        reproject(rasterio.band(src, 1), geo, dst_transform=t, dst_crs="EPSG:4326", resampling=Resampling.nearest)
    geo = geo * 200 + 1000  # a 16-bit image
    sat16 = tmp_path / "sat16_wgs84.tif"
    with rasterio.open(sat16, "w", driver="GTiff", width=w, height=h, count=1, dtype="uint16", crs="EPSG:4326",
                       transform=t) as dst:  # fmt: skip
        dst.write(geo, 1)
    # geoid undulation N = -33 + 10 * (lon + 77.05) m on a 0.01 deg grid (a plane: bilinear is exact)
    lons = -77.1 + 0.01 * (np.arange(12) + 0.5)
    n_grid = np.repeat((-33.0 + 10.0 * (lons + 77.05))[None, :], 10, axis=0).astype(np.float32)
    geoid = tmp_path / "geoid.tif"
    with rasterio.open(geoid, "w", driver="GTiff", width=12, height=10, count=1, dtype="float32", crs="EPSG:4326",
                       transform=Affine(0.01, 0, -77.1, 0, -0.01, 38.86)) as dst:  # fmt: skip
        dst.write(n_grid, 1)
    origin = (site_ell.frame.origin_lat, site_ell.frame.origin_lon)
    site = load_site(build_site(sat16, shared_path("alexandria_va", "dtm.tif"), tmp_path / "s", gsd=2.0, origin=origin,
                                dem_vertical="orthometric", geoid_raster=geoid, progress=False))  # fmt: skip
    assert site.frame.origin_lat == origin[0] and site.grid.gsd_m == 2.0
    assert site.provenance["satellite"]["stretch"] is not None and site.satellite.max() == 255
    assert site.vertical.geoid_raster == str(geoid.resolve())
    # same origin and GSD, so the grids coincide where both DEMs exist: h = H + N(lon)
    e, n = site.grid.pixel_centres_enu()
    lat, lon, _ = site.frame.enu_to_wgs84(e, n)
    expected = site_ell.height(e, n) + (-33.0 + 10.0 * (lon + 77.05))
    ok = np.isfinite(site.dem) & np.isfinite(expected)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(site.dem[ok], expected[ok], atol=2e-3)
    # the geographic, 16-bit image still lands in place: both grids share one pixel lattice
    # (same origin and GSD), so compare a common window with the UTM hillshade site
    dj = round((site.grid.e_min - site_ell.grid.e_min) / 2.0)
    di = round((site_ell.grid.n_max - site.grid.n_max) / 2.0)
    ci, cj = site.grid.height // 2, site.grid.width // 2
    a = site.satellite[:, :, 0].astype(float)
    b = site_ell.satellite[di : di + site.grid.height, dj : dj + site.grid.width, 0].astype(float)
    assert a.shape == b.shape
    shift = _phase_shifts(a, b, [(ci, cj)], half=64)[0]
    assert shift < 0.6, shift  # nearest-neighbour resampling to EPSG:4326 and back costs a few tenths


def test_site_build_cli_takes_a_dsm(alexandria, tmp_path):
    from aeromap_fg.cli import main

    site, _, _ = alexandria
    sat = write_hillshade(shared_path("alexandria_va", "dsm.tif"), tmp_path / "hillshade.tif")
    out = tmp_path / "site"
    assert main(["site", "build", "--satellite", str(sat), "--dem", str(shared_path("alexandria_va", "dtm.tif")),
                 "--dsm", str(shared_path("alexandria_va", "dsm.tif")), "--out", str(out)]) == 0
    built = load_site(out)
    assert built.has_dsm and np.array_equal(built.dsm, site.dsm, equal_nan=True)  # the same layer as build_site's
    assert main(["site", "build", "--satellite", str(sat), "--dem", str(shared_path("alexandria_va", "dtm.tif")),
                 "--dsm", str(tmp_path / "absent.tif"), "--out", str(tmp_path / "s2")]) != 0
