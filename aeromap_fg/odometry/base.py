"""Odometry sources: a small base class, a name registry and the ``aeromap_fg.odometry`` entry points.

An odometry source produces ``list[OdometryStep]`` (consecutive, each with its
increment covariance in GTSAM tangent order).  Adding one::

    # my_package/odometry.py
    from aeromap_fg.odometry import OdometrySource, register_odometry

    @register_odometry("wheel")
    class WheelOdometry(OdometrySource):
        def __init__(self, path: str, sigma_pos_m: float = 0.1, sigma_rot_deg: float = 1.0):
            self.path, self.sigma_pos_m, self.sigma_rot_deg = path, sigma_pos_m, sigma_rot_deg

        def steps(self) -> list[OdometryStep]:
            ...  # read the file, return OdometryStep(t_from, t_to, T_from_to, cov_xi) per step

and, for a separate package, declare it in that package's ``pyproject.toml``::

    [project.entry-points."aeromap_fg.odometry"]
    wheel = "my_package.odometry:WheelOdometry"

``make_odometry("wheel", path=...)`` then finds it (built-ins first, then entry points).
"""

from __future__ import annotations

from typing import Callable

from aeromap_fg.plugins import ODOMETRY
from aeromap_fg.types import OdometryStep

ENTRY_POINT_GROUP = ODOMETRY.group


class OdometrySource:
    """Base class: a configured source whose ``steps()`` returns the odometry of a flight."""

    name = "base"

    def steps(self) -> list[OdometryStep]:
        raise NotImplementedError


def register_odometry(name: str) -> Callable[[type[OdometrySource]], type[OdometrySource]]:
    """Class decorator: make an OdometrySource available to ``make_odometry(name)``."""
    return ODOMETRY.register(name)


def available_odometry() -> list[str]:
    """Names accepted by ``make_odometry`` (built-ins and entry points)."""
    return ODOMETRY.names()


def make_odometry(name: str, **config) -> OdometrySource:
    """Build the odometry source ``name`` with keyword configuration."""
    return ODOMETRY.create(name, **config)
