"""Consistency of estimates against a reference: NEES / ANEES, and the PnP covariance calibration."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.optimize import brentq
from scipy.stats import chi2

from aeromap_fg import lie
from aeromap_fg.backend.config import MeasurementNoise
from aeromap_fg.errors import InputError
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.types import PoseMeasurement


def pose_errors(T_est: np.ndarray, T_ref: np.ndarray) -> np.ndarray:
    """Right-perturbation errors ``xi = Log(T_est^-1 T_ref)`` (N, 6), [rot, trans]."""
    return np.asarray([lie.log_se3(lie.inv_T(a) @ b) for a, b in zip(T_est, T_ref)]).reshape(-1, 6)


def nees(errors: np.ndarray, covs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(6-DoF NEES, position NEES) per sample: ``e^T P^-1 e``."""
    errors = np.asarray(errors, dtype=float).reshape(-1, 6)
    covs = np.asarray(covs, dtype=float).reshape(-1, 6, 6)
    full = np.einsum("ni,ni->n", errors, np.linalg.solve(covs, errors[:, :, None])[:, :, 0])
    p = errors[:, 3:]
    pos = np.einsum("ni,ni->n", p, np.linalg.solve(covs[:, 3:, 3:], p[:, :, None])[:, :, 0])
    return full, pos


def _reference_at(gt: Trajectory, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``gt`` at ``times`` and the mask of those inside it: its own samples when every time
    is one of them (estimates at the odometry times: no SLERP over the whole reference,
    half a second on a long flight), else SLERP-interpolated."""
    t = gt.timestamps
    times = np.asarray(times, dtype=float)
    idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    # an absolute tolerance: a relative one is seconds wide at epoch times (1.7e9 s), and float64
    # still resolves 0.3 microseconds there
    if len(t) and np.all(np.abs(t[idx] - times) <= 1e-6):
        return gt.poses[idx], np.ones(len(times), dtype=bool)
    return lie.interpolate_poses(t, gt.poses, times)


def nees_summary(times: np.ndarray, poses: np.ndarray, covs: np.ndarray, gt: Trajectory) -> dict | None:
    """ANEES (mean NEES / dof) of estimates with covariances against ``gt`` (SLERP-interpolated
    where the times are not the reference's own)."""
    ref, inside = _reference_at(gt, times)
    if not np.any(inside):
        return None
    e = pose_errors(poses[inside], ref[inside])
    full, pos = nees(e, covs[inside])
    return {
        "n": int(inside.sum()),
        "anees": float(full.mean() / 6.0),
        "anees_position": float(pos.mean() / 3.0),
        "nees_median": float(np.median(full)),
        "nees_p95": float(np.percentile(full, 95)),
        "fraction_in_chi2_95": float(np.mean(full < chi2.ppf(0.95, 6))),
    }


def fit_covariance_scale(measurements: Sequence[PoseMeasurement], gt: Trajectory, floor_rot_deg: float = 0.0,
                         floor_pos_m: float = 0.0, outlier_nees: float | None = None) -> dict:
    """Calibration factor ``c`` so that ``R = c * cov + diag(floor)`` is consistent.

    ``c`` makes the *median* NEES of the measurements against ``gt`` equal the median of
    chi2(6) (robust to the gross failures a matcher makes); the mean-based factor and the
    resulting ANEES are reported too.  ``outlier_nees``: leave out measurements whose NEES
    under the fitted ``c`` exceeds it when reporting ``anees_inliers``.
    """
    ok = [m for m in measurements if m.status == "ok"]
    if len(ok) < 3:
        raise InputError(f"calibration needs at least 3 successful measurements, got {len(ok)}")
    t = np.asarray([m.t_capture for m in ok])
    ref, inside = lie.interpolate_poses(gt.timestamps, gt.poses, t)
    if inside.sum() < 3:
        raise InputError("fewer than 3 measurements lie within the reference trajectory's time range")
    Z = np.asarray([m.T_world_body for m in ok])[inside]
    C = np.asarray([m.cov_xi for m in ok])[inside]
    e = pose_errors(Z, ref[inside])

    def nees_at(c: float) -> np.ndarray:
        R = MeasurementNoise(c, floor_rot_deg, floor_pos_m).apply(C)  # the estimators' own model
        return np.einsum("ni,ni->n", e, np.linalg.solve(R, e[..., None])[..., 0])

    target = chi2.ppf(0.5, 6)
    f = lambda log_c: float(np.median(nees_at(math.exp(log_c)))) - target  # noqa: E731
    lo, hi = -30.0, 30.0
    if f(lo) < 0:  # even a tiny scale is consistent: the floor alone explains the errors
        c = math.exp(lo)
    elif f(hi) > 0:
        raise InputError("measurement errors cannot be explained by any covariance scale (check frames/times)")
    else:
        c = math.exp(brentq(f, lo, hi, xtol=1e-6))
    n_fitted = nees_at(c)
    raw = nees_at(1.0)
    out = {
        "cov_scale": float(c),
        "cov_scale_mean_based": float(np.mean(np.asarray([x @ np.linalg.solve(S, x) for x, S in zip(e, C)])) / 6.0),
        "n": int(len(e)),
        "anees_before": float(raw.mean() / 6.0),
        "anees_after": float(n_fitted.mean() / 6.0),
        "median_nees_after": float(np.median(n_fitted)),
        "fraction_in_chi2_95_after": float(np.mean(n_fitted < chi2.ppf(0.95, 6))),
        "floor_rot_deg": floor_rot_deg,
        "floor_pos_m": floor_pos_m,
    }
    if outlier_nees:
        keep = n_fitted < outlier_nees
        out["anees_inliers"] = float(n_fitted[keep].mean() / 6.0) if keep.any() else None
        out["n_inliers"] = int(keep.sum())
    return out
