"""Old import path of ``ekf``: the estimator lives in :mod:`aeromap_fg.backend.estimators.ekf`."""

from aeromap_fg.backend.estimators.ekf import DelayedStateEKF

__all__ = ["DelayedStateEKF"]
