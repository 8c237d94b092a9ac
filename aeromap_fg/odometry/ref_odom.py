"""``ref-odom``: the paper's stochastic odometry prior derived from a reference trajectory.

For consecutive reference poses, ``dT* = T_i^-1 T_{i+1}`` and the odometry increment
is ``dT~ = dT* Exp(xi)``, ``xi ~ N(0, diag(sR^2 1_3, sp^2 1_3))`` (GTSAM order: rotation
first) with

    sp = a3 |dp*| + a4 |Log dR*| + beta_p
    sR = a1 |Log dR*| + a2 |dp*| + beta_R

defaults ``alpha = (0.05, 0.01 rad/m, 0.05, 0.10 m/rad)``, ``beta_p = 0.05 m``,
``beta_R = 0.5 deg``.  Each step's ``cov_xi`` is that diagonal.  Seeded.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from aeromap_fg import lie
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.trajectory import Trajectory, read_tum
from aeromap_fg.odometry.base import OdometrySource, register_odometry
from aeromap_fg.types import OdometryStep

PAPER_ALPHA = (0.05, 0.01, 0.05, 0.10)
PAPER_BETA_P = 0.05
PAPER_BETA_R_DEG = 0.5


def increment_sigmas(dT: np.ndarray, alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P,
                     beta_R_deg: float = PAPER_BETA_R_DEG) -> tuple[float, float]:
    """(sigma_p [m], sigma_R [rad]) of the paper's model for one true increment."""
    a1, a2, a3, a4 = alpha
    dp = float(np.linalg.norm(dT[:3, 3]))
    dr = float(np.linalg.norm(lie.log_se3(dT)[:3]))
    return a3 * dp + a4 * dr + beta_p, a1 * dr + a2 * dp + math.radians(beta_R_deg)


def resample(traj: Trajectory, rate_hz: float) -> Trajectory:
    """The trajectory at ``rate_hz`` (SLERP + linear) over its own time span."""
    if rate_hz <= 0:
        raise ConfigError("rate must be positive")
    t = np.arange(traj.timestamps[0], traj.timestamps[-1] + 1e-9, 1.0 / rate_hz)
    poses, _ = lie.interpolate_poses(traj.timestamps, traj.poses, t)
    return Trajectory(t, poses)


def ref_odometry(reference: Trajectory, seed: int = 0, alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P,
                 beta_R_deg: float = PAPER_BETA_R_DEG, rate_hz: float | None = None) -> list[OdometryStep]:
    """Noisy increments of ``reference`` (optionally resampled to ``rate_hz``)."""
    if len(alpha) != 4:
        raise ConfigError("alpha must have 4 values (a1 rad/rad, a2 rad/m, a3 m/m, a4 m/rad)")
    traj = resample(reference, rate_hz) if rate_hz else reference
    if len(traj) < 2:
        raise InputError("reference trajectory needs at least 2 poses")
    rng = np.random.default_rng(seed)
    steps = []
    t, P = traj.timestamps, traj.poses
    noise = rng.standard_normal((len(t) - 1, 6))
    for i in range(len(t) - 1):
        dT = lie.inv_T(P[i]) @ P[i + 1]
        sp, sr = increment_sigmas(dT, alpha, beta_p, beta_R_deg)
        sig = np.array([sr, sr, sr, sp, sp, sp])
        xi = noise[i] * sig
        steps.append(OdometryStep(float(t[i]), float(t[i + 1]), dT @ lie.exp_se3(xi), np.diag(sig**2)))
    return steps


@register_odometry("ref-odom")
class RefOdometry(OdometrySource):
    """Config: ``gt`` (TUM path or Trajectory), ``seed``, ``rate`` (Hz, None = the gt's own
    times), ``alpha`` (4), ``beta_p`` (m), ``beta_R_deg``."""

    def __init__(self, gt: str | Path | Trajectory, seed: int = 0, rate: float | None = None,
                 alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P, beta_R_deg: float = PAPER_BETA_R_DEG):
        self.reference = gt if isinstance(gt, Trajectory) else read_tum(gt)
        self.seed, self.rate, self.alpha = int(seed), rate, tuple(alpha)
        self.beta_p, self.beta_R_deg = float(beta_p), float(beta_R_deg)

    def steps(self) -> list[OdometryStep]:
        return ref_odometry(self.reference, self.seed, self.alpha, self.beta_p, self.beta_R_deg, self.rate)
