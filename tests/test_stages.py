"""The stage API: the CLI and the library run the same stage, so their outputs agree."""

from __future__ import annotations

import json

import numpy as np

from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
from aeromap_fg.cli import main
from aeromap_fg.io.measurements import write_measurements
from aeromap_fg.io.trajectory import read_tum, write_tum
from aeromap_fg.stages import fuse, odometry


def test_fuse_cli_and_stage_write_the_same_run_with_update_markers(tmp_path):
    gt = survey_flight(duration_s=40.0, rate_hz=10.0, leg_m=200.0, turn_radius_m=40.0)
    gt_path = write_tum(tmp_path / "gt.tum", gt.timestamps, gt.poses)
    meas = simulate_measurements(gt, rate_hz=1.0, sigma_pos_m=3.0, seed=2, delay_s=(0.1, 0.3))
    far = meas[10]
    meas[10] = type(far)(far.t_capture, far.T_world_body @ np.diag([1, 1, 1, 1.0]) + np.array(
        [[0, 0, 0, 400.0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]), far.cov_xi, far.t_arrival, far.status, far.extras)
    m_path = write_measurements(tmp_path / "M.csv", meas)

    assert main(["fuse", "--odometry", "ref-odom", "--gt", str(gt_path), "--seed", "1", "--measurements", str(m_path),
                 "--estimator", "ekf", "--out", str(tmp_path / "cli")]) == 0
    steps = odometry.open_source("ref-odom", gt=gt_path, seed=1).steps()
    fuse.main("ekf", m_path, steps, tmp_path / "lib", gt_path=gt_path)

    stats = {k: json.loads((tmp_path / k / "stats.json").read_text()) for k in ("cli", "lib")}
    updates = stats["cli"]["updates"]
    assert updates == stats["lib"]["updates"]
    assert far.t_capture in updates["rejected"] and len(updates["accepted"]) >= len(meas) - 6
    a, b = read_tum(tmp_path / "cli" / "causal.tum"), read_tum(tmp_path / "lib" / "causal.tum")
    assert np.array_equal(a.poses, b.poses)
    info = json.loads((tmp_path / "cli" / "run.json").read_text())
    assert info["estimator"] == "ekf" and "measurements" in info["inputs"]
