"""Site directory round trip, DEM lifting, building lookup and tile geometry on a synthetic site."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import aeromap_fg
from aeromap_fg.errors import InputError
from aeromap_fg.site import MapGrid, SiteFrame, VerticalDatum, load_site, write_site
from aeromap_fg.site.tile import TileSampler


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    frame = SiteFrame(47.25, -99.1, 480.0)
    grid = MapGrid(width=300, height=200, gsd_m=0.5, e_min=-70.0, n_max=45.0)
    rng = np.random.default_rng(1)
    sat = rng.integers(0, 256, (200, 300, 4), dtype=np.uint8)
    e, n = grid.pixel_centres_enu()
    dem = (300.0 + 0.3 * e - 0.2 * n).astype(np.float32)  # a plane: bilinear must be exact on it
    dem[120:125, 10:14] = np.nan
    bld = np.zeros(grid.shape, bool)
    bld[40:60, 100:130] = True
    footprints = [shapely.box(-20.0, 5.0, -5.0, 15.0), shapely.Polygon([(10, 10), (30, 12), (25, 30)])]
    out = write_site(
        tmp_path_factory.mktemp("site") / "syn",
        name="synthetic",
        frame=frame,
        grid=grid,
        satellite=sat,
        dem=dem,
        buildings=bld,
        provenance={"satellite": {"source": "rng", "sha256": "0" * 64}},
        vertical=VerticalDatum("orthometric", geoid_separation_m=-25.5),
        footprints=footprints,
        extra_metadata={"simulated": True},
    )
    return out, frame, grid, sat, dem, bld, footprints


def test_round_trip_layers_and_metadata(synthetic):
    path, frame, grid, sat, dem, bld, footprints = synthetic
    site = aeromap_fg.load_site(path)
    assert site.frame == frame and site.grid == grid and site.name == "synthetic"
    assert site.satellite.shape == (200, 300, 4) and site.satellite.dtype == np.uint8
    np.testing.assert_array_equal(site.satellite, sat)
    np.testing.assert_array_equal(site.dem, dem)  # float32 NaN round trip (assert_array_equal treats NaN==NaN)
    np.testing.assert_array_equal(site.buildings, bld)
    assert site.metadata["simulated"] is True
    assert site.vertical == VerticalDatum("orthometric", geoid_separation_m=-25.5)
    assert site.provenance["satellite"]["source"] == "rng"
    assert len(site.footprints) == 2
    for got, want in zip(site.footprints, footprints):
        assert got.hausdorff_distance(want) < 1e-5  # metres, via WGS84 GeoJSON and back
    assert not (path / "truth").exists()


def test_layers_are_georeferenced_geotiffs_in_site_crs(synthetic):
    import rasterio
    from pyproj import CRS

    path, frame, grid, *_ = synthetic
    with rasterio.open(path / "dem.tif") as src:
        assert CRS.from_wkt(src.crs.to_wkt()).equals(frame.crs)
        # the GeoTIFF's own georeference puts pixel (row 7, col 11) centre where phi does
        x, y = src.xy(7, 11)
        assert np.allclose((x, y), grid.pixel_to_enu(11, 7), atol=1e-9)


def test_pixel_enu_mapping_is_phi(synthetic):
    _, _, grid, *_ = synthetic
    e, n = grid.pixel_to_enu(0, 0)
    assert (e, n) == (grid.e_min + 0.25, grid.n_max - 0.25)
    uv = np.random.default_rng(2).uniform(-5, 400, (50, 2))
    back = np.array(grid.enu_to_pixel(*grid.pixel_to_enu(uv[:, 0], uv[:, 1]))).T
    np.testing.assert_allclose(back, uv, atol=1e-9)
    a = grid.pixel_to_enu_matrix @ np.c_[uv, np.ones(50)].T
    np.testing.assert_allclose(a[:2].T, np.array(grid.pixel_to_enu(uv[:, 0], uv[:, 1])).T, atol=1e-9)
    assert grid.bounds_enu == (-70.0, -55.0, 80.0, 45.0)


def test_lift_is_bilinear_with_nan_on_nodata_and_outside(synthetic):
    path, _, grid, _, dem, *_ = synthetic
    site = load_site(path)
    rng = np.random.default_rng(3)
    e = rng.uniform(-69.7, 79.7, 500)
    n = rng.uniform(-5.0, 44.7, 500)  # rows 0..~100, away from the NaN block at rows 120-124
    pts = site.lift(e, n)
    assert pts.shape == (500, 3)
    np.testing.assert_allclose(pts[:, 2], 300.0 + 0.3 * e - 0.2 * n, atol=1e-3)
    np.testing.assert_array_equal(pts[:, :2], np.c_[e, n])
    # at pixel centres lifting returns the DEM sample itself
    vv, uu = np.nonzero(np.isfinite(dem))
    sel = rng.choice(len(uu), 200, replace=False)
    np.testing.assert_array_equal(site.lift_pixels(uu[sel], vv[sel])[:, 2], dem[vv[sel], uu[sel]].astype(float))
    # nodata block (rows 120-124, cols 10-13): inside and next to it NaN, one pixel away finite
    e_nan, n_nan = grid.pixel_to_enu(11.5, 122.0)
    e_nbr, n_nbr = grid.pixel_to_enu(9.5, 122.0)
    e_ok, n_ok = grid.pixel_to_enu(9.0, 122.0)
    h = site.height([e_nan, e_nbr, e_ok], [n_nan, n_nbr, n_ok])
    assert np.isnan(h[0]) and np.isnan(h[1]) and np.isfinite(h[2])
    # outside the extent: NaN; within the outer half-pixel border: edge value
    assert np.isnan(site.height(grid.e_min - 0.01, 0.0))
    assert site.height(grid.e_min + 0.01, 0.0) == pytest.approx(site.height(grid.e_min + 0.25, 0.0))
    assert site.lift(np.zeros((2, 3)), np.zeros((2, 3))).shape == (2, 3, 3)


def test_in_buildings_nearest_pixel(synthetic):
    path, _, grid, *_ = synthetic
    site = load_site(path)
    e_in, n_in = grid.pixel_to_enu(115, 50)
    e_edge, n_edge = grid.pixel_to_enu(129.4, 59.4)
    e_out, n_out = grid.pixel_to_enu(129.6, 50)
    got = site.in_buildings([e_in, e_edge, e_out, 1e4], [n_in, n_edge, n_out, 0.0])
    assert got.tolist() == [True, True, False, False]


def _contract_enu(ut, vt, center, size_m, out_px, yaw, scale):
    """E, N of tile pixels exactly as the brief's tile convention states it."""
    c = (out_px - 1) / 2
    s = size_m * scale / out_px
    dx = (ut - c) * s
    dy = -(vt - c) * s
    return (center[0] + dx * np.cos(yaw) + dy * np.sin(yaw), center[1] - dx * np.sin(yaw) + dy * np.cos(yaw))


@pytest.mark.parametrize("yaw,scale", [(0.0, 1.0), (0.7, 1.0), (-2.5, 1.7), (np.pi / 2, 0.6)])
def test_tile_to_map_is_exact(synthetic, yaw, scale):
    path, _, grid, *_ = synthetic
    site = load_site(path)
    center, size_m, out_px = (3.3, -7.1), 40.0, 64
    tile = site.tile(center, size_m, out_px, yaw_rad=yaw, scale=scale)
    assert tile.image.shape == (64, 64, 4) and tile.image.dtype == np.uint8
    uv_t = np.random.default_rng(4).uniform(0, out_px - 1, (100, 2))
    uv_m = tile.tile_px_to_map_px(uv_t)
    e, n = grid.pixel_to_enu(uv_m[:, 0], uv_m[:, 1])
    e_ref, n_ref = _contract_enu(uv_t[:, 0], uv_t[:, 1], center, size_m, out_px, yaw, scale)
    np.testing.assert_allclose(e, e_ref, atol=1e-9)
    np.testing.assert_allclose(n, n_ref, atol=1e-9)
    np.testing.assert_allclose(tile.tile_px_to_enu(uv_t), np.c_[e_ref, n_ref], atol=1e-9)
    np.testing.assert_allclose(tile.map_px_to_tile_px(uv_m), uv_t, atol=1e-9)
    np.testing.assert_allclose(tile.enu_to_tile_px(np.c_[e_ref, n_ref]), uv_t, atol=1e-9)
    np.testing.assert_allclose(tile.map_to_tile @ tile.tile_to_map, np.eye(3), atol=1e-12)
    assert tile.gsd_m == pytest.approx(size_m * scale / out_px)


def test_tile_pixels_match_the_map(synthetic):
    path, _, grid, sat, *_ = synthetic
    site = load_site(path)
    # north-up, one map pixel per tile pixel, centre on a pixel corner: the tile is a crop
    j0, i0, k = 100, 60, 40
    center = (grid.e_min + (j0 + k / 2) * grid.gsd_m, grid.n_max - (i0 + k / 2) * grid.gsd_m)
    tile = site.tile(center, k * grid.gsd_m, k)
    crop = sat[i0 : i0 + k, j0 : j0 + k]
    np.testing.assert_array_equal(tile.image, crop)
    # heading east (yaw = pi/2): the tile's top shows the east, i.e. the crop turned counter-clockwise
    east = site.tile(center, k * grid.gsd_m, k, yaw_rad=np.pi / 2)
    np.testing.assert_array_equal(east.image, np.rot90(crop, k=1))
    south = site.tile(center, k * grid.gsd_m, k, yaw_rad=np.pi)
    np.testing.assert_array_equal(south.image, np.rot90(crop, k=2))
    # other layers and the out-of-map fill
    assert site.tile(center, k * grid.gsd_m, k, layer="buildings").image.dtype == np.uint8
    far = site.tile((1e4, 0.0), 20.0, 16, layer="dem")
    assert np.isnan(far.image).all() and not far.valid_mask.any()
    assert tile.valid_mask.all()
    with pytest.raises(InputError):
        site.tile(center, 10.0, 8, layer="nope")
    with pytest.raises(InputError):
        site.tile(center, -1.0, 8)


def test_downsampled_tiles_stay_aligned_with_tile_to_map():
    """Large tiles read a pyramid level; a linear ramp must still read back its map coordinate."""
    grid = MapGrid(512, 512, 1.0, 0.0, 512.0)
    uu, vv = np.meshgrid(np.arange(512.0), np.arange(512.0))
    ramp = (uu + 2.0 * vv).astype(np.float32)
    sampler = TileSampler(ramp, grid, "ramp", interpolation=1, antialias=True)
    for scale in (1.0, 2.5, 4.0, 7.0):
        tile = sampler.sample((256.0, 256.0), 60.0, 24, yaw_rad=0.4, scale=scale)
        uv_t = np.stack(np.meshgrid(np.arange(24.0), np.arange(24.0)), -1).reshape(-1, 2)
        uv_m = tile.tile_px_to_map_px(uv_t)
        expect = uv_m[:, 0] + 2.0 * uv_m[:, 1]
        # away from the map border, where the pyramid's blur is exact on a ramp
        interior = np.all((uv_m > 40) & (uv_m < 472), axis=1)
        assert interior.sum() > 100
        np.testing.assert_allclose(tile.image.reshape(-1)[interior], expect[interior], atol=0.02)
    # and the antialiasing does what it is for: a fine checkerboard averages to grey
    checker = ((uu + vv) % 2 * 255).astype(np.uint8)
    tile = TileSampler(checker, grid, "c", interpolation=1, antialias=True).sample((256.0, 256.0), 128.0, 32)
    assert abs(float(tile.image.mean()) - 127.5) < 3 and float(tile.image.std()) < 10


def test_load_site_errors(tmp_path, synthetic):
    with pytest.raises(InputError, match="not found"):
        load_site(tmp_path / "absent")
    with pytest.raises(InputError, match="no site.yaml"):
        load_site(tmp_path)
    path = synthetic[0]
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "site.yaml").write_text((path / "site.yaml").read_text())
    with pytest.raises(InputError, match="not found"):
        load_site(broken)
    with pytest.raises(InputError, match="reserved"):
        write_site(tmp_path / "x", name="x", frame=synthetic[1], grid=synthetic[2], satellite=synthetic[3],
                   dem=synthetic[4], buildings=synthetic[5], provenance={}, extra_metadata={"crs": "no"})  # fmt: skip
    with pytest.raises(InputError, match="satellite"):
        write_site(tmp_path / "y", name="y", frame=synthetic[1], grid=synthetic[2], satellite=synthetic[3][:10],
                   dem=synthetic[4], buildings=synthetic[5], provenance={})  # fmt: skip


def test_vegetation_layer_round_trip_and_absent(synthetic, tmp_path):
    path, frame, grid, sat, dem, bld, footprints = synthetic
    old = load_site(path)  # written without vegetation: all False, same grid, no file
    assert not old.has_vegetation and old.vegetation.shape == grid.shape and not old.vegetation.any()
    assert not (path / "vegetation.tif").exists() and old.info()["vegetation_fraction"] == 0.0
    veg = np.zeros(grid.shape, bool)
    veg[10:30, 200:260] = True
    out = write_site(tmp_path / "veg", name="veg", frame=frame, grid=grid, satellite=sat, dem=dem, buildings=bld,
                     provenance={}, vegetation=veg)  # fmt: skip
    site = load_site(out)
    assert site.has_vegetation and np.array_equal(site.vegetation, veg)
    assert site.info()["vegetation_fraction"] == pytest.approx(veg.mean())
    e, n = grid.pixel_to_enu(np.array([230.0, 100.0]), np.array([20.0, 20.0]))
    assert site.in_vegetation(e, n).tolist() == [True, False]
    assert not site.in_vegetation([1e6], [0.0]).any()  # off the map
    with pytest.raises(InputError, match="vegetation layer must be"):
        write_site(tmp_path / "bad", name="b", frame=frame, grid=grid, satellite=sat, dem=dem, buildings=bld,
                   provenance={}, vegetation=veg[:-1])  # fmt: skip
    (out / "vegetation.tif").unlink()
    with pytest.raises(InputError, match="vegetation layer vegetation.tif that does not exist"):
        load_site(out)


def test_dsm_layer_round_trip_and_absent(synthetic, tmp_path):
    path, frame, grid, sat, dem, bld, footprints = synthetic
    old = load_site(path)  # written without a DSM: None, no file
    assert not old.has_dsm and old.dsm is None and not (path / "dsm.tif").exists() and not old.info()["has_dsm"]
    dsm = dem + np.where(bld, 12.0, 0.0).astype(np.float32)
    dsm[0:3, 0:5] = np.nan
    out = write_site(tmp_path / "dsm", name="dsm", frame=frame, grid=grid, satellite=sat, dem=dem, buildings=bld,
                     provenance={}, dsm=dsm)  # fmt: skip
    site = load_site(out)
    assert site.has_dsm and np.array_equal(site.dsm, dsm, equal_nan=True)
    assert site.info()["dsm_valid_fraction"] == pytest.approx(np.isfinite(dsm).mean())
    assert "dsm         valid" in aeromap_fg.site.directory.format_info(site.info())
    with pytest.raises(InputError, match="DSM layer must be"):
        write_site(tmp_path / "bad", name="b", frame=frame, grid=grid, satellite=sat, dem=dem, buildings=bld,
                   provenance={}, dsm=dsm[:-1])  # fmt: skip
    write_site(out, name="dsm", frame=frame, grid=grid, satellite=sat, dem=dem, buildings=bld, provenance={})
    assert not (out / "dsm.tif").exists() and not load_site(out).has_dsm  # a rebuild without one removes the stale layer
    write_site(out, name="dsm", frame=frame, grid=grid, satellite=sat, dem=dem, buildings=bld, provenance={}, dsm=dsm)
    (out / "dsm.tif").unlink()
    with pytest.raises(InputError, match="DSM layer dsm.tif that does not exist"):
        load_site(out)
