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

from aeromap_fg.frontend.adapters.base import AdapterPrior, AdapterResult, ScaleYawAdapter
from aeromap_fg.plugins import ADAPTERS

__all__ = ["AdapterPrior", "AdapterResult", "ScaleYawAdapter", "ENTRY_POINT_GROUP", "available_adapters", "make_adapter"]

ENTRY_POINT_GROUP = ADAPTERS.group


def available_adapters() -> list[str]:
    """Names accepted by ``make_adapter`` (built-ins first, then installed plug-ins)."""
    return ADAPTERS.names()


def make_adapter(name: str, **config) -> ScaleYawAdapter:
    """Build the adapter ``name`` with keyword ``config`` (unknown keys are a PluginError, a ConfigError)."""
    return ADAPTERS.create(name, **config)
