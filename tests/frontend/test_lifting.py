"""Semantic conditioning (OSM building mask) and DEM lifting of map matches."""

from __future__ import annotations

import numpy as np

from aeromap_fg.frontend.lifting import BuildingMask, lift_matches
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
