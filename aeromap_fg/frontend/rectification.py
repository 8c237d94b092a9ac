"""Rectification: the heading and footprint width at which the map tile is cut for one frame.

The heading comes from the prior (trusted, or with ``adapter: none``) or from the scale-yaw
adapter; the footprint width from the altitude prior or the adapter's scale, refused outside
``adapter_scale_band``.  ``Rectifier.rectify`` is the one place that calls the adapter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from aeromap_fg.errors import ConfigError


def adapter_estimate_usable(scale: float, yaw_rad: float, confidence: float, min_confidence: float) -> bool:
    """An adapter estimate is used only when it is finite, its scale positive and its
    confidence at least ``min_confidence``; otherwise the rectification falls back to the
    prior heading and footprint."""
    return bool(np.isfinite(scale) and scale > 0 and np.isfinite(yaw_rad) and confidence >= min_confidence)


def heading_of(R_world_body: np.ndarray) -> float:
    """Heading psi (rad, clockwise from north) of the body x axis; psi = pi/2 - yaw_enu."""
    forward = np.asarray(R_world_body)[:, 0]
    return float(math.pi / 2 - math.atan2(forward[1], forward[0]))


def build_adapter_prior(AdapterPrior, **values):
    """Build the adapter's prior record from whichever of ``values`` its fields name."""
    if dataclasses.is_dataclass(AdapterPrior):
        names = {f.name for f in dataclasses.fields(AdapterPrior)}
        return AdapterPrior(**{k: v for k, v in values.items() if k in names})
    return AdapterPrior(**values)


def camera_heading(R_world_body: np.ndarray, T_body_camera: np.ndarray | None) -> float:
    """Heading (rad, clockwise from north) of the top of the UAV image: the camera's -y axis
    in the world, so a gimbal yaw turns it; the body heading when the camera has no
    extrinsics or its -y axis is near vertical (a forward-looking camera)."""
    if T_body_camera is None:
        return heading_of(R_world_body)
    up = np.asarray(R_world_body, np.float64) @ np.asarray(T_body_camera, np.float64)[:3, :3] @ np.array([0.0, -1.0, 0.0])
    if math.hypot(up[0], up[1]) < 0.3:
        return heading_of(R_world_body)
    return float(math.atan2(up[0], up[1]))


def adapter_scale_in_band(adapter_width_m: float, prior_width_m: float, band: tuple[float, float]) -> bool:
    """Whether an adapter's footprint width is within ``band`` (low, high) of the one the
    altitude prior expects (``adapter_scale_band``); outside it the prior's is used."""
    ratio = adapter_width_m / prior_width_m if prior_width_m > 0 else float("nan")
    return bool(math.isfinite(ratio) and band[0] <= ratio <= band[1])


@dataclass(frozen=True)
class Rectification:
    """The tile's rectification for one frame and where each part came from."""

    width_m: float  # ground width the tile treats as the UAV image's
    yaw_rad: float  # heading of the image top
    adapter_scale: float  # the adapter's raw scale (NaN: none or unusable)
    confidence: float
    source: str  # "<yaw from>/<scale from>": yaw adapter | prior | north; scale adapter | prior | refused


class Rectifier:
    """The scale-yaw adapter (or none) with what it needs of the site and camera.

    ``adapter``: a ready object overriding ``config.adapter`` (tests, sweeps)."""

    def __init__(self, site, image_wh: tuple[int, int], K: np.ndarray, config, adapter=None):
        self.site = site
        self.image_wh = (int(image_wh[0]), int(image_wh[1]))
        self.K = np.asarray(K, np.float64)
        self.config = config
        self.adapter = adapter
        self._AdapterPrior = None
        if adapter is not None or config.adapter != "none":
            try:
                from aeromap_fg.frontend.adapters import AdapterPrior, make_adapter
            except ImportError as exc:
                if adapter is None:
                    raise ConfigError(f"frontend.adapter {config.adapter!r}: the adapters package is unavailable ({exc})") from None
                AdapterPrior, make_adapter = SimpleNamespace, None
            if adapter is None:
                self.adapter = make_adapter(config.adapter, **config.adapter_config)
            self._AdapterPrior = AdapterPrior

    def nadir_gsd_m(self, agl_m: float) -> float:
        """Ground size of one UAV pixel at the image centre for a nadir view."""
        return agl_m / float(np.sqrt(self.K[0, 0] * self.K[1, 1]))

    def rectify(self, image: np.ndarray, prior_T: np.ndarray, agl_m: float, heading_rad: float | None,
                trust_heading: bool = False) -> Rectification:
        """The tile's rectification: footprint width from the altitude prior or the adapter's
        scale (refused outside ``adapter_scale_band``), heading from the prior (``heading_rad``;
        None = withheld) when trusted or without an adapter, else the adapter's yaw.

        The footprint width is the ground width of the UAV image (its ``width`` pixels).
        """
        cfg = self.config
        cam_w, cam_h = self.image_wh
        gsd = self.nadir_gsd_m(agl_m)
        width_m = gsd * cam_w
        fallback_yaw, fallback_src = (heading_rad, "prior") if heading_rad is not None and cfg.use_prior_heading else (0.0, "north")
        if self.adapter is None:
            return Rectification(width_m, fallback_yaw, 1.0, 1.0, f"{fallback_src}/prior")
        size0 = cfg.adapter_tile_margin * gsd * math.hypot(cam_w, cam_h)
        e, n = float(prior_T[0, 3]), float(prior_T[1, 3])
        tile0 = self.site.tile((e, n), size0, cfg.adapter_tile_px)
        prior = build_adapter_prior(
            self._AdapterPrior, tile_size_m=size0, footprint_m=width_m, altitude_agl_m=agl_m, fx_px=float(self.K[0, 0]),
            image_width_px=float(cam_w), heading_rad=heading_rad,
        )
        result = self.adapter.estimate(image, tile0.image, prior)
        if not adapter_estimate_usable(result.scale, result.yaw_rad, result.confidence, cfg.min_adapter_confidence):
            return Rectification(width_m, fallback_yaw, float("nan"), float(result.confidence), f"{fallback_src}/prior")
        # Adapter contract: tile(centre, size0, ., yaw, scale) covers the UAV image's ground.
        adapter_width = float(result.scale) * size0
        in_band = adapter_scale_in_band(adapter_width, width_m, cfg.adapter_scale_band)
        if trust_heading and heading_rad is not None:
            yaw, yaw_src = heading_rad, "prior"
        elif result.confidence > 0:
            yaw, yaw_src = float(result.yaw_rad), "adapter"
        else:  # confidence 0: the adapter found no yaw (its scale may still hold)
            yaw, yaw_src = fallback_yaw, fallback_src
        return Rectification(adapter_width if in_band else width_m, yaw, float(result.scale), float(result.confidence),
                             f"{yaw_src}/{'adapter' if in_band else 'refused'}")
