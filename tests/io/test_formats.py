"""Round trips and error cases of the shared file formats (TUM, measurements CSV)."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.io.measurements import read_measurements, write_measurements
from aeromap_fg.io.trajectory import read_tum, write_tum
from aeromap_fg.lie import exp_se3
from aeromap_fg.types import PoseMeasurement


def _random_poses(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([exp_se3(rng.normal(size=6) * [0.5, 0.5, 2, 100, 100, 20]) for _ in range(n)])


def test_tum_round_trip(tmp_path):
    poses = _random_poses(20)
    t = np.arange(20) * 0.1 + 1000.0
    write_tum(tmp_path / "a.tum", t, poses, header="test")
    traj = read_tum(tmp_path / "a.tum")
    assert np.allclose(traj.timestamps, t)
    assert np.allclose(traj.poses, poses, atol=1e-6)


def test_tum_rejects_bad_rows(tmp_path):
    (tmp_path / "bad.tum").write_text("0 1 2 3 0 0 0 1\n0 1 2 3 0 0 0 1\n")
    with pytest.raises(InputError, match="strictly increasing"):
        read_tum(tmp_path / "bad.tum")
    (tmp_path / "short.tum").write_text("0 1 2 3 0 0 1\n")
    with pytest.raises(InputError, match="8 TUM columns"):
        read_tum(tmp_path / "short.tum")
    with pytest.raises(InputError, match="not found"):
        read_tum(tmp_path / "missing.tum")


def test_measurements_round_trip_and_failed_rows(tmp_path):
    poses = _random_poses(3, seed=1)
    cov = np.diag([1e-4, 1e-4, 1e-3, 4.0, 4.0, 9.0])
    ms = [
        PoseMeasurement(1.0, poses[0], cov, 1.3, "ok", {"n_raw": 120.0}),
        PoseMeasurement(2.0, poses[1], cov, None, "too_few_matches", {"n_raw": 3.0}),
        PoseMeasurement(3.0, poses[2], cov * 2, 3.4, "ok", {"n_raw": 90.0}),
    ]
    path = write_measurements(tmp_path / "m.csv", ms)
    back = read_measurements(path)
    assert [m.t_capture for m in back] == [1.0, 3.0]
    assert np.allclose(back[0].T_world_body, poses[0], atol=1e-9)
    assert np.allclose(back[1].cov_xi, cov * 2)
    assert back[0].t_arrival == 1.3 and back[0].extras["n_raw"] == 120.0
    everything = read_measurements(path, include_failed=True)
    assert [m.status for m in everything] == ["ok", "too_few_matches", "ok"]


def test_measurements_reject_non_psd_naming_the_row(tmp_path):
    pose = _random_poses(1)[0]
    cov = np.diag([1e-4, 1e-4, 1e-3, 4.0, 4.0, -9.0])
    path = write_measurements(tmp_path / "m.csv", [PoseMeasurement(1.0, pose, np.eye(6)), PoseMeasurement(2.0, pose, cov)])
    with pytest.raises(InputError, match=r"m\.csv:3: covariance is not positive definite"):
        read_measurements(path)


def test_measurement_extras_columns_follow_the_record_order_and_bad_cells_are_one_line(tmp_path):
    from aeromap_fg.types import EXTRA_COLUMNS

    nan_pose, nan_cov = np.full((4, 4), np.nan), np.full((6, 6), np.nan)
    rows = [  # a failed first row with its extras in another order, then an ok row, and a foreign column
        PoseMeasurement(0.0, nan_pose, nan_cov, None, "too_few_matches", {"tile_px": 512, "ms_total": 3.0, "n_raw": 4}),
        PoseMeasurement(1.0, np.eye(4), np.eye(6), None, "ok", {"retrieval_score": 0.5, "n_inliers": 30, "n_raw": 80}),
    ]
    path = write_measurements(tmp_path / "m.csv", rows)
    header = path.read_text().splitlines()[0].split(",")
    ours = [c for c in header if c in EXTRA_COLUMNS]
    assert ours == sorted(ours, key=EXTRA_COLUMNS.index) and set(ours) == {"tile_px", "ms_total", "n_raw", "n_inliers"}
    assert header[-1] == "retrieval_score"  # another front end's column after the record's
    back = read_measurements(path, include_failed=True)
    assert back[0].extras["tile_px"] == 512 and back[1].extras["n_inliers"] == 30
    text = path.read_text().replace(",30,", ",inf,", 1)
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(InputError, match=r"bad.csv:3: an extras column is not a number of its kind") as err:
        read_measurements(tmp_path / "bad.csv")
    assert "\n" not in str(err.value)
