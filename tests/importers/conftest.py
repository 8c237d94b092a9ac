"""Fixtures of the importer tests: a small flat-ish site (fast), and the simulator's tiny world (once per session)."""

from __future__ import annotations

import numpy as np
import pytest

ORIGIN = (47.3769, 8.5417)
GEOID_N = 47.3  # a plausible geoid separation for the tests' orthometric altitudes


def make_site(path, *, vertical=None, ground=450.0):
    """A 400 m site on a gentle slope (DEM ellipsoidal: ground + 0.01 E + 0.02 N), textured with noise."""
    from aeromap_fg.geo.frame import SiteFrame
    from aeromap_fg.site import MapGrid, write_site

    grid = MapGrid(200, 200, 2.0, -200.0, 200.0)
    rng = np.random.default_rng(0)
    sat = rng.integers(0, 255, (200, 200, 3), dtype=np.uint8)
    e, n = grid.pixel_to_enu(*np.meshgrid(np.arange(200), np.arange(200)))
    dem = (ground + 0.01 * e + 0.02 * n).astype(np.float32)
    return write_site(path, name=path.name, frame=SiteFrame(ORIGIN[0], ORIGIN[1], ground), grid=grid, satellite=sat, dem=dem,
                      buildings=np.zeros((200, 200), bool), provenance={"generator": "tests/importers"}, vertical=vertical)  # fmt: skip


@pytest.fixture(scope="session")
def small_site(tmp_path_factory):
    return make_site(tmp_path_factory.mktemp("sites") / "small")


@pytest.fixture(scope="session")
def orthometric_site(tmp_path_factory):
    """Same site, its DEM made from an orthometric one with N = GEOID_N (site.yaml vertical)."""
    return make_site(tmp_path_factory.mktemp("sites") / "ortho", vertical={"input": "orthometric", "geoid_separation_m": GEOID_N})


@pytest.fixture(scope="session")
def tiny_world(tiny_simulation):
    """The simulator's ``tiny`` preset (the session's one simulation): (site dir, flight dir)."""
    return tiny_simulation / "sites" / "tiny_site", tiny_simulation / "flights" / "tiny_flight"


@pytest.fixture(scope="session")
def tiny_localized(tiny_world):
    """The tiny flight localized as simulated (default front end, sift, seed 0), once for the photo
    and video importer tests that compare an imported copy with it: (site, config, measurements)."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.site import load_site
    from aeromap_fg.stages.localize import frontend_config, localize_flight

    site_dir, flight = tiny_world
    site, config = load_site(site_dir), frontend_config("default", {"matcher": "sift"})
    return site, config, localize_flight(site, load_flight(flight), config, seed=0, progress=False)


def rotation_error_deg(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle (deg) of Ra^T Rb per pose."""
    from scipy.spatial.transform import Rotation

    return np.degrees(Rotation.from_matrix(np.swapaxes(Ra, -1, -2) @ Rb).magnitude())
