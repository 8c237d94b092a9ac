"""Coarse pose priors for offline front-end runs: reference pose + seeded error (as in the paper).

The paper centres each frame's map tile at a coarse prior: the reference position with a
random horizontal error.  Here the prior is the reference (ground-truth) pose at the
frame's time (interpolated: linear position, slerp rotation) with a seeded horizontal
error N(0, sigma_m^2) per axis on E and N, the heading turned by N(0, heading_sigma^2)
about the world z axis, and the height changed by N(0, height_sigma_m^2).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from aeromap_fg.errors import InputError
from aeromap_fg.lie import make_T


def interpolate_pose(timestamps: np.ndarray, poses: np.ndarray, t: float) -> np.ndarray:
    """Pose at ``t`` from a trajectory (linear position, slerp rotation); InputError outside it."""
    ts = np.asarray(timestamps, float)
    if len(ts) == 0 or t < ts[0] - 1e-6 or t > ts[-1] + 1e-6:
        raise InputError(f"time {t} is outside the reference trajectory [{ts[0] if len(ts) else 'empty'}, {ts[-1] if len(ts) else ''}]")
    i = int(np.clip(np.searchsorted(ts, t), 1, len(ts) - 1)) if len(ts) > 1 else 0
    if len(ts) == 1 or abs(ts[i] - t) < 1e-9:
        return np.array(poses[i if len(ts) > 1 else 0], float)
    if abs(ts[i - 1] - t) < 1e-9:
        return np.array(poses[i - 1], float)
    a = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
    rot = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([poses[i - 1][:3, :3], poses[i][:3, :3]])))([a])[0]
    return make_T(rot.as_matrix(), (1 - a) * poses[i - 1][:3, 3] + a * poses[i][:3, 3])


def noisy_prior(T_ref: np.ndarray, rng: np.random.Generator, sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, height_sigma_m: float = 0.0) -> np.ndarray:
    """The reference pose with a horizontal position error, a heading error and a height error."""
    T = np.array(T_ref, float)
    dpsi = np.radians(heading_sigma_deg) * rng.standard_normal() if heading_sigma_deg > 0 else 0.0
    T[:3, :3] = Rotation.from_rotvec([0.0, 0.0, -dpsi]).as_matrix() @ T[:3, :3]  # heading is clockwise
    T[:2, 3] += sigma_m * rng.standard_normal(2) if sigma_m > 0 else 0.0
    T[2, 3] += height_sigma_m * rng.standard_normal() if height_sigma_m > 0 else 0.0
    return T
