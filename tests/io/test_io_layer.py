"""The I/O layer: one reader and one writer per format, one covariance check, run directories."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.io.covariance import check_covariance, read_covariances, write_covariances
from aeromap_fg.io.odometry import read_covariance_sidecar, write_odometry
from aeromap_fg.io.rundir import copy_run_dir, read_run_info, read_run_outputs, write_run_dir
from aeromap_fg.io.trajectory import Trajectory, detect_format, read_trajectory, read_tum, write_tum
from aeromap_fg.lie import R_to_quat_xyzw, exp_se3
from aeromap_fg.types import OdometryStep


def _poses(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([exp_se3(rng.normal(size=6) * [0.3, 0.3, 1, 50, 50, 10]) for _ in range(n)])


def test_one_covariance_check_for_every_reader():
    good = np.diag([1e-4, 1e-4, 1e-3, 4.0, 4.0, 9.0])
    assert np.array_equal(check_covariance(good, "x"), good)
    nudged = good.copy()
    nudged[0, 3] = 1e-7 * 9.0  # asymmetry below 1e-6 of the largest entry: rounding in a text file
    assert np.allclose(check_covariance(nudged, "x"), check_covariance(nudged, "x").T)
    skew = good.copy()
    skew[0, 3] = 1e-4 * 9.0
    with pytest.raises(InputError, match="where: covariance is not symmetric"):
        check_covariance(skew, "where")
    singular = np.diag([0.0, 1e-4, 1e-3, 4.0, 4.0, 9.0])
    with pytest.raises(InputError, match="not positive definite"):
        check_covariance(singular, "x")
    assert np.array_equal(check_covariance(singular, "x", semidefinite=True), singular)
    with pytest.raises(InputError, match="not positive semi-definite"):
        check_covariance(np.diag([-1e-3, 1, 1, 1, 1, 1]), "x", semidefinite=True)
    with pytest.raises(InputError, match="finite 6x6"):
        check_covariance(np.eye(5), "x")


def test_covariance_csv_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 6, 6))
    covs = A @ A.transpose(0, 2, 1) + np.eye(6) * 1e-3
    t = np.array([0.1, 1.0 / 3.0, 2.5, 10.0])
    path = write_covariances(tmp_path / "c.csv", t, covs)
    assert path.read_text().splitlines()[0] == "t," + ",".join(f"cov_{i}{j}" for i in range(6) for j in range(6))
    t2, c2 = read_covariances(path)
    assert np.array_equal(t2, t) and np.array_equal(c2, 0.5 * (covs + covs.transpose(0, 2, 1)))
    lines = path.read_text().splitlines()
    bad = lines[:2] + [lines[2].replace(lines[2].split(",")[1], "-5", 1)]  # cov_00 < 0
    (tmp_path / "bad.csv").write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match=r"bad\.csv:3: covariance is not positive definite"):
        read_covariances(tmp_path / "bad.csv")


def test_odometry_sidecar_round_trip(tmp_path):
    poses = _poses(4)
    steps = [OdometryStep(float(i), float(i + 1), np.linalg.inv(poses[i]) @ poses[i + 1], np.eye(6) * (i + 1) * 1e-3)
             for i in range(3)]
    tum, side = write_odometry(tmp_path / "odom.tum", steps, poses[0])
    assert side.name == "odom.cov.csv" and side.read_bytes().count(b"\r\n") == 4  # csv's own line ends, as before
    tf, tt, covs = read_covariance_sidecar(side)
    assert np.array_equal(tf, [0, 1, 2]) and np.array_equal(tt, [1, 2, 3]) and np.allclose(covs[2], np.eye(6) * 3e-3)
    assert np.allclose(read_tum(tum).poses, poses, atol=1e-5)


def test_every_trajectory_format_through_one_reader(tmp_path):
    poses = _poses(5, seed=2)
    t = np.arange(5) * 0.5 + 100.0
    write_tum(tmp_path / "a.tum", t, poses)
    kitti = tmp_path / "a.txt"
    kitti.write_text("".join(" ".join(f"{v:.12g}" for v in T[:3].reshape(12)) + "\n" for T in poses))
    euroc = tmp_path / "data.csv"
    rows = [[*T[:3, 3], *np.roll(R_to_quat_xyzw(T[:3, :3]), 1)] for T in poses]  # EuRoC: qw first
    euroc.write_text("#timestamp,p_x,p_y,p_z,q_w,q_x,q_y,q_z\n" + "".join(
        f"{int(round(ti * 1e9))}," + ",".join(repr(float(v)) for v in row) + "\n" for ti, row in zip(t, rows)))
    assert [detect_format(p) for p in (tmp_path / "a.tum", kitti, euroc)] == ["tum", "kitti", "euroc"]
    for path, stamps in ((tmp_path / "a.tum", t), (kitti, np.arange(5.0)), (euroc, t)):
        traj = read_trajectory(path, "auto")
        assert np.allclose(traj.timestamps, stamps) and np.allclose(traj.poses, poses, atol=1e-5), path
    assert np.allclose(read_trajectory(kitti, "kitti", rate=10.0).timestamps, np.arange(5) / 10.0)
    with pytest.raises(InputError, match="unknown trajectory format"):
        read_trajectory(kitti, "bag")
    lines = kitti.read_text().splitlines()
    (tmp_path / "b.txt").write_text("\n".join(lines[:2] + ["2 0 0 1 0 1 0 2 0 0 1 3"] + lines[3:]) + "\n")
    with pytest.raises(InputError, match=r"b\.txt:3: rotation is not orthonormal"):
        read_trajectory(tmp_path / "b.txt", "kitti")


def test_tum_reader_edge_cases(tmp_path):
    (tmp_path / "rep.tum").write_text("0 0 0 0 0 0 0 1\n0 1 0 0 0 0 0 1\n1 2 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match="not strictly increasing"):
        read_tum(tmp_path / "rep.tum")
    assert len(read_tum(tmp_path / "rep.tum", allow_repeated=True)) == 3  # evo's reading of estimates
    (tmp_path / "back.tum").write_text("1 0 0 0 0 0 0 1\n0 1 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match="go backwards"):
        read_tum(tmp_path / "back.tum", allow_repeated=True)
    (tmp_path / "bom.tum").write_bytes("\ufeff# exported\n0 0 0 0 0 0 0 1\n".encode("utf-8"))
    assert len(read_tum(tmp_path / "bom.tum")) == 1


def _result(n: int = 6):
    poses = _poses(n, seed=5)
    traj = Trajectory(np.arange(n) * 0.1, poses)
    return SimpleNamespace(causal=traj, smoothed=traj, stats={"accepted": 3})


class _Est:
    def causal_covariances(self):
        return np.array([0.0, 0.3]), np.stack([np.eye(6)] * 2)

    def smoothed_covariances(self):
        return None


def test_run_directory_copy_failures_are_one_line_input_errors(tmp_path, monkeypatch):
    """A measurements file that is gone, or a copy the OS refuses, is an InputError naming
    the file, as the other writers give (not an OSError traceback)."""
    gt = write_tum(tmp_path / "gt.tum", np.arange(6) * 0.1, _poses(6, seed=5))
    gone = tmp_path / "gone.csv"
    with pytest.raises(InputError, match=r"measurements not found: .*gone\.csv"):
        write_run_dir(tmp_path / "run1", label="ekf", result=_result(), config={}, inputs={"gt": gt},
                      measurements=gone, copy_measurements=True)
    assert not (tmp_path / "run1").exists()  # atomic: nothing left behind
    m = tmp_path / "m.csv"
    m.write_text("t_capture\n")

    def refuse(src, dst, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(dst))

    monkeypatch.setattr("aeromap_fg.io.rundir.shutil.copyfile", refuse)
    with pytest.raises(InputError, match=r"cannot copy measurements .*m\.csv to .*measurements\.csv: Permission denied"):
        write_run_dir(tmp_path / "run2", label="ekf", result=_result(), config={}, inputs={"gt": gt},
                      measurements=m, copy_measurements=True)


def test_run_directory_round_trip_and_copy(tmp_path):
    gt = write_tum(tmp_path / "flight" / "gt.tum", np.arange(6) * 0.1, _poses(6, seed=5))
    m = tmp_path / "m.csv"
    m.write_text("t_capture\n")
    out = write_run_dir(tmp_path / "runs" / "ekf", label="ekf", result=_result(), estimator=_Est(), config={"a": 1},
                        inputs={"gt": gt, "measurements": m}, gt=gt, measurements=m, copy_measurements=True)
    info = read_run_info(out)
    assert info["gt"] == "../../flight/gt.tum" and info["measurements"] == "measurements.csv"
    assert info["outputs"]["causal_cov"] == "causal_cov.csv" and "smoothed_cov" not in info["outputs"]
    outputs = read_run_outputs(out)
    assert [o.name for o in outputs] == ["causal", "smoothed"]
    assert outputs[0].covariances[0].tolist() == [0.0, 0.3] and outputs[1].covariances is None
    moved = copy_run_dir(out, tmp_path / "elsewhere" / "deep" / "ekf")
    info2 = read_run_info(moved)
    assert (moved / info2["gt"]).resolve() == gt.resolve()
    assert info2["measurements"] == "measurements.csv" and (moved / "measurements.csv").is_file()
    (moved / "run.json").write_text("{")
    with pytest.raises(InputError, match="run.json: not valid JSON"):
        read_run_info(moved)
    (moved / "run.json").write_text(json.dumps({"flight": "x"}))
    with pytest.raises(InputError, match="needs a string 'estimator'"):
        read_run_info(moved)


def test_copy_file_copies_the_bytes_and_names_a_missing_source(tmp_path):
    from aeromap_fg.io.files import copy_file

    (tmp_path / "a.csv").write_bytes(b"t,x\n1,2\n")
    assert copy_file(tmp_path / "a.csv", tmp_path / "b.csv").read_bytes() == b"t,x\n1,2\n"
    with pytest.raises(InputError, match=r"measurements not found: .*gone\.csv"):
        copy_file(tmp_path / "gone.csv", tmp_path / "c.csv", what="measurements")
