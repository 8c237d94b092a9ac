"""Scale-yaw adapter contract: prior, result, base class and the shared footprint geometry.

An adapter looks at one UAV image and one north-up map tile and says how the tile must
be resampled to look like the UAV image.  Contract (fixed for every adapter):

    result = adapter.estimate(uav_rgb, tile_rgb, prior)
    site.tile(center, prior.tile_size_m, px, yaw_rad=result.yaw_rad, scale=result.scale)

covers the same ground as the UAV image (its full width; a square tile cannot cover a
non-square image, so the *width* is the reference), in the same orientation.
``yaw_rad`` is the heading of the UAV image's top, clockwise from north, in [0, 2 pi);
``scale`` = (ground width of the UAV image) / (ground side of the tile as passed);
``confidence`` in [0, 1] (0 = no information, e.g. the ``none`` adapter).

Before estimating, adapters crop the tile to the footprint the prior expects (from the
altitude and field of view, or ``footprint_m``), which brings the true scale close to 1
where their estimators work best; the returned scale is always relative to the tile as
passed, so callers never see the crop.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import cv2
import numpy as np

from aeromap_fg.errors import InputError


@dataclass(frozen=True)
class AdapterPrior:
    """What is known before registration; every field is optional (None = unknown).

    tile_size_m: ground side of the tile passed to ``estimate`` (metres).  Needed for the
        footprint crop; without it the whole tile is used.
    footprint_m: expected ground *width* of the UAV image (metres).  If None it is
        derived from ``altitude_agl_m`` and the horizontal field of view.
    altitude_agl_m: altitude above the ground under the camera (metres).
    hfov_rad: horizontal field of view of the camera (radians); or give ``fx_px`` and
        ``image_width_px`` (pinhole) and it is 2 atan(width / (2 fx)).
    heading_rad: prior heading of the UAV image's top, clockwise from north (radians):
        the ``none`` adapter returns it; others ignore it unless told to use it.
    """

    tile_size_m: float | None = None
    footprint_m: float | None = None
    altitude_agl_m: float | None = None
    hfov_rad: float | None = None
    fx_px: float | None = None
    image_width_px: float | None = None
    heading_rad: float | None = None

    def __post_init__(self) -> None:
        for name in ("tile_size_m", "footprint_m", "altitude_agl_m", "hfov_rad", "fx_px", "image_width_px"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) and v > 0):
                raise InputError(f"AdapterPrior.{name} must be a positive finite number or None, got {v!r}")
        if self.hfov_rad is not None and self.hfov_rad >= math.pi:
            raise InputError(f"AdapterPrior.hfov_rad must be < pi, got {self.hfov_rad}")
        if self.heading_rad is not None and not math.isfinite(self.heading_rad):
            raise InputError(f"AdapterPrior.heading_rad must be finite, got {self.heading_rad}")

    def horizontal_fov_rad(self) -> float | None:
        if self.hfov_rad is not None:
            return float(self.hfov_rad)
        if self.fx_px is not None and self.image_width_px is not None:
            return float(2 * math.atan(self.image_width_px / (2 * self.fx_px)))
        return None

    def expected_footprint_m(self) -> float | None:
        """Expected ground width of the UAV image: ``footprint_m`` or 2 h tan(hfov / 2)."""
        if self.footprint_m is not None:
            return float(self.footprint_m)
        hfov = self.horizontal_fov_rad()
        if self.altitude_agl_m is None or hfov is None:
            return None
        return float(2 * self.altitude_agl_m * math.tan(hfov / 2))


@dataclass(frozen=True)
class AdapterResult:
    """Adapter output (see the module docstring for the exact meaning)."""

    scale: float
    yaw_rad: float
    confidence: float
    extras: dict[str, Any] = field(default_factory=dict, compare=False)


def as_rgb(image: Any, what: str) -> np.ndarray:
    """Validate an image argument: (H, W), (H, W, 3) or (H, W, 4) uint8 -> (H, W, 3) uint8."""
    if not isinstance(image, np.ndarray):
        raise InputError(f"{what}: expected a numpy array (H, W, 3) uint8, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise InputError(f"{what}: expected dtype uint8 (0-255 RGB), got {image.dtype}")
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    elif image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InputError(f"{what}: expected shape (H, W), (H, W, 3) or (H, W, 4), got {image.shape}")
    if min(image.shape[:2]) < 16:
        raise InputError(f"{what}: image too small ({image.shape[1]}x{image.shape[0]} px; need >= 16 px)")
    return np.ascontiguousarray(image[..., :3])


@dataclass(frozen=True)
class Crops:
    """Square centre crop of the UAV image and footprint crop of the tile, with the factor
    that turns a scale estimated between the two crops into the contract's scale."""

    uav: np.ndarray
    tile: np.ndarray
    to_contract_scale: float  # contract scale = crop scale * to_contract_scale


def prepare_crops(uav: np.ndarray, tile: np.ndarray, prior: AdapterPrior, use_footprint: bool = True, min_tile_px: int = 32) -> Crops:
    """Centre-square the UAV image and crop the tile to the square's expected footprint.

    crop scale s' = ground(uav square) / ground(tile crop); contract scale =
    ground(uav width) / ground(tile) = s' * (tile crop px / tile px) * (uav width / square side).
    """
    h, w = uav.shape[:2]
    side = min(h, w)
    y0, x0 = (h - side) // 2, (w - side) // 2
    uav_sq = uav[y0 : y0 + side, x0 : x0 + side]
    width_factor = w / side
    th, tw = tile.shape[:2]
    if abs(th - tw) > 1:
        raise InputError(f"tile_rgb must be square (a north-up map tile), got {tw}x{th} px")
    tpx = min(th, tw)
    tile = tile[:tpx, :tpx]
    frac = 1.0
    footprint = prior.expected_footprint_m() if use_footprint else None
    if footprint is not None and prior.tile_size_m is not None:
        # ground side of the UAV square = footprint * side / width
        want = footprint * (side / w) / prior.tile_size_m
        if want < 1.0:
            cpx = max(min_tile_px, int(round(want * tpx)))
            cpx = min(cpx, tpx)
            o = (tpx - cpx) // 2
            tile = tile[o : o + cpx, o : o + cpx]
            frac = cpx / tpx
    return Crops(uav_sq, tile, frac * width_factor)


def resize_square(image: np.ndarray, px: int) -> np.ndarray:
    """Resize to px x px with area averaging when shrinking (no aliasing), linear when growing."""
    if image.shape[0] == px and image.shape[1] == px:
        return image
    interp = cv2.INTER_AREA if image.shape[0] > px else cv2.INTER_LINEAR
    return cv2.resize(image, (px, px), interpolation=interp)


class ScaleYawAdapter(ABC):
    """Base class: validates inputs, times the call; subclasses implement ``_estimate``."""

    name: ClassVar[str] = "base"

    def estimate(self, uav_rgb: np.ndarray, tile_rgb: np.ndarray, prior: AdapterPrior | None = None) -> AdapterResult:
        """Scale and yaw that map the north-up tile onto the UAV image (module docstring)."""
        uav = as_rgb(uav_rgb, "uav_rgb")
        tile = as_rgb(tile_rgb, "tile_rgb")
        if prior is None:
            prior = AdapterPrior()
        elif not isinstance(prior, AdapterPrior):
            raise InputError(f"prior: expected an AdapterPrior, got {type(prior).__name__}")
        t0 = time.perf_counter()
        result = self._estimate(uav, tile, prior)
        extras = dict(result.extras)
        extras.setdefault("ms", (time.perf_counter() - t0) * 1e3)
        return AdapterResult(float(result.scale), float(result.yaw_rad % (2 * math.pi)), float(np.clip(result.confidence, 0, 1)), extras)

    @abstractmethod
    def _estimate(self, uav: np.ndarray, tile: np.ndarray, prior: AdapterPrior) -> AdapterResult:
        """uav (H, W, 3) and square tile (S, S, 3), both uint8 RGB, already validated."""
