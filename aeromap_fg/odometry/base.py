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

from importlib import metadata
from typing import Callable

from aeromap_fg.errors import ConfigError, PluginError
from aeromap_fg.types import OdometryStep

ENTRY_POINT_GROUP = "aeromap_fg.odometry"
_REGISTRY: dict[str, type["OdometrySource"]] = {}


class OdometrySource:
    """Base class: a configured source whose ``steps()`` returns the odometry of a flight."""

    name = "base"

    def steps(self) -> list[OdometryStep]:
        raise NotImplementedError


def register_odometry(name: str) -> Callable[[type[OdometrySource]], type[OdometrySource]]:
    def deco(cls: type[OdometrySource]) -> type[OdometrySource]:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def _load_entry_points() -> None:
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _REGISTRY:
            continue
        try:
            cls = ep.load()
        except Exception as exc:
            raise PluginError(f"odometry plug-in {ep.name!r} ({ep.value}) failed to load: {exc}") from exc
        cls.name = ep.name
        _REGISTRY[ep.name] = cls


def available_odometry() -> list[str]:
    _load_entry_points()
    return sorted(_REGISTRY)


def make_odometry(name: str, **config) -> OdometrySource:
    """Build the odometry source ``name`` with keyword configuration."""
    if name not in _REGISTRY:
        _load_entry_points()
    if name not in _REGISTRY:
        raise PluginError(f"unknown odometry source {name!r}; known: {', '.join(available_odometry())}")
    try:
        return _REGISTRY[name](**config)
    except TypeError as exc:
        raise ConfigError(f"odometry {name!r}: {exc}") from None
