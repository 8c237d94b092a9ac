"""``file``: odometry increments from a trajectory file (TUM, KITTI or EuRoC) with a noise model.

The file is read by :mod:`aeromap_fg.io.trajectory`; increments are taken between
consecutive poses.  Covariances: the sidecar ``<stem>.cov.csv`` when present (written
by ``aeromap-fg odometry``), else the configured model: ``noise="ref-odom"`` (the
paper's alpha/beta formula evaluated on each increment, no noise added: the file is
already an estimate; ``noise_model`` per_step by default, the paper's per-increment formula as
``orb-vo`` uses it, or density as in :mod:`~aeromap_fg.odometry.ref_odom`) or ``noise="fixed"`` with ``sigma_pos_m`` / ``sigma_rot_deg`` per
step.  KITTI files have no times: give ``times`` (a file of one time per line) or ``rate``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from aeromap_fg import lie
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.trajectory import FORMATS, Trajectory, detect_format, read_trajectory
from aeromap_fg.odometry.base import OdometrySource, register_odometry
from aeromap_fg.io.odometry import read_covariance_sidecar, sidecar_path
from aeromap_fg.odometry.ref_odom import (PAPER_ALPHA, PAPER_BETA_P, PAPER_BETA_R_DEG, check_noise_model, increment_sigmas,
                                         step_dt)
from aeromap_fg.types import OdometryStep


def read_trajectory_any(path: str | Path, fmt: str = "auto", times: str | Path | None = None,
                        rate: float | None = None) -> Trajectory:
    """A TUM, KITTI (with times file or rate) or EuRoC csv trajectory, read by :mod:`aeromap_fg.io.trajectory`.

    Odometry needs at least two poses with strictly increasing times; rotations are
    re-orthonormalised (text files round them).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"odometry file not found: {path}")
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "kitti" and times is None and not rate:
        raise ConfigError("a KITTI file has no timestamps: give times (file) or rate (Hz)")
    if fmt not in FORMATS:
        raise ConfigError(f"unknown trajectory format {fmt!r} (tum, kitti, euroc, auto)")
    traj = read_trajectory(path, fmt, times=times, rate=rate)
    if len(traj) < 2:
        raise InputError(f"{path}: need at least 2 poses with strictly increasing times")
    return Trajectory(traj.timestamps, np.asarray([lie.orthonormalize(T) for T in traj.poses]))


@register_odometry("file")
class FileOdometry(OdometrySource):
    """Config: ``path``, ``format`` (auto|tum|kitti|euroc), ``times``, ``rate``, ``noise``
    (sidecar|ref-odom|fixed; default: sidecar if present else ref-odom), ``sigma_pos_m``,
    ``sigma_rot_deg``, ``alpha``, ``beta_p``, ``beta_R_deg``, ``noise_model`` (density|per_step)."""

    def __init__(self, path: str | Path, format: str = "auto", times: str | Path | None = None, rate: float | None = None,
                 noise: str | None = None, sigma_pos_m: float = 0.05, sigma_rot_deg: float = 0.5,
                 alpha=PAPER_ALPHA, beta_p: float = PAPER_BETA_P, beta_R_deg: float = PAPER_BETA_R_DEG,
                 noise_model: str = "per_step"):
        # per_step: a real estimate's covariance as the paper (and orb-vo) assign it; density is
        # ref-odom's simulated noise (its drift must not depend on the rate it is simulated at)
        self.path = Path(path)
        self.trajectory = read_trajectory_any(path, format, times, rate)
        side = sidecar_path(self.path)
        self.noise = noise or ("sidecar" if side.is_file() else "ref-odom")
        if self.noise not in ("sidecar", "ref-odom", "fixed"):
            raise ConfigError(f"odometry file noise must be sidecar, ref-odom or fixed, not {self.noise!r}")
        if self.noise == "sidecar" and not side.is_file():
            raise InputError(f"covariance sidecar not found: {side}")
        self.sidecar = side if self.noise == "sidecar" else None
        self.sigma_pos_m, self.sigma_rot_deg = float(sigma_pos_m), float(sigma_rot_deg)
        self.alpha, self.beta_p, self.beta_R_deg = tuple(alpha), float(beta_p), float(beta_R_deg)
        self.noise_model = check_noise_model(noise_model)

    @property
    def first_pose(self) -> np.ndarray:
        return self.trajectory.poses[0]

    def steps(self) -> list[OdometryStep]:
        t, P = self.trajectory.timestamps, self.trajectory.poses
        if self.sidecar is not None:
            tf, tt, covs = read_covariance_sidecar(self.sidecar)
            if len(tf) != len(t) - 1 or not (np.allclose(tf, t[:-1], atol=1e-5) and np.allclose(tt, t[1:], atol=1e-5)):
                raise InputError(f"{self.sidecar}: its {len(tf)} rows do not match the {len(t) - 1} increments of {self.path}")
        out = []
        fixed = np.diag(np.r_[[math.radians(self.sigma_rot_deg) ** 2] * 3, [self.sigma_pos_m**2] * 3])
        for i in range(len(t) - 1):
            dT = lie.orthonormalize(lie.inv_T(P[i]) @ P[i + 1])
            if self.sidecar is not None:
                C = covs[i]
            elif self.noise == "fixed":
                C = fixed
            else:
                sp, sr = increment_sigmas(dT, self.alpha, self.beta_p, self.beta_R_deg,
                                          step_dt(self.noise_model, t[i], t[i + 1]))
                C = np.diag([sr**2] * 3 + [sp**2] * 3)
            out.append(OdometryStep(float(t[i]), float(t[i + 1]), dT, C))
        return out
