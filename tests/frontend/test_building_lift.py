"""``building_lift: dsm``: matches on buildings lifted on the site's surface model instead of dropped."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.frontend.localizer import Localizer, LocalizerConfig
from tests.frontend.test_localizer import make_frames, run


@pytest.fixture(scope="module")
def dsm_world(building_world):
    """The box-building world whose site also carries its DSM (a true orthophoto: no lean)."""
    site, dsm = building_world
    with_dsm = copy.copy(site)
    with_dsm.dsm = dsm
    return with_dsm, dsm


@pytest.fixture(scope="module")
def dsm_frames(dsm_world, camera):
    return make_frames(dsm_world, camera, seed=1)


def test_roof_matches_are_lifted_on_the_dsm_not_dropped(dsm_world, camera, dsm_frames):
    dropped, err_drop = run(dsm_world, camera, dsm_frames, osm_dilate_m=0.0)
    lifted, err_dsm = run(dsm_world, camera, dsm_frames, osm_dilate_m=0.0, building_lift="dsm")
    kept_drop = np.array([m.extras["n_masked"] for m in dropped])
    kept_dsm = np.array([m.extras["n_masked"] for m in lifted])
    raw = np.array([m.extras["n_raw"] for m in lifted])
    assert np.all(kept_dsm >= kept_drop) and kept_dsm.sum() > kept_drop.sum()
    assert np.all(kept_dsm == raw)  # every building match lands on a roof of the DSM
    assert np.all(err_dsm < 3.0), err_dsm
    # roofs put where they are: no worse than dropping them
    assert np.mean(err_dsm) <= np.mean(err_drop) + 0.5, (err_dsm, err_drop)


def test_dsm_mode_needs_a_surface_model_and_the_mask(building_world, camera):
    site, _ = building_world
    assert site.dsm is None
    with pytest.raises(InputError, match="dsm.tif"):
        Localizer(site, camera, {"matcher": "sift", "building_lift": "dsm"})
    with pytest.raises(ConfigError, match="osm_mask"):
        LocalizerConfig.from_mapping({"building_lift": "dsm", "osm_mask": False})
    with pytest.raises(ConfigError, match="building_lift"):
        LocalizerConfig.from_mapping({"building_lift": "roof"})


# --- a leaning map: the orthophoto seen off nadir, roofs displaced away from the sensor -------------
VIEW = {"off_nadir_deg": 18.0, "azimuth_deg": 200.0}  # the terra3d dense core's map view


@pytest.fixture(scope="module")
def leaning_world(building_world):
    """The box-building world whose map is an off-nadir orthophoto on the bare earth (the simulator's
    ``render_orthophoto``: roofs 25-60 m tall lean 8-19 m away from the sensor, sensor-facing facades
    show), with its DSM and view.  The frames (``dsm_frames``) see the roofs where they are."""
    from aeromap_fg.sim.orthophoto import render_orthophoto
    from aeromap_fg.sim.render import SurfaceShader

    site, dsm = building_world
    g = site.grid
    shader = SurfaceShader(site.satellite, (g.gsd_m, g.e_min, g.n_max), dem=site.dem)
    leaning = copy.copy(site)
    leaning.satellite = render_orthophoto(dsm, site.dem, shader, VIEW["off_nadir_deg"], VIEW["azimuth_deg"])
    leaning.metadata = {**site.metadata, "satellite_view": dict(VIEW)}
    leaning.dsm = dsm
    leaning._samplers = {}  # a shallow copy shares the tile samplers, which hold the map they were made from
    return leaning, dsm, site.satellite


def test_roof_matches_on_a_leaning_map_are_lifted_where_the_roofs_are(leaning_world, camera, dsm_frames):
    site, dsm, _ = leaning_world
    lifted, err = run((site, dsm), camera, dsm_frames, osm_dilate_m=0.0, building_lift="dsm")
    assert [m.status for m in lifted] == ["ok"] * len(lifted)
    assert np.all(err < 3.0), err
    # the same DSM lift without the map's view (straight down from each map pixel): roof pixels
    # put 8-19 m from where the roof is, so fewer of the kept matches are PnP inliers
    straight = copy.copy(site)
    straight.metadata = {k: v for k, v in site.metadata.items() if k != "satellite_view"}  # same map, same samplers
    naive, err_naive = run((straight, dsm), camera, dsm_frames, osm_dilate_m=0.0, building_lift="dsm")
    share = lambda out: sum(m.extras["n_inliers"] for m in out if m.status == "ok") / sum(m.extras["n_masked"] for m in out)
    assert share(lifted) > share(naive), (share(lifted), share(naive), err, err_naive)
