"""Coarse pose priors for offline front-end runs: reference pose + seeded error (as in the paper).

The paper centres each frame's map tile at a coarse prior: the reference position with a
random horizontal error.  Here the prior is the reference (ground-truth) pose at the
frame's time (interpolated: linear position, slerp rotation) with a seeded horizontal
error N(0, sigma_m^2) per axis on E and N, the heading turned by N(0, heading_sigma^2)
about the world z axis, and the height changed by N(0, height_sigma_m^2).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aeromap_fg.errors import InputError


def interpolate_pose(timestamps: np.ndarray, poses: np.ndarray, t: float) -> np.ndarray:
    """Pose at ``t`` from a trajectory (linear position, slerp rotation); InputError outside it."""
    from aeromap_fg.lie import interpolate_poses

    ts = np.asarray(timestamps, float)
    if len(ts) == 0 or t < ts[0] - 1e-6 or t > ts[-1] + 1e-6:
        raise InputError(f"time {t} is outside the reference trajectory [{ts[0] if len(ts) else 'empty'}, {ts[-1] if len(ts) else ''}]")
    # only the two samples around t: interpolating the whole trajectory per query is O(N)
    lo = int(np.clip(np.searchsorted(ts, t) - 1, 0, max(len(ts) - 2, 0)))
    window = slice(lo, lo + 2)
    T, _ = interpolate_poses(ts[window], np.asarray(poses)[window], np.array([np.clip(t, ts[0], ts[-1])]))
    return T[0]


def noisy_prior(T_ref: np.ndarray, rng: np.random.Generator, sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, height_sigma_m: float = 0.0) -> np.ndarray:
    """The reference pose with a horizontal position error, a heading error and a height error."""
    T = np.array(T_ref, float)
    dpsi = np.radians(heading_sigma_deg) * rng.standard_normal() if heading_sigma_deg > 0 else 0.0
    T[:3, :3] = Rotation.from_rotvec([0.0, 0.0, -dpsi]).as_matrix() @ T[:3, :3]  # heading is clockwise
    T[:2, 3] += sigma_m * rng.standard_normal(2) if sigma_m > 0 else 0.0
    T[2, 3] += height_sigma_m * rng.standard_normal() if height_sigma_m > 0 else 0.0
    return T


def prior_covariance(T_prior: np.ndarray, sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, height_sigma_m: float = 0.0,
                     floor: float = 1e-6) -> np.ndarray:
    """The 6x6 covariance (tangent order [rx, ry, rz, tx, ty, tz], body-frame right
    perturbation, ``aeromap_fg.types``) of the errors ``noisy_prior`` draws around ``T_prior``:
    world E/N sigma_m, U height_sigma_m, a heading turn about the world z axis.  Unmodelled
    directions (roll, pitch) get ``floor`` so that the matrix stays positive definite."""
    for name, v in (("sigma_m", sigma_m), ("heading_sigma_deg", heading_sigma_deg), ("height_sigma_m", height_sigma_m)):
        if not (np.isfinite(v) and v >= 0):
            raise InputError(f"prior {name} must be a finite number >= 0, got {v}")
    R = np.asarray(T_prior, float)[:3, :3]
    z_body = R.T @ np.array([0.0, 0.0, 1.0])  # a world-z turn w_world = R w_body
    cov = np.zeros((6, 6))
    cov[:3, :3] = np.radians(heading_sigma_deg) ** 2 * np.outer(z_body, z_body) + floor * np.eye(3)
    cov[3:, 3:] = R.T @ np.diag([sigma_m**2, sigma_m**2, height_sigma_m**2]) @ R + floor * np.eye(3)
    return cov
