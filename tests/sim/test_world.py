"""World generation: reproducibility, OSM completeness, buildings and the site-extent check."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import ndimage

from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.sim.config import SiteConfig, sim_config_from_dict
from aeromap_fg.sim.simulate import build_world, simulate
from aeromap_fg.site import load_site

SMALL = {"name": "s", "size_m": [300.0, 300.0], "gsd_m": 1.0, "layout": {"urban_fraction": 0.5, "water_fraction": 0.0}}


def _site(**kw):
    d = dict(SMALL)
    d.update(kw)
    return sim_config_from_dict({"sites": [d]}).sites[0]


def test_same_seed_same_world_other_seed_other_world():
    a, b, c = build_world(_site(), 3), build_world(_site(), 3), build_world(_site(), 4)
    assert np.array_equal(a.dsm, b.dsm) and np.array_equal(a.landcover, b.landcover)
    assert [p.polygon.wkt for p in a.buildings] == [p.polygon.wkt for p in b.buildings]
    assert not np.array_equal(a.dsm, c.dsm)


def test_buildings_and_heights():
    w = build_world(_site(layout={"urban_fraction": 0.6, "water_fraction": 0.0, "urban_height_m": [6.0, 15.0, 40.0]}), 1)
    assert len(w.buildings) > 10
    h = np.array([b.height_m for b in w.buildings])
    assert h.min() >= 2.0 and h.max() <= 40.0 + 1e-6
    roof = w.building_id >= 0
    # the DSM rises above the DEM by the roof heights; elsewhere only trees do
    assert np.all(w.dsm[roof] - w.dem[roof] >= 0.5)
    ground = ~roof & (w.tree_height == 0)
    assert np.allclose(w.dsm[ground], w.dem[ground])


@pytest.mark.parametrize("completeness", [0.5, 0.9])
def test_osm_completeness_is_what_the_config_asked(completeness):
    w = build_world(_site(osm={"completeness": completeness, "offset_sigma_m": 1.0}), 5)
    n = len(w.buildings)
    assert len(w.osm_footprints) == round(completeness * n)
    # footprints are shifted copies of the true ones (offset ~ sigma), never invented
    shifts = [np.hypot(*(np.asarray(o.centroid.coords[0]) - np.asarray(w.buildings[k].polygon.centroid.coords[0])))
              for o, k in zip(w.osm_footprints, w.osm_source)]
    assert 0.2 < np.mean(shifts) < 3.0


def test_osm_layer_written_to_site(tiny_sim):
    site = load_site(tiny_sim.sites["tiny_site"])
    sim = site.metadata["simulated"]
    assert len(site.footprints) == sim["n_osm"]
    assert sim["n_osm"] == round(0.8 * sim["n_buildings"])
    truth = json.loads((site.path / "truth" / "buildings.geojson").read_text())["features"]
    assert len(truth) == sim["n_buildings"]
    assert sum(f["properties"]["osm_index"] is not None for f in truth) == sim["n_osm"]
    # the site's building mask is the OSM layer: it misses some true roofs
    import cv2

    bid = cv2.imread(str(site.path / "truth" / "building_id.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    true_roof = bid >= 0
    covered = site.buildings[true_roof].mean()
    assert 0.6 < covered < 0.97


def _cfg(tmp_flight):
    return {
        "name": "edge", "seed": 1, "camera": {"width": 160, "height": 120},
        "sites": [dict(SMALL, size_m=[400.0, 400.0])],
        "flights": [tmp_flight],
    }


def test_flight_leaving_the_site_is_an_error(tmp_path):
    flight = {"name": "out", "site": "s", "pattern": "waypoints", "waypoints": [[0.0, 0.0], [150.0, 20.0], [260.0, 40.0]],
              "altitude_agl_m": [60.0, 60.0], "frame_rate_hz": 1.0}
    with pytest.raises(InputError, match="leaves the site extent"):
        simulate(_cfg(flight), tmp_path / "o", progress=False)
    assert not (tmp_path / "o" / "flights" / "out").exists()
    # close to the edge: the position is inside but the camera footprint is not
    flight["waypoints"] = [[0.0, 0.0], [120.0, 0.0], [175.0, 0.0]]
    with pytest.raises(InputError, match="footprint leaves the site extent"):
        simulate(_cfg(flight), tmp_path / "o2", progress=False)


def test_site_too_small_for_the_altitude_is_a_config_error(tmp_path):
    flight = {"name": "high", "site": "s", "pattern": "spline", "length_m": 300.0, "altitude_agl_m": [250.0, 300.0]}
    with pytest.raises(ConfigError, match="too small"):
        simulate(_cfg(flight), tmp_path / "o", progress=False)


def test_config_errors():
    with pytest.raises(ConfigError, match="unknown site"):
        sim_config_from_dict({"sites": [SMALL], "flights": [{"name": "f", "site": "nope"}]})
    with pytest.raises(ConfigError, match="unknown keys"):
        sim_config_from_dict({"sites": [dict(SMALL, colour="red")]})
    with pytest.raises(ConfigError, match="off_nadir"):
        sim_config_from_dict({"sites": [SMALL], "flights": [{"name": "f", "site": "s", "off_nadir_deg": 45}]})
    assert isinstance(_site(), SiteConfig)


def test_presets_parse():
    from aeromap_fg.sim import load_sim_config

    for name in ("tiny", "default", "terra3d"):
        cfg = load_sim_config(name)
        assert cfg.sites and cfg.flights
    t3 = load_sim_config("terra3d")
    assert len(t3.sites) == 8 and len(t3.flights) == 20
    assert 50_000 <= sum(f.length_m for f in t3.flights) <= 60_000


@pytest.fixture(scope="module")
def coarse_world():
    return build_world(_site(size_m=[1200.0, 1200.0], gsd_m=2.0), 2)


@pytest.mark.parametrize("pattern", ["spline", "loop", "lawnmower"])
def test_flight_patterns_have_the_asked_length_and_stay_inside(pattern, coarse_world):
    from aeromap_fg.sim.config import CameraConfig, FlightConfig
    from aeromap_fg.sim.simulate import check_inside_site, make_camera, plan_flight

    w = coarse_world
    cam = make_camera(CameraConfig(width=160, height=120))
    f = FlightConfig(name="p", site="s", pattern=pattern, length_m=1500.0, altitude_agl_m=(60.0, 100.0), heading_deg=30.0)
    path = plan_flight(w, cam, f, 0, 30.0)
    assert 1300 < path.length_m < 1650
    check_inside_site(w, cam, path, np.arange(0, len(path.t), 15), "p")
    # heading changes: the track turns through more than a right angle somewhere
    v = np.diff(path.T_world_body[:, :2, 3], axis=0)
    yaw = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    assert np.ptp(yaw) > np.pi / 2
    speed = np.linalg.norm(v, axis=1) * 30.0
    assert speed.min() > 4.0 and speed.max() < 16.0


def test_roof_furniture_only_on_flat_roofs_at_the_asked_density():
    w = build_world(_site(layout={"urban_fraction": 0.7, "water_fraction": 0.0, "roof_detail_per_100m2": 3.0}), 2)
    on = w.roof_detail != 1.0
    flat = np.isin(w.building_id, [k for k, b in enumerate(w.buildings) if b.roof == "flat"])
    assert on.any() and not (on & ~flat).any()  # never off a flat roof
    # items are dark (vents) or bright (HVAC, skylights), never a no-op
    assert set(np.unique(w.roof_detail[on] < 1.0)) == {False, True}
    assert np.all((w.roof_detail[on] <= 0.7) | (w.roof_detail[on] >= 1.25))
    # at most the asked count (roof area x density / 100): items that do not fit a roof are
    # dropped and touching ones merge, but most are there
    expected = 3.0 * flat.sum() * w.gsd**2 / 100
    n_items = ndimage.label(on)[1]
    assert 0.3 * expected < n_items <= expected
    # texture only: the DSM does not see it, and without furniture the rest of the world is the same
    plain = build_world(_site(layout={"urban_fraction": 0.7, "water_fraction": 0.0, "roof_detail_per_100m2": 0.0}), 2)
    assert np.array_equal(plain.dsm, w.dsm) and np.all(plain.roof_detail == 1.0)
