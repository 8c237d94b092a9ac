"""Search geometry: from the prior and the two resolutions to the map tiles that are matched.

The prior's covariance gives the horizontal region to search (``search_extents_m``), the
map and UAV ground resolutions the matching resolution (``match_gsd_m``), and together
with the footprint they fix the rectified tile (``tile_geometry``) and, when one tile
cannot hold the region at that resolution, several tiles or one coarse tile
(``search_layout``).  Pure functions of numbers and the front end's config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aeromap_fg.errors import InputError

if TYPE_CHECKING:
    from aeromap_fg.frontend.config import LocalizerConfig


def prior_position_cov(prior_T_world_body: np.ndarray, prior_cov: np.ndarray) -> np.ndarray:
    """World E/N/U covariance (3x3, m^2) of a prior pose whose 6x6 covariance is in the body
    frame's right-perturbation tangent [rx, ry, rz, tx, ty, tz]: ``R Sigma_t R^T``."""
    R = np.asarray(prior_T_world_body, np.float64)[:3, :3]
    return R @ np.asarray(prior_cov, np.float64)[3:, 3:] @ R.T


def prior_horizontal_cov(prior_T_world_body: np.ndarray, prior_cov: np.ndarray) -> np.ndarray:
    """World E/N covariance (2x2, m^2) of the prior: :func:`prior_position_cov`, upper-left 2x2."""
    return prior_position_cov(prior_T_world_body, prior_cov)[:2, :2]


def prior_vertical_sigma(prior_T_world_body: np.ndarray, prior_cov: np.ndarray) -> float:
    """1-sigma (m) of the prior's height (world up) from :func:`prior_position_cov`."""
    return float(math.sqrt(max(0.0, float(prior_position_cov(prior_T_world_body, prior_cov)[2, 2]))))


def prior_heading_sigma(prior_T_world_body: np.ndarray, prior_cov: np.ndarray) -> float:
    """1-sigma heading uncertainty (rad) of the prior: the body rotation perturbation w
    turns the world z axis by (R w)_z, so var = r3 Sigma_r r3^T with r3 the third row of R."""
    R = np.asarray(prior_T_world_body, np.float64)[:3, :3]
    r3 = R[2, :]
    return float(math.sqrt(max(0.0, float(r3 @ np.asarray(prior_cov, np.float64)[:3, :3] @ r3))))


def check_prior_cov(prior_cov) -> np.ndarray | None:
    """``prior_cov`` as a 6x6 float array (None passes); InputError when it is not a finite 6x6."""
    if prior_cov is None:
        return None
    cov = np.asarray(prior_cov, np.float64)
    if cov.shape != (6, 6) or not np.isfinite(cov).all():
        raise InputError(f"prior_cov must be a finite 6x6 covariance [rx, ry, rz, tx, ty, tz], got shape {cov.shape}")
    return 0.5 * (cov + cov.T)


def match_gsd_m(uav_gsd_m: float, map_gsd_m: float, footprint_width_m: float, config: "LocalizerConfig") -> float:
    """Ground size of one pixel at which both images are matched (before the tile-size limit).

    Rule: about the map's resolution, never upsampling the map more than ``map_upsample_max``
    (a finer match only resamples texture the map does not have, and PnP's tolerance in UAV
    pixels then shrinks below a map pixel) and never finer than the UAV image allows
    (``match_scale`` x its resolution); the UAV frame is downsampled to it, but kept at least
    ``min_match_image_px`` wide (then the map is upsampled further: learned matchers find
    few keypoints in a small image).  With the defaults (2x, 512 px): 640 px frames at 0.22 m
    over a 0.5 m map: 0.25 m; 1000 px frames at 5-7 cm over a 0.5 m map: 0.10-0.14 m (the
    512 px floor); 30 cm frames over a 0.15 m map: 0.30 m (the UAV's own).
    """
    finest = uav_gsd_m / config.match_scale
    g = max(finest, map_gsd_m / config.map_upsample_max)
    g = min(g, footprint_width_m / config.min_match_image_px)
    return float(max(g, finest))


def search_extents_m(cov_en: np.ndarray | None, yaw_rad: float, config: "LocalizerConfig", width_m: float = 0.0) -> tuple[float, float]:
    """Half extents (m) of the search region along the rectified tile's right and up axes:
    ``search_sigma_k`` sigma of the prior's horizontal covariance less ``search_overlap_fraction``
    x the footprint width ``width_m``, each clipped to [min_search_radius_m,
    max_search_radius_m]; ``prior_radius_m`` both without a covariance."""
    if cov_en is None:
        return float(config.prior_radius_m), float(config.prior_radius_m)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    axes = np.array([[c, -s], [s, c]])  # tile right, tile up in (E, N)
    var = np.einsum("ij,jk,ik->i", axes, np.asarray(cov_en, np.float64), axes)
    ext = config.search_sigma_k * np.sqrt(np.maximum(var, 0.0)) - config.search_overlap_fraction * width_m
    ext = np.clip(ext, config.min_search_radius_m, config.max_search_radius_m)
    return float(ext[0]), float(ext[1])


@dataclass(frozen=True)
class TileGeometry:
    """The rectified tile that is matched: ground side, pixels, metres per pixel (both images),
    and the factor the UAV image is resampled by (matching GSD over the UAV's)."""

    side_m: float
    px: int
    gsd_m: float
    match_scale: float


def tile_geometry(width_m: float, radius_m: float, image_width_px: int, map_gsd_m: float, config: "LocalizerConfig",
                  gsd_m: float | None = None) -> TileGeometry:
    """Side = ``footprint_margin`` x footprint width + 2 x ``radius_m``, at ``gsd_m`` (default
    ``match_gsd_m``), the pixels rounded and clipped to [min_tile_px, max_tile_px] (the GSD follows)."""
    uav_gsd = width_m / int(image_width_px)
    if gsd_m is None:
        gsd_m = match_gsd_m(uav_gsd, map_gsd_m, width_m, config)
    side = config.footprint_margin * width_m + 2 * radius_m
    px = int(min(max(config.min_tile_px, 1, round(side / gsd_m)), max(config.max_tile_px, config.min_tile_px)))
    return TileGeometry(side, px, side / px, uav_gsd / (side / px))


@dataclass(frozen=True)
class SearchLayout:
    """How a search region is matched: ``mode`` single | tiles | coarse, the matching GSD, and
    the tile centres as offsets (right, up; metres in the rectified frame) with each tile's half extent."""

    mode: str
    gsd_m: float
    offsets_m: tuple
    half_extent_m: float


def _odd_ceil(x: float) -> int:
    n = max(1, int(math.ceil(x - 1e-9)))
    return n if n % 2 else n + 1


def search_layout(width_m: float, extents_m: tuple[float, float], gsd_m: float, config: "LocalizerConfig") -> SearchLayout:
    """One tile (footprint margin + the search extents) when it fits ``max_tile_px`` at
    ``gsd_m``; else a grid of tiles of the largest search radius that fits (odd counts, so the
    prior's centre is the first tried; ``search_mode: tiles``, or ``auto`` while they number
    at most ``max_search_tiles``, the GSD coarsened in x1.25 steps until they do); else one
    tile at a resolution lowered to fit (``coarse``)."""
    hx, hy = extents_m
    foot = config.footprint_margin * width_m
    half = max(hx, hy)
    if (foot + 2 * half) / gsd_m <= config.max_tile_px:
        return SearchLayout("single", gsd_m, ((0.0, 0.0),), half)
    coarse_gsd = (foot + 2 * half) / config.max_tile_px
    # too many tiles at gsd_m: coarser steps (x 1.25) until they fit, before one coarse tile
    g = gsd_m
    while config.search_mode != "coarse" and g < coarse_gsd:
        capacity = 0.5 * (config.max_tile_px * g - foot)
        if capacity > 0.05 * foot:
            nx, ny = _odd_ceil(hx / capacity), _odd_ceil(hy / capacity)
            if config.search_mode == "tiles" or nx * ny <= config.max_search_tiles:
                sub = max(hx / nx, hy / ny)
                xs = [-hx + (2 * i + 1) * hx / nx for i in range(nx)]
                ys = [-hy + (2 * j + 1) * hy / ny for j in range(ny)]
                offsets = sorted(((x, y) for x in xs for y in ys), key=lambda o: (math.hypot(*o), o))
                return SearchLayout("tiles", g, tuple(offsets), sub)
        g *= 1.25
    return SearchLayout("coarse", coarse_gsd, ((0.0, 0.0),), half)



@dataclass(frozen=True)
class HeightChoice:
    """The height above the DEM a frame is localized at, and why (``height_rule`` in the extras)."""

    agl_m: float  # the height used for the footprint and the adapter's prior (NaN: refused)
    rule: str  # prior: the prior's own | clamped: raised into the plausible band | refused

    @property
    def usable(self) -> bool:
        return self.rule != "refused"


def _normal_cdf(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def _normal_pdf(x: float) -> float:
    return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def plausible_agl(agl_prior_m: float, sigma_up_m: float, config: "LocalizerConfig") -> HeightChoice:
    """The height above ground to localize at, from the prior's height and its vertical 1-sigma.

    A prior at least ``min_agl_m`` above the DEM is used as it is.  Below it (an estimator's
    predicted height drifts while it dead-reckons), the prior is conditioned on the plausible
    band ``[min_agl_m, min(agl + k sigma, max_agl_m)]`` (k = ``search_sigma_k``): the height
    used is the mean of the prior's Gaussian truncated to that band, so the footprint is
    the one the prior itself makes likeliest; the adapter's scale (within
    ``adapter_scale_band``) and PnP then measure the real height.  Refused when there is no
    vertical sigma (no covariance) or when even k sigma above the prior is below ``min_agl_m``.
    """
    lo = float(config.min_agl_m)
    if agl_prior_m >= lo:
        return HeightChoice(float(agl_prior_m), "prior")
    if not (math.isfinite(sigma_up_m) and sigma_up_m > 0 and math.isfinite(agl_prior_m)):
        return HeightChoice(float("nan"), "refused")
    hi = min(agl_prior_m + config.search_sigma_k * sigma_up_m, float(config.max_agl_m))
    if hi < lo:
        return HeightChoice(float("nan"), "refused")
    a, b = (lo - agl_prior_m) / sigma_up_m, (hi - agl_prior_m) / sigma_up_m  # a < b <= k: no underflow
    mass = _normal_cdf(b) - _normal_cdf(a)
    mean = agl_prior_m + sigma_up_m * (_normal_pdf(a) - _normal_pdf(b)) / mass if mass > 0 else 0.5 * (lo + hi)
    return HeightChoice(float(min(max(mean, lo), hi)), "clamped")
