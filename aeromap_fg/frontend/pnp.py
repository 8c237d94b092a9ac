"""Robust absolute camera pose from 2D-3D matches: RANSAC-PnP, LM refinement, covariance.

Solvers (``solver=``): ``opencv-sqpnp`` (``cv2.solvePnPRansac`` with SQPnP),
``opencv-usac`` (OpenCV's USAC/MAGSAC++ PnP), ``opencv-ap3p`` and ``pycolmap`` (COLMAP's
LO-RANSAC P3P).  ``python -m aeromap_fg.benchmarks.single_frame solvers`` measures them (synthetic nadir scenes,
150 points, 1 px noise, 100 trials per outlier ratio): all four are equally accurate and
consistent (mean NEES 5.8-6.6) up to 60% outliers; at 80-85% outliers OpenCV's SQPnP
RANSAC takes 1.4-2 s and fails 3/100, AP3P takes 0.2-0.7 s, USAC 50-60 ms and pycolmap
33-90 ms with no failures; pycolmap is the fastest up to 80% outliers, hence the default.  World coordinates are hundreds to
thousands of metres, so the 3D points are centred before solving and the pose is moved
back afterwards.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from aeromap_fg.errors import ConfigError
from aeromap_fg.frontend.covariance import covariance_from_jacobian, reprojection_residuals_and_jacobian
from aeromap_fg.lie import exp_se3, inv_T, make_T

SOLVERS = ("opencv-sqpnp", "opencv-usac", "opencv-ap3p", "pycolmap")
DEFAULT_SOLVER = "pycolmap"


@dataclass(frozen=True)
class PnPResult:
    """Camera pose ``T_world_camera`` with its right-perturbation covariance (GTSAM order)."""

    T_world_camera: np.ndarray
    cov_camera: np.ndarray  # 6x6, [rx, ry, rz, tx, ty, tz]
    inliers: np.ndarray  # (N,) bool over the input correspondences
    rmse_px: float  # reprojection RMSE on the inliers after refinement
    sigma_px: float  # residual scale used for the covariance
    solver: str

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


@dataclass(frozen=True)
class PnPSettings:
    """How RANSAC-PnP runs and when it gives up (pixels are UAV image pixels)."""

    solver: str = DEFAULT_SOLVER  # one of SOLVERS
    threshold_px: float = 4.0  # RANSAC inlier threshold; also the covariance's residual gate
    confidence: float = 0.999  # RANSAC stopping confidence
    max_iters: int = 10000  # RANSAC trials at most
    min_inliers: int = 6  # fewer inliers, before or after refinement: no pose
    min_sigma_px: float = 0.3  # floor of the residual scale the covariance is built from
    seed: int = 0  # RANSAC's random seed (runs are reproducible)
    refine: bool = True  # LM on the inliers, inliers re-selected, then plain least squares


def undistort_pixels(pixels: np.ndarray, K: np.ndarray, dist: np.ndarray | None) -> np.ndarray:
    """Distorted pixels -> ideal pinhole pixels of the same K (identity when dist is zero)."""
    pixels = np.asarray(pixels, np.float64).reshape(-1, 2)
    if dist is None or not np.any(np.asarray(dist, np.float64)):
        return pixels
    out = cv2.undistortPoints(pixels.reshape(-1, 1, 2), K, np.asarray(dist, np.float64), P=K)
    return out.reshape(-1, 2)


def _pose_from_rvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    R, _ = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))
    return inv_T(make_T(R, np.asarray(tvec, np.float64).reshape(3)))  # T_world_camera


def _ransac(solver: str, X: np.ndarray, px: np.ndarray, K: np.ndarray, threshold_px: float, confidence: float, max_iters: int, seed: int):
    """Minimal-solver RANSAC -> (T_world_camera or None, inlier mask)."""
    n = len(X)
    none = (None, np.zeros(n, bool))
    if solver.startswith("opencv"):
        cv2.setRNGSeed(int(seed))
        try:
            if solver == "opencv-usac":
                params = cv2.UsacParams()
                params.threshold = float(threshold_px)
                params.confidence = float(confidence)
                params.maxIterations = int(max_iters)
                params.sampler = cv2.SAMPLING_UNIFORM
                params.score = cv2.SCORE_METHOD_MAGSAC
                params.loMethod = cv2.LOCAL_OPTIM_SIGMA
                ok, _, rvec, tvec, inl = cv2.solvePnPRansac(X, px, K, None, params=params)
            else:
                flags = cv2.SOLVEPNP_SQPNP if solver == "opencv-sqpnp" else cv2.SOLVEPNP_AP3P
                ok, rvec, tvec, inl = cv2.solvePnPRansac(
                    X, px, K, None, iterationsCount=int(max_iters), reprojectionError=float(threshold_px),
                    confidence=float(confidence), flags=flags,
                )
        except cv2.error:
            return none
        if not ok or inl is None or len(inl) == 0:
            return none
        mask = np.zeros(n, bool)
        mask[np.asarray(inl).reshape(-1)] = True
        return _pose_from_rvec(rvec, tvec), mask
    if solver == "pycolmap":
        import pycolmap

        camera = pycolmap.Camera(model="PINHOLE", width=int(2 * K[0, 2] + 1), height=int(2 * K[1, 2] + 1),
                                 params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
        options = pycolmap.AbsolutePoseEstimationOptions()
        options.ransac.max_error = float(threshold_px)
        options.ransac.confidence = float(confidence)
        options.ransac.max_num_trials = int(max_iters)
        options.ransac.random_seed = int(seed)
        result = pycolmap.estimate_absolute_pose(px, X, camera, options)
        if result is None:
            return none
        T_cw = np.eye(4)
        T_cw[:3, :] = np.asarray(result["cam_from_world"].matrix())
        return inv_T(T_cw), np.asarray(result["inlier_mask"], bool).reshape(n)
    raise ConfigError(f"unknown PnP solver {solver!r}; known: {', '.join(SOLVERS)}")


def refine_pose(
    T_world_camera: np.ndarray,
    points: np.ndarray,
    pixels: np.ndarray,
    K: np.ndarray,
    iterations: int = 15,
    huber_px: float | None = 2.0,
) -> np.ndarray:
    """Levenberg-Marquardt on the reprojection error (right perturbation, Huber IRLS)."""
    T = np.asarray(T_world_camera, np.float64)
    lam = 1e-4

    def cost_of(r: np.ndarray) -> tuple[float, np.ndarray]:
        e = np.linalg.norm(r, axis=1)
        if huber_px is None:
            return float(np.sum(e**2)), np.ones(len(e))
        w = np.where(e <= huber_px, 1.0, huber_px / np.maximum(e, 1e-12))
        rho = np.where(e <= huber_px, e**2, 2 * huber_px * e - huber_px**2)
        return float(np.sum(rho)), w

    r, J, _ = reprojection_residuals_and_jacobian(T, points, pixels, K)
    cost, w = cost_of(r)
    for _ in range(iterations):
        Jf = J.reshape(-1, 6)
        wf = np.repeat(w, 2)
        A = Jf.T @ (wf[:, None] * Jf)
        g = Jf.T @ (wf * r.reshape(-1))
        improved = False
        for _ in range(8):
            try:
                delta = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-9), g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            T_new = T @ exp_se3(delta)
            r_new, J_new, z_new = reprojection_residuals_and_jacobian(T_new, points, pixels, K)
            cost_new, w_new = cost_of(r_new)
            if np.all(z_new > 0) and cost_new <= cost:
                T, r, J, cost, w = T_new, r_new, J_new, cost_new, w_new
                lam = max(lam / 10, 1e-9)
                improved = True
                break
            lam *= 10
        if not improved or np.linalg.norm(delta) < 1e-10:
            break
    return T


def solve_pnp(
    pixels: np.ndarray,
    points_world: np.ndarray,
    K: np.ndarray,
    dist: np.ndarray | None = None,
    settings: PnPSettings | None = None,
    **overrides,
) -> PnPResult | None:
    """RANSAC-PnP then LM refinement on the inliers; ``None`` when no pose is found.

    ``pixels`` are raw image pixels (undistorted here with ``dist``); ``points_world``
    are world points in metres (any offset: they are centred internally).  ``settings``
    (default :class:`PnPSettings`) with any field replaced by ``overrides``
    (``solve_pnp(px, X, K, solver="opencv-usac", seed=1)``).
    """
    try:
        settings = dataclasses.replace(settings or PnPSettings(), **overrides)
    except TypeError as exc:
        raise ConfigError(f"solve_pnp: {exc}") from None
    solver, threshold_px, min_inliers, min_sigma_px = settings.solver, settings.threshold_px, settings.min_inliers, settings.min_sigma_px
    if solver not in SOLVERS:
        raise ConfigError(f"unknown PnP solver {solver!r}; known: {', '.join(SOLVERS)}")
    K = np.asarray(K, np.float64)
    px = undistort_pixels(pixels, K, dist)
    X = np.asarray(points_world, np.float64).reshape(-1, 3)
    if len(X) < max(min_inliers, 4):
        return None
    centre = np.median(X, axis=0)
    Xc = np.ascontiguousarray(X - centre)
    T, inliers = _ransac(solver, Xc, np.ascontiguousarray(px), K, threshold_px, settings.confidence, settings.max_iters,
                         settings.seed)
    if T is None or inliers.sum() < min_inliers:
        return None
    if settings.refine:
        T = refine_pose(T, Xc[inliers], px[inliers], K)
        # Re-select inliers with the refined pose (RANSAC's set came from a minimal sample).
        r, _, z = reprojection_residuals_and_jacobian(T, Xc, px, K)
        inliers = (np.linalg.norm(r, axis=1) <= threshold_px) & (z > 0)
        if inliers.sum() < min_inliers:
            return None
        # Plain least squares on the final inliers: the estimate whose covariance
        # sigma^2 (J^T J)^-1 is (a Huber estimate would be less efficient than that).
        T = refine_pose(T, Xc[inliers], px[inliers], K, huber_px=None)
    r, J, z = reprojection_residuals_and_jacobian(T, Xc[inliers], px[inliers], K)
    if not np.all(z > 0):
        return None
    cov, sigma = covariance_from_jacobian(J.reshape(-1, 6), r.reshape(-1), min_sigma_px, gate_px=threshold_px)
    rmse = float(np.sqrt(np.mean(np.sum(r**2, axis=1))))
    T_world = T.copy()
    T_world[:3, 3] += centre
    return PnPResult(T_world, cov, inliers, rmse, sigma, solver)
