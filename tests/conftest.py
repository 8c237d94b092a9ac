"""Shared fixtures: the real data sets in ../shared/data (skipped with a reason when absent, never in CI)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = Path(os.environ.get("AEROMAP_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


def shared_path(*parts: str) -> Path:
    """Path inside ../shared/data; skips the test when missing (fails under CI=true)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        reason = f"real test data not found at {path} (set AEROMAP_SHARED_DATA)"
        if os.environ.get("CI"):
            pytest.fail(f"{reason}; CI must have ../shared/data")
        pytest.skip(reason)
    return path


@pytest.fixture
def shared_data() -> Path:
    return shared_path()


@pytest.fixture(scope="session")
def rasters(tmp_path_factory):
    """A 120 x 120 m satellite (random texture) and flat DEM at 500 m, UTM 32N, 1 m/px."""
    import numpy as np
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import from_origin

    d = tmp_path_factory.mktemp("rasters")
    x0, y0 = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(8.0, 47.0)
    prof = dict(driver="GTiff", width=120, height=120, crs="EPSG:32632", transform=from_origin(x0 - 60, y0 + 60, 1.0, 1.0))
    with rasterio.open(d / "sat.tif", "w", count=3, dtype="uint8", **prof) as dst:
        dst.write(np.random.default_rng(0).integers(0, 255, (3, 120, 120), dtype=np.uint8))
    with rasterio.open(d / "dem.tif", "w", count=1, dtype="float32", **prof) as dst:
        dst.write(np.full((1, 120, 120), 500.0, np.float32))
    return d


@pytest.fixture(scope="session")
def tiny_simulation(tmp_path_factory) -> Path:
    """The simulator's ``tiny`` preset, simulated once per session (read-only: copy it to change it)."""
    from aeromap_fg.cli import main

    out = tmp_path_factory.mktemp("tiny_simulation")
    assert main(["simulate", "--config", "tiny", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="session")
def tiny_world_seed0(tmp_path_factory) -> tuple[Path, dict]:
    """The ``tiny`` preset at seed 0 (the demo's, sweeps' and paper tables' default) as the
    simulate stage writes it, cache marker included, once per session: ``(root, paths)`` with
    the world in ``root / "world"``. Read-only: copy ``root / "world"`` into an output
    directory's ``world/`` and the stage reuses it instead of simulating again."""
    from aeromap_fg.stages.simulate import main as simulate_world

    root = tmp_path_factory.mktemp("tiny_world_seed0")
    return root, simulate_world("tiny", root / "world", seed=0, progress=False)
