"""The one SE(3)/SO(3) module: 4x4 numpy poses, GTSAM tangent order ``[rx, ry, rz, tx, ty, tz]``,
right perturbations ``T Exp(xi)``; small kernels for the estimators' hot loops."""

from __future__ import annotations

import gtsam
import numpy as np
from scipy.spatial.transform import Rotation, Slerp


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


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def adjoint(T: np.ndarray) -> np.ndarray:
    """Ad(T) for the right-perturbation tangent [rot, trans]: Exp(Ad(T) xi) = T Exp(xi) T^-1."""
    R, t = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = skew(t) @ R
    return A


def adjoint_inv(T: np.ndarray) -> np.ndarray:
    """Ad(T^-1) without forming the inverse: the Jacobian of ``T_a -> T_a @ T`` (right error)."""
    R, t = T[:3, :3], T[:3, 3]
    Rt = R.T
    A = np.zeros((6, 6))
    A[:3, :3] = Rt
    A[3:, 3:] = Rt
    A[3:, :3] = -Rt @ skew(t)
    return A





def logmap_with_jacobian(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Log(T) and d Log(T Exp(d)) / d d at d = 0 (the inverse right Jacobian)."""
    pose = gtsam.Pose3(T)
    return np.asarray(gtsam.Pose3.Logmap(pose)), np.asarray(gtsam.Pose3.LogmapDerivative(pose))


def propagate_cov(P: np.ndarray, inc: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Covariance of T @ inc for right errors: F P F^T + Q with F = Ad(inc^-1)."""
    F = adjoint_inv(inc)
    out = F @ P @ F.T + Q
    return 0.5 * (out + out.T)


def is_rigid(T: np.ndarray, tol: float = 1e-6) -> bool:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return (np.allclose(R.T @ R, np.eye(3), atol=tol) and abs(np.linalg.det(R) - 1.0) < tol
            and np.allclose(T[3], [0, 0, 0, 1], atol=tol))


def orthonormalize(T: np.ndarray) -> np.ndarray:
    """Project the rotation block back onto SO(3) (after long chains of products)."""
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    out = np.array(T, dtype=float)
    out[:3, :3] = R
    return out


def interpolate_poses(times: np.ndarray, poses: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses at ``query`` times (SLERP + linear), and a mask of queries inside the range."""
    times = np.asarray(times, dtype=float)
    query = np.asarray(query, dtype=float)
    inside = (query >= times[0]) & (query <= times[-1])
    out = np.tile(np.eye(4), (len(query), 1, 1))
    if len(times) == 1:
        out[inside] = poses[0]
        return out, inside
    q = query[inside]
    slerp = Slerp(times, Rotation.from_matrix(poses[:, :3, :3]))
    out_in = np.tile(np.eye(4), (len(q), 1, 1))
    out_in[:, :3, :3] = slerp(q).as_matrix()
    for axis in range(3):
        out_in[:, axis, 3] = np.interp(q, times, poses[:, axis, 3])
    out[inside] = out_in
    return out, inside
