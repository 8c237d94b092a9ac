"""Scale-yaw adapters: (UAV image, north-up map tile, prior) -> (scale, yaw, confidence).

Built-ins: ``none``, ``fourier-mellin`` (training-free log-polar phase correlation) and
``learned`` (the paper's Siamese MobileNetV3-Small, ONNX model shipped in
``aeromap_fg/models``, onnxruntime only).  Third-party adapters register a
``ScaleYawAdapter`` subclass under the entry-point group ``aeromap_fg.adapters``::

    [project.entry-points."aeromap_fg.adapters"]
    my-adapter = "my_pkg.module:MyAdapter"

Contract and conventions: see ``aeromap_fg.frontend.adapters.base``.
"""

from __future__ import annotations

import importlib
import inspect
from importlib.metadata import entry_points

from aeromap_fg.errors import ConfigError, PluginError
from aeromap_fg.frontend.adapters.base import AdapterPrior, AdapterResult, ScaleYawAdapter

__all__ = ["AdapterPrior", "AdapterResult", "ScaleYawAdapter", "ENTRY_POINT_GROUP", "available_adapters", "make_adapter"]

ENTRY_POINT_GROUP = "aeromap_fg.adapters"

_BUILTIN = {
    "none": "aeromap_fg.frontend.adapters.none:NoAdapter",
    "fourier-mellin": "aeromap_fg.frontend.adapters.fourier_mellin:FourierMellinAdapter",
    "learned": "aeromap_fg.frontend.adapters.learned:LearnedAdapter",
}


def _plugins() -> dict[str, object]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def available_adapters() -> list[str]:
    """Names accepted by ``make_adapter`` (built-ins first, then installed plug-ins)."""
    return list(_BUILTIN) + sorted(set(_plugins()) - set(_BUILTIN))


def _load(name: str) -> type[ScaleYawAdapter]:
    if name in _BUILTIN:
        module, attr = _BUILTIN[name].split(":")
        return getattr(importlib.import_module(module), attr)
    plugins = _plugins()
    if name not in plugins:
        raise PluginError(f"unknown adapter {name!r}; available: {', '.join(available_adapters())}")
    try:
        cls = plugins[name].load()
    except Exception as exc:  # a broken third-party plug-in must not crash with a traceback
        raise PluginError(f"adapter plug-in {name!r} failed to load: {exc}") from exc
    if not (inspect.isclass(cls) and issubclass(cls, ScaleYawAdapter)):
        raise PluginError(f"adapter plug-in {name!r} is not a ScaleYawAdapter subclass: {cls!r}")
    return cls


def make_adapter(name: str, **config) -> ScaleYawAdapter:
    """Build the adapter ``name`` with keyword ``config`` (unknown keys are a ConfigError)."""
    cls = _load(name)
    params = inspect.signature(cls.__init__).parameters
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        allowed = [p for p in params if p != "self"]
        unknown = sorted(set(config) - set(allowed))
        if unknown:
            raise ConfigError(f"adapter {name!r}: unknown options {unknown} (allowed: {allowed})")
    return cls(**config)
