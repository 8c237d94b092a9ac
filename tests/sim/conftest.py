"""One tiny simulation shared by the simulator tests: the session's (tests/conftest.py)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def tiny_sim(tiny_simulation):
    """The ``tiny`` preset at its own seed as a SimulationResult (read-only): the same directories
    ``simulate("tiny", out)`` writes, simulated once per session for every test that needs them."""
    from aeromap_fg.sim.simulate import SimulationResult

    return SimulationResult(out_dir=tiny_simulation,
                            sites={p.name: p for p in sorted((tiny_simulation / "sites").iterdir())},
                            flights={p.name: p for p in sorted((tiny_simulation / "flights").iterdir())})
