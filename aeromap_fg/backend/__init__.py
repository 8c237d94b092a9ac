"""The back end: pose priors and odometry fused by one of three estimators behind one interface.

* ``ekf``: the paper's delayed-state SE(3) EKF (``aeromap_fg.backend.estimators.ekf``);
* ``fixed-lag``: ``gtsam.IncrementalFixedLagSmoother`` / ``BatchFixedLagSmoother``;
* ``isam2``: ``gtsam.ISAM2`` over the whole flight (one module each in ``aeromap_fg.backend.estimators``).

Usage::

    from aeromap_fg.backend import make_estimator, fuse
    est = make_estimator("fixed-lag", {"fixed_lag": {"lag_s": 3.0}})
    result = fuse(measurements, steps, est, initial)      # offline, arrival order
    # online: est.initialize(...); est.add_odometry(step); est.add_pose(m); est.current()
"""

from aeromap_fg.backend.base import (
    ENTRY_POINT_GROUP,
    Estimator,
    available_estimators,
    make_estimator,
    register_estimator,
)
from aeromap_fg.backend.config import BackendConfig, load_backend_config
from aeromap_fg.backend.driver import FuseResult, fuse
from aeromap_fg.backend.estimators import ekf as _ekf  # noqa: F401  (registers "ekf")
from aeromap_fg.backend.estimators import fixed_lag as _fixed_lag, isam2 as _isam2  # noqa: F401  (register "fixed-lag", "isam2")

__all__ = [
    "BackendConfig", "ENTRY_POINT_GROUP", "Estimator", "FuseResult", "available_estimators", "fuse",
    "load_backend_config", "make_estimator", "register_estimator",
]
