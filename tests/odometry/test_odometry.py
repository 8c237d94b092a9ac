"""Odometry sources: ref-odom statistics, file round trip, readers, registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromap_fg import lie
from aeromap_fg.backend.simulate import survey_flight
from aeromap_fg.errors import ConfigError, InputError, PluginError
from aeromap_fg.io.trajectory import Trajectory, write_tum
from aeromap_fg.odometry import increment_sigmas, make_odometry, ref_odometry, write_odometry
from aeromap_fg.odometry.base import OdometrySource, available_odometry, register_odometry
from aeromap_fg.odometry.file import read_trajectory_any
from tests.conftest import shared_path


def _constant_turn(n=8001, rate=10.0, speed=8.0, yaw_rate=0.1):
    t = np.arange(n) / rate
    yaw = yaw_rate * t
    poses = np.tile(np.eye(4), (n, 1, 1))
    c, s = np.cos(yaw), np.sin(yaw)
    poses[:, 0, 0], poses[:, 0, 1], poses[:, 1, 0], poses[:, 1, 1] = c, -s, s, c
    r = speed / yaw_rate
    poses[:, 0, 3], poses[:, 1, 3], poses[:, 2, 3] = r * np.sin(yaw), r * (1 - np.cos(yaw)), 100.0
    return Trajectory(t, poses)


def test_ref_odom_noise_matches_the_paper_formula():
    gt = _constant_turn()
    steps = ref_odometry(gt, seed=7)
    dT = lie.inv_T(gt.poses[0]) @ gt.poses[1]
    dp, dr = np.linalg.norm(dT[:3, 3]), 0.01  # per step: ~0.8 m chord, 0.01 rad
    sp = 0.05 * dp + 0.10 * dr + 0.05
    sr = 0.05 * dr + 0.01 * dp + math.radians(0.5)
    assert np.allclose(increment_sigmas(dT), (sp, sr), rtol=1e-6)
    xi = np.asarray([lie.log_se3(lie.inv_T(lie.inv_T(gt.poses[i]) @ gt.poses[i + 1]) @ s.T_from_to)
                     for i, s in enumerate(steps)])
    cov = np.cov(xi.T)
    expected = np.diag([sr**2] * 3 + [sp**2] * 3)
    n = len(xi)
    # sample variances within 5 standard errors (sqrt(2/n) relative), covariances ~0
    assert np.allclose(np.diag(cov), np.diag(expected), rtol=5 * math.sqrt(2 / n))
    off = cov - np.diag(np.diag(cov))
    assert np.abs(off).max() < 5 * sp * sp / math.sqrt(n)
    assert np.allclose(xi.mean(axis=0), 0, atol=5 * sp / math.sqrt(n))
    assert np.allclose(steps[0].cov_xi, expected)
    # seeded: same seed same noise, other seed other noise
    short = Trajectory(gt.timestamps[:200], gt.poses[:200])
    again = ref_odometry(short, seed=7)
    assert np.array_equal(again[100].T_from_to, steps[100].T_from_to)
    assert not np.allclose(ref_odometry(short, seed=8)[100].T_from_to, steps[100].T_from_to)


def test_ref_odom_resamples_to_the_requested_rate():
    gt = survey_flight(duration_s=20.0, rate_hz=10.0)
    steps = make_odometry("ref-odom", gt=gt, rate=30.0, seed=1).steps()
    assert len(steps) == 600 and np.allclose([s.t_to - s.t_from for s in steps], 1 / 30)


def test_file_source_round_trips_increments_and_covariances(tmp_path):
    gt = survey_flight(duration_s=20.0, rate_hz=10.0)
    steps = ref_odometry(gt, seed=3)
    tum, side = write_odometry(tmp_path / "odom.tum", steps, gt.poses[0])
    assert side.name == "odom.cov.csv"
    src = make_odometry("file", path=tum)
    assert src.noise == "sidecar"
    back = src.steps()
    assert len(back) == len(steps)
    for a, b in zip(steps[::37], back[::37]):
        assert abs(a.t_from - b.t_from) < 1e-6 and np.allclose(a.cov_xi, b.cov_xi)
        assert np.allclose(a.T_from_to, b.T_from_to, atol=2e-5)
    fixed = make_odometry("file", path=tum, noise="fixed", sigma_pos_m=0.2, sigma_rot_deg=1.0).steps()
    assert np.allclose(np.diag(fixed[0].cov_xi), [math.radians(1) ** 2] * 3 + [0.04] * 3)
    side.unlink()
    model = make_odometry("file", path=tum)
    assert model.noise == "ref-odom"
    with pytest.raises(InputError, match="sidecar not found"):
        make_odometry("file", path=tum, noise="sidecar")


def test_file_source_reads_kitti_and_euroc():
    base = shared_path("trajectories")
    kitti = read_trajectory_any(base / "KITTI_00_gt.txt", times=base / "KITTI_00_gt_times.txt")
    assert len(kitti) == 4541 and abs(np.linalg.norm(np.diff(kitti.positions, axis=0), axis=1).sum() - 3724.2) < 1.0
    with pytest.raises(ConfigError, match="KITTI"):
        read_trajectory_any(base / "KITTI_00_gt.txt")
    euroc = make_odometry("file", path=base / "V102_groundtruth.csv", noise="fixed").steps()
    assert len(euroc) > 10000 and all(s.t_to > s.t_from for s in euroc[:100])


def test_bad_odometry_files(tmp_path):
    bad = tmp_path / "bad.tum"
    bad.write_text("0 0 0 0 0 0 0 1\n0 1 0 0 0 0 0 1\n")
    with pytest.raises(InputError):
        make_odometry("file", path=bad)
    with pytest.raises(InputError, match="not found"):
        make_odometry("file", path=tmp_path / "none.tum")
    write_tum(tmp_path / "ok.tum", np.array([0.0, 1.0, 2.0]), np.tile(np.eye(4), (3, 1, 1)))
    (tmp_path / "ok.cov.csv").write_text("t_from,t_to\n")
    with pytest.raises(InputError, match="sidecar"):
        make_odometry("file", path=tmp_path / "ok.tum").steps()


def test_registry_accepts_a_plug_in():
    @register_odometry("test-still")
    class Still(OdometrySource):
        def __init__(self, n: int = 3):
            self.n = n

        def steps(self):
            from aeromap_fg.types import OdometryStep

            return [OdometryStep(float(i), float(i + 1), np.eye(4), np.eye(6) * 1e-4) for i in range(self.n)]

    assert "test-still" in available_odometry() and {"ref-odom", "file"} <= set(available_odometry())
    assert len(make_odometry("test-still", n=5).steps()) == 5
    with pytest.raises(PluginError, match="unknown odometry source"):
        make_odometry("nope")
    with pytest.raises(ConfigError):
        make_odometry("test-still", m=1)
