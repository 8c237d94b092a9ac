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


@pytest.mark.parametrize("noise_model", ["density", "per_step"])
def test_ref_odom_noise_matches_the_paper_formula(noise_model):
    gt = _constant_turn()
    steps = ref_odometry(gt, seed=7, noise_model=noise_model)
    dT = lie.inv_T(gt.poses[0]) @ gt.poses[1]
    dp, dr = np.linalg.norm(dT[:3, 3]), 0.01  # per step: ~0.8 m chord, 0.01 rad
    scale = math.sqrt(0.1) if noise_model == "density" else 1.0  # 10 Hz: beta per sqrt(s) times sqrt(0.1 s)
    sp = 0.05 * dp + 0.10 * dr + 0.05 * scale
    sr = 0.05 * dr + 0.01 * dp + math.radians(0.5) * scale
    assert np.allclose(increment_sigmas(dT, dt_s=0.1 if noise_model == "density" else None), (sp, sr), rtol=1e-6)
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
    again = ref_odometry(short, seed=7, noise_model=noise_model)
    assert np.array_equal(again[100].T_from_to, steps[100].T_from_to)
    assert not np.allclose(ref_odometry(short, seed=8, noise_model=noise_model)[100].T_from_to, steps[100].T_from_to)


def _hover(duration_s: float, rate_hz: float) -> Trajectory:
    t = np.arange(int(round(duration_s * rate_hz)) + 1) / rate_hz
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 2, 3] = 100.0
    return Trajectory(t, poses)


def _window_drift(steps, window_s: float) -> np.ndarray:
    """Dead-reckoning error (rotation vector [rad], position [m]) of each disjoint window of
    ``window_s`` seconds, started from the truth (a hover: the truth is the identity)."""
    per = int(round(window_s / (steps[0].t_to - steps[0].t_from)))
    out = []
    for k in range(len(steps) // per):
        T = np.eye(4)
        for s in steps[k * per:(k + 1) * per]:
            T = T @ s.T_from_to
        out.append(lie.log_se3(T)[:3].tolist() + T[:3, 3].tolist())
    return np.asarray(out)


def test_density_model_drift_does_not_depend_on_the_rate():
    # Hovering, the paper's motion terms vanish and the drift is the beta terms alone:
    # a random walk of variance beta^2 * T per axis under the density model at any rate.
    window, n_windows = 10.0, 150
    var = {}
    for model in ("density", "per_step"):
        for rate in (10.0, 30.0):
            steps = ref_odometry(_hover(window * n_windows, rate), seed=int(rate), noise_model=model)
            d = _window_drift(steps, window)
            var[model, rate] = (d[:, :3].var(axis=0).mean(), d[:, 3:].var(axis=0).mean())
    n = 3 * n_windows  # 3 axes per window, independent
    tol = 5 * math.sqrt(2 / n)  # 5 relative standard errors of a sample variance
    theory = (math.radians(0.5) ** 2 * window, 0.05**2 * window)
    for rate in (10.0, 30.0):
        for got, want in zip(var["density", rate], theory):
            assert abs(got / want - 1) < tol
    for k in range(2):  # rate-consistent under density, sqrt(3) apart in sigma under per_step
        assert abs(var["density", 30.0][k] / var["density", 10.0][k] - 1) < 2 * tol
        assert abs(var["per_step", 30.0][k] / var["per_step", 10.0][k] - 3) < 3 * 2 * tol


def _old_ref_odometry(reference: Trajectory, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The model as it was before the density option (beta per step), written out again."""
    rng = np.random.default_rng(seed)
    t, P = reference.timestamps, reference.poses
    noise = rng.standard_normal((len(t) - 1, 6))
    out = []
    for i in range(len(t) - 1):
        dT = lie.inv_T(P[i]) @ P[i + 1]
        dp = float(np.linalg.norm(dT[:3, 3]))
        dr = float(np.linalg.norm(lie.log_se3(dT)[:3]))
        sp, sr = 0.05 * dp + 0.10 * dr + 0.05, 0.05 * dr + 0.01 * dp + math.radians(0.5)
        sig = np.array([sr, sr, sr, sp, sp, sp])
        out.append((dT @ lie.exp_se3(noise[i] * sig), np.diag(sig**2)))
    return out


def test_per_step_option_reproduces_the_old_output_bit_for_bit():
    gt = survey_flight(duration_s=30.0, rate_hz=30.0)
    new = make_odometry("ref-odom", gt=gt, seed=5, noise_model="per_step").steps()
    old = _old_ref_odometry(gt, 5)
    assert len(new) == len(old) == 900
    assert all(np.array_equal(s.T_from_to, T) and np.array_equal(s.cov_xi, C) for s, (T, C) in zip(new, old))
    default = make_odometry("ref-odom", gt=gt, seed=5).steps()
    assert np.allclose(np.sqrt(np.diag(default[0].cov_xi))[3] - 0.05 * np.linalg.norm(
        (lie.inv_T(gt.poses[0]) @ gt.poses[1])[:3, 3]), 0.05 * math.sqrt(1 / 30), atol=1e-3)
    with pytest.raises(ConfigError, match="noise_model"):
        make_odometry("ref-odom", gt=gt, noise_model="per_second")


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
    # the file's model: per step by default (a real estimate's covariance, as orb-vo's), beta per sqrt(s) on request
    sp, sr = increment_sigmas(lie.inv_T(model.trajectory.poses[0]) @ model.trajectory.poses[1])
    assert np.allclose(np.diag(model.steps()[0].cov_xi), [sr**2] * 3 + [sp**2] * 3, rtol=1e-3)
    dt = steps[0].t_to - steps[0].t_from
    dT = lie.inv_T(model.trajectory.poses[0]) @ model.trajectory.poses[1]  # the file's increment, not the truth's
    for name, dt_s in (("density", dt), ("per_step", None)):
        sp, sr = increment_sigmas(dT, dt_s=dt_s)
        got = make_odometry("file", path=tum, noise_model=name).steps()[0].cov_xi
        assert np.allclose(np.diag(got), [sr**2] * 3 + [sp**2] * 3, rtol=1e-3)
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


@pytest.mark.parametrize("noise_model", ["density", "per_step"])
@pytest.mark.parametrize("times", [[0.0, 1.0, 1.0, 2.0], [0.0, 1.0, 0.5, 2.0]])
def test_a_repeated_or_backward_reference_time_is_refused_naming_it(noise_model, times):
    # refused, not a zero-interval step: its zero covariance would be a singular factor downstream
    poses = np.tile(np.eye(4), (4, 1, 1))
    poses[:, 0, 3] = [0.0, 8.0, 8.0, 16.0]
    gt = Trajectory(np.array(times), poses)
    with pytest.raises(InputError, match=rf"not strictly increasing at pose 2 \(t={times[2]} after 1.0\)"):
        make_odometry("ref-odom", gt=gt, noise_model=noise_model).steps()
    # at 2 Hz the resampled reference has distinct times again: the check is on what is used
    assert len(ref_odometry(Trajectory(np.array([0.0, 1.0, 2.0]), poses[[0, 1, 3]]), rate_hz=2.0,
                            noise_model=noise_model)) == 4


def test_the_cli_refuses_a_repeated_time_in_one_line(tmp_path, capsys):
    from aeromap_fg.cli import main

    (tmp_path / "gt.tum").write_text("0 0 0 100 0 0 0 1\n1 8 0 100 0 0 0 1\n1 8 0 100 0 0 0 1\n2 16 0 100 0 0 0 1\n")
    assert main(["odometry", "ref-odom", "--gt", str(tmp_path / "gt.tum"), "--out", str(tmp_path / "o.tum")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not strictly increasing at pose 2" in err
