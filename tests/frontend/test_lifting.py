"""Semantic conditioning (OSM building mask) and DEM lifting of map matches."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.frontend.lifting import BuildingMask, lean_px, lift_matches
from aeromap_fg.site import MapGrid, Site, SiteFrame


def small_site():
    grid = MapGrid(20, 10, 2.0, 100.0, 500.0)
    dem = np.full((10, 20), 300.0, np.float32) + np.arange(20, dtype=np.float32)[None]
    dem[0, 0] = np.nan
    buildings = np.zeros((10, 20), bool)
    buildings[4:6, 8:12] = True
    return Site(path=None, name="t", frame=SiteFrame(47.0, 8.0, 300.0), grid=grid, satellite=np.zeros((10, 20, 3), np.uint8),
                dem=dem, buildings=buildings, metadata={})


def test_mask_drops_buildings_lifts_the_rest_and_drops_nodata():
    site = small_site()
    uv = np.array([[9.0, 4.0], [11.2, 5.3], [2.0, 2.0], [0.0, 0.0], [15.0, 8.0], [25.0, 3.0]])
    res = lift_matches(site, uv, BuildingMask(site.buildings))
    assert res.keep.tolist() == [False, False, True, False, True, False]
    assert res.n_building == 2 and res.n_nodata == 2 and res.n_in == 6
    e, n = site.grid.pixel_to_enu(np.array([2.0, 15.0]), np.array([2.0, 8.0]))
    assert np.allclose(res.points_world[:, :2], np.c_[e, n])
    assert np.allclose(res.points_world[:, 2], [302.0, 315.0])


def test_without_mask_buildings_are_lifted_to_the_ground():
    site = small_site()
    res = lift_matches(site, np.array([[9.0, 4.0]]), None)
    assert res.keep.tolist() == [True] and res.n_building == 0
    assert np.isclose(res.points_world[0, 2], 309.0)


def test_dilation_grows_the_mask():
    site = small_site()
    assert not BuildingMask(site.buildings)(np.array([[7.0, 4.0]]))[0]
    assert BuildingMask(site.buildings, dilate_px=1)(np.array([[7.0, 4.0]]))[0]


def test_lean_is_height_times_tan_away_from_the_sensor():
    # sensor in the south-east (azimuth 135 deg), 20 deg off nadir, 2 m pixels: a 30 m roof
    # leans 30 tan 20 = 10.92 m toward the north-west: -3.86 columns, -3.86 rows
    dc, dr = lean_px({"off_nadir_deg": 20.0, "azimuth_deg": 135.0}, 30.0, 2.0)
    assert np.allclose([dc, dr], [-10.919 / 2 / np.sqrt(2)] * 2, atol=1e-3)
    assert lean_px({"off_nadir_deg": 20.0, "azimuth_deg": 0.0}, 30.0, 2.0)[1] > 0  # sensor north: roofs lean south
    assert lean_px(None, 30.0, 2.0) == (0.0, 0.0) and lean_px({"off_nadir_deg": 5.0, "azimuth_deg": 0.0}, 0.0, 1.0) == (0.0, 0.0)


def test_mask_sweeps_along_the_lean_and_only_that_way():
    site = small_site()  # building: rows 4-5, columns 8-11
    mask = BuildingMask(site.buildings, lean_px=(-3.0, 0.0))  # roofs up to 3 px west of their footprints
    row = mask.mask[4]
    assert row[5:12].all() and not row[4] and not row[12]
    assert not mask.mask[3].any() and not mask.mask[6].any()
    diag = BuildingMask(site.buildings, lean_px=(2.0, 2.0)).mask
    assert diag[7, 13] and diag[4, 8] and not diag[3, 8] and not diag[7, 8]
    assert np.array_equal(BuildingMask(site.buildings, lean_px=(40.0, 0.0)).mask[:, :8], site.buildings[:, :8])


def test_localizer_sweeps_the_mask_only_for_an_off_nadir_site(camera):
    from aeromap_fg.errors import InputError
    from aeromap_fg.frontend.localizer import Localizer

    site = small_site()
    plain = Localizer(site, camera, {"matcher": "sift", "osm_dilate_m": 0.0}).building_mask.mask
    assert np.array_equal(plain, site.buildings)  # no satellite_view: a true orthophoto
    site.metadata["satellite_view"] = {"off_nadir_deg": 15.0, "azimuth_deg": 90.0}  # sensor east: roofs lean west
    lean = Localizer(site, camera, {"matcher": "sift", "osm_dilate_m": 0.0, "osm_lean_height_m": 30.0}).building_mask.mask
    # 30 tan 15 = 8.04 m = 4.02 px west of the footprint's west edge (column 8)
    assert lean[4, 8 - 4] and not lean[4, 8 - 5] and not lean[4, 12] and not lean[3].any()
    off = Localizer(site, camera, {"matcher": "sift", "osm_dilate_m": 0.0, "osm_lean_height_m": 0.0}).building_mask.mask
    assert np.array_equal(off, site.buildings)
    site.metadata["satellite_view"] = {"off_nadir_deg": 75.0, "azimuth_deg": 90.0}
    with pytest.raises(InputError, match="off_nadir_deg"):
        Localizer(site, camera, {"matcher": "sift"})
