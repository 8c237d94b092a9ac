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
