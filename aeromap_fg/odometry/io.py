"""Re-export of :mod:`aeromap_fg.io.odometry`: the odometry files (``odom.tum`` + ``odom.cov.csv``)."""

from aeromap_fg.io.odometry import dead_reckon, read_covariance_sidecar, sidecar_path, write_odometry

__all__ = ["dead_reckon", "read_covariance_sidecar", "sidecar_path", "write_odometry"]
