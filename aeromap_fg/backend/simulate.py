"""Simulated inputs for tests and benchmarks: pose measurements from a reference, and a
synthetic survey flight (lawn-mower legs with banked turns) of any length."""

from __future__ import annotations

import math

import numpy as np

from aeromap_fg import lie
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.lie import make_T
from aeromap_fg.types import PoseMeasurement
from scipy.spatial.transform import Rotation


def simulate_measurements(reference: Trajectory, rate_hz: float = 1.0, sigma_pos_m: float = 3.0,
                          sigma_rot_deg: float = 1.0, delay_s: float | tuple[float, float] = 0.0,
                          outlier_fraction: float = 0.0, outlier_pos_m: float = 200.0, outlier_rot_deg: float = 30.0,
                          seed: int = 0, start_s: float = 0.0) -> list[PoseMeasurement]:
    """Noisy absolute poses ``T_gt Exp(nu)``, nu ~ N(0, cov), every 1/rate s at reference times.

    ``delay_s``: fixed delay or (min, max) uniform; ``outlier_fraction``: share of gross
    failures displaced by ~``outlier_pos_m`` / ``outlier_rot_deg`` (reported with the same
    covariance, as a wrong PnP solution would be).  ``extras['outlier']`` marks them.
    """
    rng = np.random.default_rng(seed)
    t = reference.timestamps
    picks, next_t = [], t[0] + start_s
    for i, ti in enumerate(t):
        if ti >= next_t - 1e-9:
            picks.append(i)
            next_t = ti + 1.0 / rate_hz
    sig = np.r_[[math.radians(sigma_rot_deg)] * 3, [sigma_pos_m] * 3]
    cov = np.diag(sig**2)
    out = []
    for i in picks:
        nu = rng.standard_normal(6) * sig
        outlier = rng.random() < outlier_fraction
        if outlier:
            d = rng.standard_normal(3)
            nu[3:] = d / np.linalg.norm(d) * outlier_pos_m * rng.uniform(0.5, 1.5)
            nu[:3] = rng.standard_normal(3) * math.radians(outlier_rot_deg)
        if isinstance(delay_s, tuple):
            delay = rng.uniform(*delay_s)
        else:
            delay = float(delay_s)
        out.append(PoseMeasurement(float(t[i]), reference.poses[i] @ lie.exp_se3(nu), cov,
                                   float(t[i]) + delay if delay > 0 else None, "ok", {"outlier": float(outlier)}))
    return out


def survey_flight(duration_s: float = 8040.0, rate_hz: float = 30.0, speed_mps: float = 6.85, leg_m: float = 1500.0,
                  spacing_m: float = 150.0, altitude_m: float = 300.0, turn_radius_m: float = 75.0,
                  seed: int = 0) -> Trajectory:
    """A lawn-mower survey at constant speed: straight legs joined by half-circle turns,
    gentle altitude undulation; body x along the velocity, banked in turns.  The
    default matches UAV-Terra3D's scale (134 min, ~55 km)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    s = speed_mps * t  # arc length
    turn_len = math.pi * turn_radius_m
    period = leg_m + turn_len
    k = np.floor(s / period).astype(int)
    u = s - k * period
    direction = np.where(k % 2 == 0, 1.0, -1.0)
    x = np.empty(n)
    y = np.empty(n)
    yaw = np.empty(n)
    on_leg = u < leg_m
    base_y = k * 2 * turn_radius_m
    x[on_leg] = np.where(direction[on_leg] > 0, u[on_leg], leg_m - u[on_leg])
    y[on_leg] = base_y[on_leg]
    yaw[on_leg] = np.where(direction[on_leg] > 0, 0.0, math.pi)
    th = (u[~on_leg] - leg_m) / turn_radius_m  # 0..pi around the turn centre
    d = direction[~on_leg]
    cx = np.where(d > 0, leg_m, 0.0)
    cy = base_y[~on_leg] + turn_radius_m
    x[~on_leg] = cx + d * turn_radius_m * np.sin(th)
    y[~on_leg] = cy - turn_radius_m * np.cos(th)
    yaw[~on_leg] = np.where(d > 0, th, math.pi + th)
    # legs repeat over a wider area instead of drifting away forever
    y = np.mod(y, spacing_m * 20)
    z = altitude_m + 10.0 * np.sin(2 * math.pi * t / 300.0) + rng.normal(0, 0.0, n)
    bank = np.where(on_leg, 0.0, -math.atan(speed_mps**2 / (9.81 * turn_radius_m)) * direction)
    pitch = 0.02 * np.sin(2 * math.pi * t / 37.0)
    R = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, bank])).as_matrix()
    poses = np.asarray([make_T(R[i], [x[i], y[i], z[i]]) for i in range(n)])
    return Trajectory(t, poses)
