"""Synthetic trajectories for the evaluation tests."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from aeromap_fg.io.trajectory import Trajectory


def flight(n: int = 2000, speed: float = 10.0, dt: float = 1.0, seed: int = 0, altitude: float = 300.0) -> Trajectory:
    """A smooth curvy flight in site ENU at ``speed`` m/s, heading following the track."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    yaw_rate = 0.02 * np.sin(2 * np.pi * t / (n * dt / 3.0)) + 0.002 * rng.standard_normal()
    yaw = np.cumsum(yaw_rate) * dt
    pos = np.zeros((n, 3))
    pos[:, 0] = np.cumsum(speed * dt * np.cos(yaw))
    pos[:, 1] = np.cumsum(speed * dt * np.sin(yaw))
    pos[:, 2] = altitude + 5.0 * np.sin(t / 50.0)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(np.outer(yaw, [0.0, 0.0, 1.0])).as_matrix()
    poses[:, :3, 3] = pos
    return Trajectory(timestamps=t + 1000.0, poses=poses)


def perturbed(traj: Trajectory, sigma_m: float, sigma_rad: float = 0.0, seed: int = 1, walk: bool = False) -> Trajectory:
    """Noisy copy: white (or random-walk) position noise, small rotation noise."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(scale=sigma_m, size=(len(traj), 3))
    if walk:
        noise = np.cumsum(noise, axis=0)
    poses = traj.poses.copy()
    poses[:, :3, 3] += noise
    if sigma_rad:
        dR = Rotation.from_rotvec(rng.normal(scale=sigma_rad, size=(len(traj), 3))).as_matrix()
        poses[:, :3, :3] = poses[:, :3, :3] @ dR
    return Trajectory(timestamps=traj.timestamps.copy(), poses=poses)
