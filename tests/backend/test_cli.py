"""CLI round trip: odometry -> fuse (file and ref-odom) -> run directory; calibrate."""

from __future__ import annotations

import json
import math

import numpy as np
import yaml

from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
from aeromap_fg.cli import main
from aeromap_fg.io.measurements import write_measurements
from aeromap_fg.io.trajectory import read_tum, write_tum
from aeromap_fg.types import PoseMeasurement


def _inputs(tmp_path, scale=1.0):
    gt = survey_flight(duration_s=60.0, rate_hz=10.0, leg_m=300.0, turn_radius_m=40.0)
    gt_path = write_tum(tmp_path / "gt.tum", gt.timestamps, gt.poses)
    meas = simulate_measurements(gt, sigma_pos_m=3.0 * math.sqrt(scale), sigma_rot_deg=1.0 * math.sqrt(scale),
                                 delay_s=(0.1, 0.5), seed=4, start_s=0.3)
    # the front end reports a covariance `scale` times too small
    meas = [PoseMeasurement(m.t_capture, m.T_world_body, m.cov_xi / scale, m.t_arrival, m.status, m.extras) for m in meas]
    meas.insert(3, PoseMeasurement(meas[3].t_capture, np.full((4, 4), np.nan), np.full((6, 6), np.nan), None, "pnp_failed"))
    m_path = write_measurements(tmp_path / "M.csv", meas)
    return gt, gt_path, m_path


def test_odometry_then_fuse_round_trip(tmp_path, capsys):
    gt, gt_path, m_path = _inputs(tmp_path)
    assert main(["odometry", "ref-odom", "--gt", str(gt_path), "--seed", "2", "--out", str(tmp_path / "odom.tum")]) == 0
    assert (tmp_path / "odom.cov.csv").is_file()
    runs = {}
    for est in ["ekf", "fixed-lag", "isam2"]:
        out = tmp_path / f"run_{est}"
        args = ["fuse", "--odometry", "file", "--odom", str(tmp_path / "odom.tum"), "--gt", str(gt_path),
                "--measurements", str(m_path), "--estimator", est, "--out", str(out)]
        if est == "fixed-lag":
            args += ["--lag", "2.0", "--config", "robust"]
        assert main(args) == 0
        for name in ["causal.tum", "smoothed.tum", "stats.json", "config.yaml", "run.json", "causal_cov.csv"]:
            assert (out / name).is_file(), name
        info = json.loads((out / "run.json").read_text())
        assert info["estimator"] == est and info["flight"] is None
        assert (out / info["gt"]).resolve() == gt_path.resolve()
        assert len(info["inputs"]) == 4 and all(len(v["sha256"]) == 64 for v in info["inputs"].values())
        stats = json.loads((out / "stats.json").read_text())
        assert stats["accepted"] > 45 and stats["received"] == 60
        assert {"mean", "p95", "max"} <= set(stats["update_ms"])
        assert 0.3 < stats["nees"]["causal"]["anees"] < 3.0
        causal = read_tum(out / "causal.tum")
        assert len(causal) == len(gt)
        runs[est] = np.linalg.norm(causal.positions - gt.positions, axis=1).mean()
        cov = np.loadtxt(out / "causal_cov.csv", delimiter=",", skiprows=1)
        assert cov.shape[1] == 37 and len(cov) >= 55 and np.all(cov[:, 1] > 0)
        assert "smoothed_cov" in info["outputs"]
        assert 0.3 < stats["nees"]["smoothed"]["anees"] < 3.0
        cfg = yaml.safe_load((out / "config.yaml").read_text())
        assert cfg["estimator"] == est
    assert yaml.safe_load((tmp_path / "run_fixed-lag" / "config.yaml").read_text())["backend"]["fixed_lag"]["lag_s"] == 2.0
    assert max(runs.values()) < 3.0
    # ekf: smoothed is the causal output
    a, b = read_tum(tmp_path / "run_ekf" / "causal.tum"), read_tum(tmp_path / "run_ekf" / "smoothed.tum")
    assert np.allclose(a.poses, b.poses)
    # ref-odom straight from the reference, same seed -> the same odometry, same result
    out = tmp_path / "run_ref"
    assert main(["fuse", "--odometry", "ref-odom", "--gt", str(gt_path), "--seed", "2", "--measurements", str(m_path),
                 "--estimator", "ekf", "--out", str(out)]) == 0
    assert np.allclose(read_tum(out / "causal.tum").positions, a.positions, atol=2e-3)


def test_cli_errors_are_one_line(tmp_path, capsys):
    gt, gt_path, m_path = _inputs(tmp_path)
    assert main(["fuse", "--odometry", "ref-odom", "--measurements", str(m_path), "--estimator", "ekf", "--out", str(tmp_path / "x")]) == 1
    assert "needs --gt" in capsys.readouterr().err
    assert main(["fuse", "--odometry", "ref-odom", "--gt", str(gt_path), "--measurements", str(m_path),
                 "--estimator", "nope", "--out", str(tmp_path / "x")]) == 1
    assert "unknown estimator" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    lines = m_path.read_text().splitlines()
    cells = lines[2].split(",")
    cells[10] = "nan"
    lines[2] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    assert main(["fuse", "--odometry", "ref-odom", "--gt", str(gt_path), "--measurements", str(bad),
                 "--estimator", "ekf", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert "bad.csv:3" in err and len(err.strip().splitlines()) == 1


def test_calibrate_recovers_the_covariance_factor(tmp_path, capsys):
    gt, gt_path, m_path = _inputs(tmp_path, scale=4.0)
    out = tmp_path / "calib.yaml"
    assert main(["calibrate", "--measurements", str(m_path), "--gt", str(gt_path), "--out", str(out)]) == 0
    fit = json.loads(capsys.readouterr().out)
    assert 2.5 < fit["cov_scale"] < 6.0 and fit["anees_before"] > 2.5 and 0.6 < fit["anees_after"] < 1.5
    preset = yaml.safe_load(out.read_text())
    assert abs(preset["measurement"]["cov_scale"] - fit["cov_scale"]) < 1e-5
    # the preset is directly usable by fuse and makes the EKF consistent again
    res = {}
    for cfg in [None, str(out)]:
        run_dir = tmp_path / ("cal" if cfg else "raw")
        args = ["fuse", "--odometry", "ref-odom", "--gt", str(gt_path), "--measurements", str(m_path),
                "--estimator", "ekf", "--out", str(run_dir)] + (["--config", cfg] if cfg else [])
        assert main(args) == 0
        res[bool(cfg)] = json.loads((run_dir / "stats.json").read_text())
    assert res[True]["accepted"] > res[False]["accepted"]
