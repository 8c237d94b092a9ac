"""Odometry sources for the back end: ``ref-odom``, ``file``, ``orb-vo`` and plug-ins.

``make_odometry(name, **config).steps() -> list[OdometryStep]``.  See
``aeromap_fg.odometry.base`` for how to add a source (registry or entry point group
``aeromap_fg.odometry``).
"""

from aeromap_fg.odometry.base import ENTRY_POINT_GROUP, OdometrySource, available_odometry, make_odometry, register_odometry
from aeromap_fg.odometry import ref_odom as _ref_odom  # noqa: F401  (registers "ref-odom")
from aeromap_fg.odometry import file as _file  # noqa: F401  (registers "file")
from aeromap_fg.odometry import orb_vo as _orb_vo  # noqa: F401  (registers "orb-vo"; cv2 imported on use)
from aeromap_fg.io.odometry import read_covariance_sidecar, write_odometry
from aeromap_fg.odometry.ref_odom import increment_sigmas, ref_odometry

__all__ = [
    "ENTRY_POINT_GROUP", "OdometrySource", "available_odometry", "increment_sigmas", "make_odometry",
    "read_covariance_sidecar", "ref_odometry", "register_odometry", "write_odometry",
]
