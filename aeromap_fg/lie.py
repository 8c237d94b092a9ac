"""SE(3)/SO(3) helpers on 4x4 numpy arrays, consistent with GTSAM's Pose3 conventions."""

from __future__ import annotations

import gtsam
import numpy as np
from scipy.spatial.transform import Rotation


def to_pose3(T: np.ndarray) -> gtsam.Pose3:
    """4x4 homogeneous matrix -> gtsam.Pose3."""
    return gtsam.Pose3(np.asarray(T, dtype=float))


def from_pose3(pose: gtsam.Pose3) -> np.ndarray:
    """gtsam.Pose3 -> 4x4 homogeneous matrix."""
    return np.asarray(pose.matrix(), dtype=float)


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Build a 4x4 pose from a 3x3 rotation and a 3-vector translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    R, t = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ t)


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """Exponential map of a tangent vector ``[rx, ry, rz, tx, ty, tz]`` (GTSAM order)."""
    return from_pose3(gtsam.Pose3.Expmap(np.asarray(xi, dtype=float)))


def log_se3(T: np.ndarray) -> np.ndarray:
    """Logarithm of a pose as ``[rx, ry, rz, tx, ty, tz]`` (GTSAM order)."""
    return np.asarray(gtsam.Pose3.Logmap(to_pose3(T)), dtype=float)


def quat_xyzw_to_R(q: np.ndarray) -> np.ndarray:
    """Quaternion(s) ``[qx, qy, qz, qw]`` -> rotation matrix (matrices)."""
    return Rotation.from_quat(np.asarray(q, dtype=float)).as_matrix()


def R_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (matrices) -> quaternion(s) ``[qx, qy, qz, qw]`` with qw >= 0."""
    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    q = np.where(q[..., 3:4] < 0, -q, q)
    return q


def poses_from_tum_rows(rows: np.ndarray) -> np.ndarray:
    """(N, 7) ``x y z qx qy qz qw`` -> (N, 4, 4) poses."""
    rows = np.atleast_2d(rows)
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = quat_xyzw_to_R(rows[:, 3:7])
    T[:, :3, 3] = rows[:, :3]
    return T


def tum_rows_from_poses(T: np.ndarray) -> np.ndarray:
    """(N, 4, 4) poses -> (N, 7) ``x y z qx qy qz qw``."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    return np.hstack([T[:, :3, 3], R_to_quat_xyzw(T[:, :3, :3])])
