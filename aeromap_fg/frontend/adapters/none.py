"""The ``none`` adapter: no rectification (scale 1, the prior heading or north, confidence 0)."""

from __future__ import annotations

import numpy as np

from aeromap_fg.frontend.adapters.base import AdapterPrior, AdapterResult, ScaleYawAdapter


class NoAdapter(ScaleYawAdapter):
    """Baseline: trust the prior.  Returns scale 1 (or the prior footprint ratio when
    ``use_footprint`` is true and both the footprint and the tile size are known)."""

    name = "none"

    def __init__(self, use_footprint: bool = False) -> None:
        self.use_footprint = bool(use_footprint)

    def _estimate(self, uav: np.ndarray, tile: np.ndarray, prior: AdapterPrior) -> AdapterResult:
        scale = 1.0
        footprint = prior.expected_footprint_m()
        if self.use_footprint and footprint is not None and prior.tile_size_m is not None:
            scale = footprint / prior.tile_size_m
        yaw = prior.heading_rad if prior.heading_rad is not None else 0.0
        return AdapterResult(scale, yaw, 0.0)
