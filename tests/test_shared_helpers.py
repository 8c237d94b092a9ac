"""The helpers that one piece of code now serves several callers with (issue 15: duplicates)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from aeromap_fg.config import parse_yaml, read_yaml_mapping
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.evaluation.metrics import error_statistics, success_statistics
from aeromap_fg.geo.frame import WGS84_CRS, SiteFrame, reproject_geometry


def test_read_yaml_mapping_errors_name_the_file(tmp_path):
    (tmp_path / "empty.yaml").write_text("")
    assert read_yaml_mapping(tmp_path / "empty.yaml") == {}
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(InputError, match="top level must be a mapping"):
        read_yaml_mapping(tmp_path / "list.yaml", InputError)
    (tmp_path / "bad.yaml").write_text("a: [1\n")
    with pytest.raises(ConfigError, match="bad.yaml: invalid YAML"):
        parse_yaml(tmp_path / "bad.yaml")


def test_success_statistics_keys_and_values():
    errors = np.array([1.0, 2.0, 60.0, 3.0])
    got = success_statistics(errors, 50.0)
    assert list(got) == ["success_m", "n_success", "success_rate", "ape", "ape_successful"]
    assert got["n_success"] == 3 and got["success_rate"] == 0.75
    assert got["ape_successful"] == error_statistics(np.array([1.0, 2.0, 3.0]))


def test_reproject_geometry_round_trip():
    frame = SiteFrame.from_dict({"lat": 47.0, "lon": 8.0, "h": 400.0})
    square = shapely.box(-10.0, -20.0, 30.0, 40.0)
    lonlat = reproject_geometry(square, frame.crs, WGS84_CRS, decimals=11)
    assert np.allclose(np.asarray(lonlat.exterior.coords), np.round(np.asarray(lonlat.exterior.coords), 11))
    back = reproject_geometry(lonlat, WGS84_CRS, frame.crs)
    assert np.allclose(np.asarray(back.exterior.coords), np.asarray(square.exterior.coords), atol=1e-4)


def test_block_rows_split_deep_blocks():
    from aeromap_fg.sim.world import _block_rows

    long_a, rows, lo, hi = _block_rows((0.0, 100.0, 0.0, 50.0), 36)
    assert long_a and (lo, hi) == (0.0, 100.0) and rows == [(0.0, 25.0), (25.0, 50.0)]
    long_a, rows, lo, hi = _block_rows((0.0, 30.0, 10.0, 90.0), 40)
    assert not long_a and (lo, hi) == (10.0, 90.0) and rows == [(0.0, 30.0)]


def test_paper_tables_trajectory_rows():
    from aeromap_fg.benchmarks.paper_tables import render_markdown

    traj = {"ekf": {"success_rate": 0.97, "ape_successful": {"mean": 4.2, "p95": 20.1},
                    "rpe": {"100": {"mean": 3.3}, "500": None, "1000": {"mean": 9.0}}},
            "odo": {"success_rate": 0.1, "ape_successful": None, "rpe": {}}}
    text = render_markdown({"trajectory": traj, "flights": [1, 2], "total_km": 3.0, "single_frame": {}}, 60)
    assert "| ekf | 97.00 | 4.20 | 20.10 | 3.30 | – | 9.00 |\n| odo | 10.00 | – | – | – | – | – |\n" in text
