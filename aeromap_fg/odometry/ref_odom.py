"""``ref-odom``: the paper's stochastic odometry prior derived from a reference trajectory.

For consecutive reference poses, ``dT* = T_i^-1 T_{i+1}`` and the odometry increment
is ``dT~ = dT* Exp(xi)``, ``xi ~ N(0, diag(sR^2 1_3, sp^2 1_3))`` (GTSAM order: rotation
first) with

    sp = a3 |dp*| + a4 |Log dR*| + beta_p
    sR = a1 |Log dR*| + a2 |dp*| + beta_R

defaults ``alpha = (0.05, 0.01 rad/m, 0.05, 0.10 m/rad)``, ``beta_p = 0.05 m``,
``beta_R = 0.5 deg``.  Each step's ``cov_xi`` is that diagonal.  Seeded.

The motion terms (alpha) scale with the motion of the step, so they do not depend on
the odometry rate.  The constant terms (beta) do, if they are a sigma per step: the
drift of a random walk of N steps grows as sqrt(N), so the same flight dead-reckons
sqrt(30) times further in rotation at 30 Hz than at 1 Hz.  ``noise_model`` chooses:

* ``density`` (default): beta is a density per sqrt(second) at the reference interval
  of 1 s, the per-step sigma being ``beta * sqrt(dt / 1 s)``; at 1 Hz it is the paper's
  value, and the drift of a flight does not depend on the rate;
* ``per_step``: beta is a sigma per step at any rate (the code before December 2026),
  kept to reproduce published figures bit for bit.

A reference with a repeated (or decreasing) timestamp is refused under either model, with
the pose and time named, as the TUM reader refuses such a file: a zero-interval step has
no noise under ``density``, and a zero covariance is a hard constraint the back ends'
factors cannot take (a singular noise model); the two poses of one time may also differ,
and which motion the step should carry is then a guess.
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
NOISE_MODELS = ("density", "per_step")
DENSITY_REFERENCE_S = 1.0  # the interval at which a density beta equals the per-step beta


def check_noise_model(noise_model: str) -> str:
    """``noise_model`` if it is one of :data:`NOISE_MODELS`, else a ConfigError."""
    if noise_model not in NOISE_MODELS:
        raise ConfigError(f"odometry noise_model must be one of {', '.join(NOISE_MODELS)}, not {noise_model!r}")
    return noise_model


def increment_sigmas(dT: np.ndarray, alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P,
                     beta_R_deg: float = PAPER_BETA_R_DEG, dt_s: float | None = None) -> tuple[float, float]:
    """(sigma_p [m], sigma_R [rad]) of the paper's model for one true increment.

    ``dt_s`` given: the density model, the beta terms scaled by ``sqrt(dt_s / 1 s)``;
    None: beta per step (``per_step``)."""
    a1, a2, a3, a4 = alpha
    dp = float(np.linalg.norm(dT[:3, 3]))
    dr = float(np.linalg.norm(lie.log_se3(dT)[:3]))
    if dt_s is not None:
        if not dt_s > 0:
            raise InputError(f"odometry step of {dt_s} s: times must increase")
        scale = math.sqrt(dt_s / DENSITY_REFERENCE_S)
        beta_p, beta_R_deg = beta_p * scale, beta_R_deg * scale
    return a3 * dp + a4 * dr + beta_p, a1 * dr + a2 * dp + math.radians(beta_R_deg)


def step_dt(noise_model: str, t_from: float, t_to: float) -> float | None:
    """The ``dt_s`` that :func:`increment_sigmas` takes under ``noise_model``."""
    return t_to - t_from if noise_model == "density" else None


def resample(traj: Trajectory, rate_hz: float) -> Trajectory:
    """The trajectory at ``rate_hz`` (SLERP + linear) over its own time span."""
    if rate_hz <= 0:
        raise ConfigError("rate must be positive")
    t = np.arange(traj.timestamps[0], traj.timestamps[-1] + 1e-9, 1.0 / rate_hz)
    poses, _ = lie.interpolate_poses(traj.timestamps, traj.poses, t)
    return Trajectory(t, poses)


def ref_odometry(reference: Trajectory, seed: int = 0, alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P,
                 beta_R_deg: float = PAPER_BETA_R_DEG, rate_hz: float | None = None,
                 noise_model: str = "density") -> list[OdometryStep]:
    """Noisy increments of ``reference`` (optionally resampled to ``rate_hz``) under ``noise_model``."""
    check_noise_model(noise_model)
    if len(alpha) != 4:
        raise ConfigError("alpha must have 4 values (a1 rad/rad, a2 rad/m, a3 m/m, a4 m/rad)")
    traj = resample(reference, rate_hz) if rate_hz else reference
    if len(traj) < 2:
        raise InputError("reference trajectory needs at least 2 poses")
    bad = np.flatnonzero(~(np.diff(traj.timestamps) > 0))
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(f"reference trajectory: timestamps not strictly increasing at pose {i} "
                         f"(t={float(traj.timestamps[i])!r} after {float(traj.timestamps[i - 1])!r}); remove the repeated pose")
    rng = np.random.default_rng(seed)
    steps = []
    t, P = traj.timestamps, traj.poses
    noise = rng.standard_normal((len(t) - 1, 6))
    for i in range(len(t) - 1):
        dT = lie.inv_T(P[i]) @ P[i + 1]
        sp, sr = increment_sigmas(dT, alpha, beta_p, beta_R_deg, step_dt(noise_model, t[i], t[i + 1]))
        sig = np.array([sr, sr, sr, sp, sp, sp])
        xi = noise[i] * sig
        steps.append(OdometryStep(float(t[i]), float(t[i + 1]), dT @ lie.exp_se3(xi), np.diag(sig**2)))
    return steps


@register_odometry("ref-odom")
class RefOdometry(OdometrySource):
    """Config: ``gt`` (TUM path or Trajectory), ``seed``, ``rate`` (Hz, None = the gt's own
    times), ``alpha`` (4), ``beta_p`` (m; per sqrt(s) or per step), ``beta_R_deg``,
    ``noise_model`` (density|per_step)."""

    def __init__(self, gt: str | Path | Trajectory, seed: int = 0, rate: float | None = None,
                 alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P, beta_R_deg: float = PAPER_BETA_R_DEG,
                 noise_model: str = "density"):
        self.reference = gt if isinstance(gt, Trajectory) else read_tum(gt)
        self.seed, self.rate, self.alpha = int(seed), rate, tuple(alpha)
        self.beta_p, self.beta_R_deg = float(beta_p), float(beta_R_deg)
        self.noise_model = check_noise_model(noise_model)

    def steps(self) -> list[OdometryStep]:
        return ref_odometry(self.reference, self.seed, self.alpha, self.beta_p, self.beta_R_deg, self.rate,
                            self.noise_model)
