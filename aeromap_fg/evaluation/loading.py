"""Reading trajectories in TUM, KITTI and EuRoC formats and associating them in time.

TUM files go through the package's validating reader (:func:`aeromap_fg.io.trajectory.read_tum`);
KITTI pose files and EuRoC ground-truth CSVs through evo's ``file_interface`` readers, so
numbers match evo's command line tools. KITTI files carry no timestamps: their poses get
the frame index as timestamp (or the times of a ``times.txt`` file), which makes
association by timestamp the same as association by index.

Association follows evo's ``sync.associate_trajectories`` (nearest timestamp within
``max_diff``, searched from the shorter trajectory) but returns the matched *indices*
as well, so per-pose data such as covariances can follow the poses.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.trajectory import Trajectory, read_tum

logger = logging.getLogger(__name__)

FORMATS = ("tum", "kitti", "euroc")


def _check_poses(path: Path, poses: np.ndarray) -> None:
    if not np.all(np.isfinite(poses)):
        bad = int(np.nonzero(~np.isfinite(poses).all(axis=(1, 2)))[0][0])
        raise InputError(f"{path}: non-finite value in pose {bad}")


def read_kitti(path: str | Path, times: str | Path | None = None) -> Trajectory:
    """Read a KITTI pose file (12 numbers per line); timestamps = frame index or ``times``."""
    from evo.tools import file_interface

    path = Path(path)
    if not path.is_file():
        raise InputError(f"trajectory file not found: {path}")
    try:
        evo_path = file_interface.read_kitti_poses_file(str(path))
    except file_interface.FileInterfaceException as exc:
        raise InputError(f"{path}: {exc}") from None
    poses = np.asarray(evo_path.poses_se3, dtype=float)
    _check_poses(path, poses)
    if times is None:
        stamps = np.arange(len(poses), dtype=float)
    else:
        stamps = read_times(times)
        if len(stamps) != len(poses):
            raise InputError(f"{times}: {len(stamps)} timestamps for {len(poses)} poses in {path}")
    return Trajectory(timestamps=stamps, poses=poses)


def read_times(path: str | Path) -> np.ndarray:
    """Read a KITTI ``times.txt`` (one timestamp per line, strictly increasing)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"timestamps file not found: {path}")
    try:
        stamps = np.loadtxt(path, dtype=float, comments="#", ndmin=1)
    except ValueError as exc:
        raise InputError(f"{path}: not a list of timestamps ({exc})") from None
    if stamps.ndim != 1 or not np.all(np.isfinite(stamps)) or np.any(np.diff(stamps) <= 0):
        raise InputError(f"{path}: timestamps must be one finite, strictly increasing value per line")
    return stamps


def read_euroc(path: str | Path) -> Trajectory:
    """Read an EuRoC MAV ``state_groundtruth_estimate0/data.csv`` (ns timestamps)."""
    from evo.tools import file_interface

    path = Path(path)
    if not path.is_file():
        raise InputError(f"trajectory file not found: {path}")
    try:
        evo_traj = file_interface.read_euroc_csv_trajectory(str(path))
    except file_interface.FileInterfaceException as exc:
        raise InputError(f"{path}: {exc}") from None
    stamps = np.asarray(evo_traj.timestamps, dtype=float)
    poses = np.asarray(evo_traj.poses_se3, dtype=float)
    _check_poses(path, poses)
    bad = np.nonzero(np.diff(stamps) <= 0)[0]
    if bad.size:
        raise InputError(f"{path}: timestamps not strictly increasing at row {bad[0] + 1}")
    return Trajectory(timestamps=stamps, poses=poses)


def load_trajectory(path: str | Path, fmt: str = "tum", *, role: str = "estimate",
                    times: str | Path | None = None) -> Trajectory:
    """Read a trajectory file of format ``tum``, ``kitti`` or ``euroc``.

    As in evo's ``evo_ape euroc``, the EuRoC format applies to the ground truth only
    (``role="gt"``); estimates of EuRoC sequences are TUM files.
    """
    if fmt not in FORMATS:
        raise InputError(f"unknown trajectory format {fmt!r} (choose from {', '.join(FORMATS)})")
    if fmt == "kitti":
        return read_kitti(path, times=times)
    if fmt == "euroc" and role == "gt":
        return read_euroc(path)
    return read_tum_for_evaluation(path)


def read_tum_for_evaluation(path: str | Path) -> Trajectory:
    """A TUM file as evo reads it: repeated timestamps are allowed (with a warning).

    Real estimators do write the same timestamp twice (evo's own EuRoC example does);
    evo associates each such pose, and so do we, so the numbers stay evo's. Timestamps
    that go backwards are an error.
    """
    try:
        return read_tum(path)
    except InputError as exc:
        if "not strictly increasing" not in str(exc):
            raise
    from evo.tools import file_interface

    evo_traj = file_interface.read_tum_trajectory_file(str(path))
    stamps = np.asarray(evo_traj.timestamps, dtype=float)
    back = np.nonzero(np.diff(stamps) < 0)[0]
    if back.size:
        raise InputError(f"{path}: timestamps go backwards at pose {back[0] + 1} (t={stamps[back[0] + 1]})")
    logger.warning("%s: %d repeated timestamps; each pose is associated as evo does",
                   path, int(np.sum(np.diff(stamps) == 0)))
    return Trajectory(timestamps=stamps, poses=np.asarray(evo_traj.poses_se3, dtype=float))


@dataclass(frozen=True)
class Association:
    """Matched pose indices: ``gt`` poses ``gt_ids`` correspond to estimate poses ``est_ids``."""

    gt_ids: np.ndarray
    est_ids: np.ndarray

    def __len__(self) -> int:
        return len(self.gt_ids)


def associate(gt: Trajectory, est: Trajectory, max_diff: float = 0.01, offset: float = 0.0,
              name: str = "estimate") -> Association:
    """Match poses by nearest timestamp exactly as evo's ``associate_trajectories`` does.

    ``offset`` is added to the estimate's timestamps. Raises InputError when no pair of
    timestamps lies within ``max_diff`` seconds.
    """
    from evo.core import sync

    # evo iterates over the shorter trajectory and searches the longer one; do the same
    # so that ties and duplicates resolve identically.
    est_longer = len(est) > len(gt)
    if est_longer:
        ids_short, ids_long = sync.matching_time_indices(gt.timestamps, est.timestamps, max_diff, offset)
        gt_ids, est_ids = ids_short, ids_long
    else:
        ids_short, ids_long = sync.matching_time_indices(est.timestamps, gt.timestamps, max_diff, -offset)
        est_ids, gt_ids = ids_short, ids_long
    if len(gt_ids) == 0:
        raise InputError(
            f"{name}: no timestamps within {max_diff} s of the ground truth's "
            f"(estimate {est.timestamps[0]:.3f}..{est.timestamps[-1]:.3f} s, "
            f"ground truth {gt.timestamps[0]:.3f}..{gt.timestamps[-1]:.3f} s)"
        )
    return Association(gt_ids=np.asarray(gt_ids, dtype=int), est_ids=np.asarray(est_ids, dtype=int))


def read_covariances(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a pose-covariance CSV: header ``t,cov_00,...,cov_55``; returns (t (N,), cov (N,6,6)).

    Covariances are in the package's tangent order ``[rx, ry, rz, tx, ty, tz]`` for a
    right perturbation (see docs/formats.md).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"covariance file not found: {path}")
    with path.open() as fh:
        header = fh.readline().strip().split(",")
    expected = ["t"] + [f"cov_{i}{j}" for i in range(6) for j in range(6)]
    if [h.strip() for h in header[:37]] != expected:
        raise InputError(f"{path}: expected a header 't,cov_00,...,cov_55'")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, usecols=range(37))
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None
    if not np.all(np.isfinite(data)):
        raise InputError(f"{path}: non-finite covariance value")
    return data[:, 0], data[:, 1:].reshape(-1, 6, 6)


def write_covariances(path: str | Path, timestamps: np.ndarray, covariances: np.ndarray) -> Path:
    """Write per-pose 6x6 covariances as the CSV :func:`read_covariances` reads."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    covariances = np.asarray(covariances, dtype=float).reshape(-1, 36)
    header = ",".join(["t"] + [f"cov_{i}{j}" for i in range(6) for j in range(6)])
    np.savetxt(path, np.column_stack([np.asarray(timestamps, dtype=float), covariances]),
               delimiter=",", header=header, comments="", fmt="%.10g")
    return path
