"""Semantic conditioning (OSM building mask) and DEM lifting of map matches."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.frontend.lifting import BuildingMask, SurfaceLift, lean_px, lift_matches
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


# --- lifting on a surface model (a box building, a leaning map) ---------------------------------
VIEW = {"off_nadir_deg": 18.0, "azimuth_deg": 200.0}  # the terra3d dense core's map view
TAN = np.tan(np.radians(18.0))
TO_SENSOR = np.array([np.sin(np.radians(200.0)), np.cos(np.radians(200.0))])


def box_site(view=VIEW, with_dsm=True):
    """100 x 100 m at 0.5 m, flat ground at 100 m, a 20 m box on E, N in [-10, 10]."""
    grid = MapGrid(200, 200, 0.5, -50.0, 50.0)
    e, n = grid.pixel_to_enu(*np.meshgrid(np.arange(200), np.arange(200)))
    box = (np.abs(e) < 10) & (np.abs(n) < 10)
    dem = np.full((200, 200), 100.0, np.float32)
    dsm = np.where(box, 120.0, 100.0).astype(np.float32)
    return Site(path=None, name="box", frame=SiteFrame(47.0, 8.0, 100.0), grid=grid, satellite=np.zeros((200, 200, 3), np.uint8),
                dem=dem, buildings=box, metadata={"satellite_view": view} if view else {}, dsm=dsm if with_dsm else None)


def map_uv_of(site, X, view=VIEW):
    """Where the 3D point X appears in the map: its bare-earth point along the line of sight."""
    tan = np.tan(np.radians(view["off_nadir_deg"])) if view else 0.0
    en = np.asarray(X[:2]) - (X[2] - 100.0) * tan * TO_SENSOR
    return np.array(site.grid.enu_to_pixel(*en))


def test_surface_lift_finds_a_leaning_roof_where_it_is():
    site = box_site()
    lift = SurfaceLift(site)
    # a roof point near the edge away from the sensor: in the map it appears outside the footprint
    X = np.array([5.0, 9.0, 120.0])
    uv = map_uv_of(site, X)
    assert not site.in_buildings(*site.grid.pixel_to_enu(*uv))
    got = lift(uv[None])[0]
    assert np.allclose(got, X, atol=0.3)
    # the DEM lifts it to the ground under the map pixel: 20 m low and 6.5 m off
    dem_point = site.lift_pixels(*uv)
    assert abs(dem_point[2] - 100.0) < 1e-6 and np.hypot(*(dem_point[:2] - X[:2])) > 6.0
    # a facade that faces the sensor (south, N = -10), 10 m up, and the open ground
    for X in (np.array([0.0, -10.0, 110.0]), np.array([-30.0, -30.0, 100.0])):
        assert np.allclose(lift(map_uv_of(site, X)[None])[0], X, atol=1.0)


def test_surface_lift_of_a_true_orthophoto_is_the_dsm_above_the_pixel():
    site = box_site(view=None)
    lift = SurfaceLift(site)
    uv = np.array(site.grid.enu_to_pixel([3.0, 30.0], [-2.0, 30.0])).T
    assert np.allclose(lift(uv), [[3.0, -2.0, 120.0], [30.0, 30.0, 100.0]])


def test_lift_matches_keeps_building_matches_on_the_surface_model():
    site = box_site()
    mask = BuildingMask(site.buildings, lean_px=lean_px(site.satellite_view, 25.0, 0.5))
    roof = np.array([[5.0, 9.0, 120.0], [-8.0, 0.0, 120.0], [0.0, -9.0, 120.0]])
    ground = np.array([[-30.0, -30.0, 100.0], [35.0, 20.0, 100.0]])
    uv = np.array([map_uv_of(site, X) for X in np.r_[roof, ground]])
    dropped = lift_matches(site, uv, mask)
    assert dropped.keep.tolist() == [False] * 3 + [True] * 2 and dropped.n_building == 3 and dropped.n_surface == 0
    lifted = lift_matches(site, uv, mask, surface=SurfaceLift(site))
    assert lifted.keep.all() and lifted.n_building == 0 and lifted.n_surface == 3
    assert np.allclose(lifted.points_world, np.r_[roof, ground], atol=0.3)
    assert np.array_equal(lifted.points_world[3:], dropped.points_world)  # the rest: DEM lifting as before


def test_surface_lift_needs_a_dsm_and_drops_its_nodata():
    with pytest.raises(InputError, match="surface model"):
        SurfaceLift(box_site(with_dsm=False))
    site = box_site()
    site.dsm[:, :40] = np.nan  # west of E = -30: no DSM
    res = lift_matches(site, np.array([map_uv_of(site, [-45.0, 0.0, 100.0]), map_uv_of(site, [0.0, 0.0, 120.0])]),
                       BuildingMask(np.ones((200, 200), bool)), surface=SurfaceLift(site))
    assert res.keep.tolist() == [False, True] and res.n_nodata == 1 and res.n_surface == 1


# --- tree crowns on a surface model (vegetation_lift: dsm) -----------------------------------------
def crown_site(view=VIEW):
    """The box site plus a 15 m domed crown (radius 8 m, centre E, N = 30, -25) on the vegetation layer."""
    site = box_site(view)
    e, n = site.grid.pixel_to_enu(*np.meshgrid(np.arange(200), np.arange(200)))
    d = np.hypot(e - 30.0, n + 25.0) / 8.0
    crown = d < 1.0
    site.dsm = np.where(crown, 100.0 + 5.0 + 10.0 * np.sqrt(np.clip(1.0 - d ** 2, 0.0, 1.0)), site.dsm).astype(np.float32)
    site.vegetation = crown
    return site


def test_crown_matches_are_lifted_on_the_dsm_where_the_leaning_map_shows_them():
    site = crown_site()
    # the top, and a point on the sensor's side (south-south-west) of the crown
    crown = np.array([[30.0, -25.0, 115.0], [29.0, -29.0, 105.0 + 10.0 * np.sqrt(1.0 - 17.0 / 64.0)]])
    roof, ground = np.array([[5.0, 9.0, 120.0]]), np.array([[-30.0, -30.0, 100.0]])
    uv = np.array([map_uv_of(site, X) for X in np.r_[crown, roof, ground]])
    assert BuildingMask(site.vegetation)(uv[:2]).all()  # both lean 4.4-4.9 m, still within the crown's footprint
    buildings = BuildingMask(site.buildings, lean_px=lean_px(site.satellite_view, 25.0, 0.5))
    vegetation = BuildingMask(site.vegetation)
    dropped = lift_matches(site, uv, buildings, vegetation, SurfaceLift(site))  # building_lift: dsm only
    assert dropped.keep.tolist() == [False, False, True, True] and dropped.n_vegetation == 2 and dropped.n_surface == 1
    both = lift_matches(site, uv, buildings, vegetation, SurfaceLift(site), ("buildings", "vegetation"))
    assert both.keep.all() and both.n_vegetation == 0 and both.n_building == 0 and both.n_surface == 3
    assert np.allclose(both.points_world, np.r_[crown, roof, ground], atol=0.3)
    only = lift_matches(site, uv, buildings, vegetation, SurfaceLift(site), ("vegetation",))
    assert only.keep.tolist() == [True, True, False, True] and only.n_building == 1 and only.n_vegetation == 0
    # on the DEM, the crown's top would land 15 m low and 4.9 m off: the error the mask exists for
    dem_point = site.lift_pixels(*uv[0])
    assert abs(dem_point[2] - 100.0) < 1e-6 and np.hypot(*(dem_point[:2] - crown[0, :2])) > 4.5
    with pytest.raises(ValueError, match="surface_layers"):
        lift_matches(site, uv, buildings, vegetation, SurfaceLift(site), ("trees",))


def test_localizer_lifts_crowns_on_the_dsm_only_when_asked(camera):
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.frontend.localizer import Localizer, LocalizerConfig

    site = crown_site()
    assert Localizer(site, camera, {"matcher": "sift"}).scene.surface is None
    for config, layers in (({"vegetation_lift": "dsm"}, ("vegetation",)),
                           ({"vegetation_lift": "dsm", "building_lift": "dsm"}, ("buildings", "vegetation")),
                           ({"building_lift": "dsm"}, ("buildings",))):
        scene = Localizer(site, camera, {"matcher": "sift", **config}).scene
        assert isinstance(scene.surface, SurfaceLift) and scene.surface_layers == layers
    with pytest.raises(InputError, match="dsm.tif"):
        Localizer(box_site(with_dsm=False), camera, {"matcher": "sift", "vegetation_lift": "dsm"})
    with pytest.raises(ConfigError, match="vegetation_mask"):
        LocalizerConfig.from_mapping({"vegetation_lift": "dsm", "vegetation_mask": False})
