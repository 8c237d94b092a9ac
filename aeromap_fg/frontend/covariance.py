"""Pose covariance from the reprojection Jacobian, and its transport from camera to body.

Convention (``aeromap_fg.types``): 6x6 in GTSAM Pose3 tangent order ``[rx, ry, rz, tx,
ty, tz]`` for a right perturbation ``T_true = T_est * Exp(xi)``.  For the camera pose
``T_world_camera`` perturbed on the right, a world point's camera coordinates move as
``p_c' = Exp(-xi) p_c`` so ``d p_c / d[w, v] = [ [p_c]_x , -I ]``.
"""

from __future__ import annotations

import gtsam
import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    v = np.asarray(v, np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def reprojection_residuals_and_jacobian(
    T_world_camera: np.ndarray, points_world: np.ndarray, pixels: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residuals (N, 2) = projection - pixels, Jacobian (N, 2, 6) w.r.t. the right
    perturbation of ``T_world_camera``, and the depths (N,).

    ``pixels`` are ideal (undistorted) pinhole pixels.  Keep ``points_world`` and the
    pose translation small (centre them) for conditioning.
    """
    R = T_world_camera[:3, :3]
    t = T_world_camera[:3, 3]
    p_c = (points_world - t) @ R  # R^T (X - t) for each row
    z = p_c[:, 2]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    s = K[0, 1]
    x, y = p_c[:, 0] / z, p_c[:, 1] / z
    proj = np.stack([fx * x + s * y + cx, fy * y + cy], axis=1)
    residuals = proj - pixels
    # d(u, v)/d p_c
    J_proj = np.zeros((len(z), 2, 3))
    J_proj[:, 0, 0] = fx / z
    J_proj[:, 0, 1] = s / z
    J_proj[:, 0, 2] = -(fx * x + s * y) / z
    J_proj[:, 1, 1] = fy / z
    J_proj[:, 1, 2] = -fy * y / z
    J_pose = np.concatenate([skew(p_c), np.broadcast_to(-np.eye(3), (len(z), 3, 3))], axis=2)  # (N, 3, 6)
    return residuals, J_proj @ J_pose, z


def truncation_corrected_sigma(sigma_hat: float, gate_px: float | None) -> float:
    """Undo the bias of a residual scale measured only on points with |r| <= gate.

    For isotropic 2D Gaussian residuals truncated at radius R,
    ``E[|r|^2 | |r| < R] = 2 sigma^2 g(a)`` with ``a = R^2 / (2 sigma^2)`` and
    ``g(a) = 1 - a e^-a / (1 - e^-a)``; solve ``sigma^2 = sigma_hat^2 / g`` by fixed point
    (the correction is capped at x2 in variance where the gate is too tight to tell).
    """
    if not gate_px or sigma_hat <= 0:
        return sigma_hat
    var = sigma_hat**2
    for _ in range(20):
        a = gate_px**2 / (2 * var)
        g = 1.0 - a * np.exp(-a) / max(-np.expm1(-a), 1e-300)
        var_new = sigma_hat**2 / max(g, 0.5)
        if abs(var_new - var) < 1e-9 * var:
            break
        var = var_new
    return float(np.sqrt(var))


def covariance_from_jacobian(
    J: np.ndarray, residuals: np.ndarray, min_sigma_px: float = 0.0, gate_px: float | None = None
) -> tuple[np.ndarray, float]:
    """``sigma^2 (J^T J)^-1`` with ``sigma^2 = |r|^2 / (m - 6)`` (the residual scale).

    ``J`` is (m, 6), ``residuals`` (m,).  ``gate_px``: the inlier threshold the residuals
    were selected with (its truncation bias is corrected); ``min_sigma_px`` floors sigma
    (matcher localisation noise is never below a fraction of a pixel).  Returns (cov, sigma).
    """
    J = np.asarray(J, np.float64).reshape(-1, 6)
    r = np.asarray(residuals, np.float64).reshape(-1)
    dof = max(len(r) - 6, 1)
    sigma = truncation_corrected_sigma(float(np.sqrt(r @ r / dof)), gate_px)
    sigma = max(sigma, float(min_sigma_px))
    info = J.T @ J
    cov = sigma**2 * np.linalg.pinv(info, rcond=1e-12, hermitian=True)
    return 0.5 * (cov + cov.T), sigma


def adjoint(T: np.ndarray) -> np.ndarray:
    """GTSAM's 6x6 adjoint of a pose, [rotation, translation] order."""
    return np.asarray(gtsam.Pose3(np.asarray(T, np.float64)).AdjointMap())


def camera_to_body_covariance(cov_camera: np.ndarray, T_body_camera: np.ndarray) -> np.ndarray:
    """Covariance of ``T_world_body = T_world_camera * T_camera_body`` (both right-perturbed).

    ``T_wc Exp(xi_c) = T_wb Exp(xi_b) T_bc``  =>  ``xi_b = Ad(T_bc) xi_c``.
    """
    A = adjoint(T_body_camera)
    cov = A @ cov_camera @ A.T
    return 0.5 * (cov + cov.T)


def pose_error_xi(T_est: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    """Tangent error ``xi = Log(T_est^-1 T_true)`` (so ``T_true = T_est Exp(xi)``)."""
    return np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(T_est).between(gtsam.Pose3(T_true))))


def nees(T_est: np.ndarray, T_true: np.ndarray, cov: np.ndarray) -> float:
    """Normalised estimation error squared of a pose (expected value 6 when consistent)."""
    xi = pose_error_xi(T_est, T_true)
    return float(xi @ np.linalg.solve(cov, xi))
