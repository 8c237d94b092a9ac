"""Small SE(3) kernels on 4x4 arrays for the hot loops (GTSAM tangent order [rot, trans])."""

from __future__ import annotations

import gtsam
import numpy as np
from scipy.spatial.transform import Rotation, Slerp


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


def inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    Rt = T[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ T[:3, 3]
    return out


def expmap(xi: np.ndarray) -> np.ndarray:
    return gtsam.Pose3.Expmap(np.asarray(xi, dtype=float)).matrix()


def logmap(T: np.ndarray) -> np.ndarray:
    return np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(T)))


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
