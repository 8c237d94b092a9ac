"""One tiny simulation shared by the simulator tests (a few seconds)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def tiny_sim(tmp_path_factory):
    from aeromap_fg.sim import simulate

    out = tmp_path_factory.mktemp("sim_tiny")
    return simulate("tiny", out, progress=False)
