"""Fixtures of the front-end tests: a self-made NAIP-textured world and the simulator's tiny world."""

from __future__ import annotations

import numpy as np
import pytest

from tests.frontend.helpers import naip_path
from tests.frontend.synthetic import SimCamera, make_world, read_naip


@pytest.fixture(scope="session")
def naip_2015() -> np.ndarray:
    return read_naip(naip_path("m_4709963_se_14_1_20150926.tif"), (100, 500, 150, 650))


@pytest.fixture(scope="session")
def naip_2020() -> np.ndarray:
    return read_naip(naip_path("m_4709963_se_14_1_20200831.tif"), (100, 500, 150, 650))


@pytest.fixture(scope="session")
def relief_world(naip_2015):
    """NAIP 2015 at 5 m/px (2.5 x 2 km), 30 m relief, no buildings."""
    return make_world(naip_2015, gsd=5.0, relief_m=30.0, n_buildings=0)


@pytest.fixture(scope="session")
def building_world(naip_2015):
    """The same map with 40 box buildings 25-60 m tall on the DSM (and in the OSM mask)."""
    return make_world(naip_2015, gsd=5.0, relief_m=30.0, n_buildings=40, building_h=(25.0, 60.0), seed=3)


@pytest.fixture(scope="session")
def camera() -> SimCamera:
    return SimCamera(320, 240, 260.0)


@pytest.fixture(scope="session")
def tiny_world(tiny_simulation):
    """The simulator's ``tiny`` preset, simulated once per session: (site, flight)."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.site import load_site

    flight_dir = next((tiny_simulation / "flights").iterdir())
    flight = load_flight(flight_dir)
    return load_site(flight.site_path), flight
