"""Small deterministic scenarios shared by the back-end tests."""

from __future__ import annotations

import numpy as np

from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.types import Estimate


def scenario(duration_s=90.0, rate_hz=10.0, delay=0.0, outliers=0.0, seed=0, sigma_pos=3.0, sigma_rot=1.0):
    gt = survey_flight(duration_s=duration_s, rate_hz=rate_hz, leg_m=300.0, turn_radius_m=40.0, seed=seed)
    steps = ref_odometry(gt, seed=seed + 1)
    meas = simulate_measurements(gt, sigma_pos_m=sigma_pos, sigma_rot_deg=sigma_rot, delay_s=delay,
                                 outlier_fraction=outliers, seed=seed + 2, start_s=0.45)
    return gt, steps, meas


def run(name, gt, steps, meas, config=None):
    est = make_estimator(name, config)
    res = fuse(meas, steps, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
    return est, res


def pos_err(traj, gt):
    assert np.allclose(traj.timestamps, gt.timestamps)
    return np.linalg.norm(traj.positions - gt.positions, axis=1)
