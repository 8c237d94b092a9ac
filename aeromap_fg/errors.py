"""The package's exception hierarchy; the CLI turns any of these into a one-line message."""

from __future__ import annotations


class AeromapError(Exception):
    """Base class of every error aeromap_fg raises on purpose (bad input, bad config, ...)."""


class InputError(AeromapError):
    """A file, path or value given by the user is missing, unreadable or inconsistent."""


class ConfigError(AeromapError):
    """A configuration file or preset is invalid."""


class PluginError(ConfigError):
    """A plug-in (matcher, adapter, odometry source, estimator) is unknown, cannot load, or got
    an option it does not take (a configuration error, so ``except ConfigError`` catches it)."""
