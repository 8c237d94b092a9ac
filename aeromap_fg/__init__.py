"""aeromap_fg: map-anchored, GNSS-denied UAV localization (AeroMap3D) on a GTSAM back end."""

from __future__ import annotations

from typing import TYPE_CHECKING

from aeromap_fg.errors import AeromapError, ConfigError, InputError, PluginError

__version__ = "0.1.0"

if TYPE_CHECKING:
    from aeromap_fg.site import Site


def load_site(path) -> "Site":
    """Load a site directory written by ``aeromap-fg site build`` (or the simulator)."""
    from aeromap_fg.site import load_site as _load_site

    return _load_site(path)


__all__ = ["AeromapError", "ConfigError", "InputError", "PluginError", "load_site", "__version__"]
