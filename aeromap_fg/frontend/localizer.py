"""One UAV frame + map priors -> a metric 6-DoF body-pose measurement (the AeroMap3D front end).

Per frame: the prior pose fixes a north-up map tile around the prior position sized from
the prior height above the DEM and the camera's field of view; the scale-yaw adapter (or
the prior heading, with ``adapter: none``) gives the rectification; the rectified tile is
rendered at the UAV image's ground resolution and matched; tile pixels go back to the
map through ``MapTile.tile_to_map``; matches on OSM buildings are dropped, the rest lifted
on the DEM; RANSAC-PnP + LM refinement gives the camera pose and its covariance, which
the gimbal extrinsics carry to the body.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import cv2
import numpy as np

from aeromap_fg.config import from_dict
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.frontend.baselines import BASELINES, footprint_pnp_pose, homography_pose
from aeromap_fg.frontend.covariance import camera_to_body_covariance
from aeromap_fg.frontend.lifting import BuildingMask, lean_px, lift_matches
from aeromap_fg.frontend.matchers import Matcher, Matches, make_matcher
from aeromap_fg.frontend.pnp import DEFAULT_SOLVER, SOLVERS, solve_pnp
from aeromap_fg.frontend.verification import verify
from aeromap_fg.lie import inv_T
from aeromap_fg.types import PoseMeasurement

log = logging.getLogger(__name__)

#: Extras columns every measurement carries (``docs/formats.md``, measurements CSV).
EXTRA_COLUMNS = [
    "n_raw", "n_masked", "n_inliers", "reproj_rmse_px", "sigma_px", "adapter_scale", "adapter_yaw_deg",
    "adapter_confidence", "tile_size_m", "tile_px", "match_scale", "lat", "lon", "h", "ms_adapter", "ms_matching", "ms_pnp", "ms_total", "yaw_hypotheses", "yaw_offset_deg",
    "search_radius_m", "uav_gsd_m", "match_gsd_m", "map_gsd_m", "pnp_threshold_uav_px", "search_mode", "search_tiles",
    "heading_sigma_deg", "rectification", "footprint_on_map", "n_vegetation",
]  # fmt: skip


@dataclass
class LocalizerConfig:
    """Front-end settings (YAML presets in ``configs/frontend/``)."""

    matcher: str = "auto"
    matcher_config: dict = field(default_factory=dict)
    adapter: str = "none"  # none | fourier-mellin | learned | any registered adapter
    adapter_config: dict = field(default_factory=dict)
    use_prior_heading: bool = True  # adapter none: rectify with the prior heading (else north-up)
    # withhold every heading: the adapter gets none, its yaw (or north-up) rectifies the tile,
    # the yaw check turns it (a metadata heading can be a half turn off)
    no_heading: bool = False
    # a prior covariance whose heading 1-sigma is at most this trusts the prior heading: the
    # adapter's yaw is not needed (its scale still is); above it, or without a covariance, the
    # adapter's yaw rectifies the tile
    heading_trust_sigma_deg: float = 15.0
    adapter_tile_px: int = 256  # north-up tile handed to the adapter
    adapter_tile_margin: float = 1.5  # its side = margin x footprint diagonal
    min_adapter_confidence: float = 0.0  # below: fall back to the prior heading / scale
    # the adapter's footprint over the one the altitude prior expects must lie in this band,
    # else its scale is refused and the prior's used (a 0.016 scale once gave a 38 x 21 px image)
    adapter_scale_band: tuple = (0.5, 2.0)
    # a rectification (any adapter, also none: a metadata heading can be a half turn off) with
    # fewer PnP inliers than this is also tried turned by each of yaw_check_offsets_deg (its yaw
    # ambiguities), in order until one reaches it, and the best kept; 0 = never; skipped for
    # rotation-invariant matchers (sift)
    # (eval/registration.py NAME+flip, NAME+turns)
    yaw_check_inliers: int = 30
    # 180: the log-polar spectrum's point symmetry; 90 / 270: street grids and field patterns
    # (why these: docs/experiments.md, "yaw check")
    yaw_check_offsets_deg: tuple = (90.0, 180.0, 270.0)
    osm_mask: bool = True  # drop matches on OSM buildings before lifting
    vegetation_mask: bool = True  # also drop matches on the site's vegetation layer (tree crowns)
    vegetation_dilate_m: float = 1.0
    osm_dilate_m: float = 2.0  # grow the mask by this much (OSM misregistration, facades)
    # sweep the mask along the orthophoto's building lean (site.yaml satellite_view) for roofs
    # up to this height (0 = footprints only; a site without satellite_view has no lean); off by
    # default, because it did not help (docs/experiments.md, "lean sweep")
    osm_lean_height_m: float = 0.0
    footprint_margin: float = 1.4  # rectified tile side = margin x footprint width + 2 x search radius
    prior_radius_m: float = 25.0  # search radius when localize() gets no prior covariance
    # with a prior covariance: the search radius is search_sigma_k x the horizontal 1-sigma
    # semi-major axis (sqrt of the largest eigenvalue of R Sigma_t R^T, upper-left 2x2),
    # clipped to [min_search_radius_m, max_search_radius_m]
    search_sigma_k: float = 3.0
    # the footprint may stick out of the tile by this fraction of its width and still match:
    # the extents shrink by it (a 200 m footprint needs no tile holding its whole 3-sigma region)
    search_overlap_fraction: float = 0.25
    min_search_radius_m: float = 5.0
    max_search_radius_m: float = 150.0
    # a search region larger than one tile of max_tile_px at the matching resolution:
    # auto = several tiles (centre first) while they number at most max_search_tiles, else
    # coarse (one tile, the matching resolution lowered to fit); tiles | coarse force one
    search_mode: str = "auto"
    max_search_tiles: int = 9
    min_footprint_on_map: float = 0.25  # fraction of the prior footprint on the map, else prior_outside_map
    # matching resolution (see match_gsd_m): at most match_scale x the UAV resolution, the map
    # upsampled at most map_upsample_max times, the UAV image at least min_match_image_px wide
    match_scale: float = 1.0
    map_upsample_max: float = 2.0
    min_match_image_px: int = 512
    min_tile_px: int = 128
    max_tile_px: int = 1024
    min_agl_m: float = 5.0
    prefilter: str = "none"  # none | fundamental | homography (MAGSAC) before PnP
    prefilter_threshold_px: float = 6.0  # pixels at the matching resolution
    baseline: str = "none"  # none (dense DEM-PnP) | homography | footprint-pnp
    pnp_solver: str = DEFAULT_SOLVER
    # RANSAC-PnP inlier threshold in pixels at the matching resolution (ground metres: this x
    # match_gsd_m); PnP measures UAV pixels, so it is scaled by match_gsd / uav_gsd
    pnp_threshold_px: float = 4.0
    pnp_max_iters: int = 10000
    min_matches: int = 12
    min_inliers: int = 12
    min_sigma_px: float = 0.5
    max_prior_offset_m: float = 0.0  # reject poses this far from the prior (0: half the tile side)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.baseline not in ("none", *BASELINES):
            raise ConfigError(f"frontend.baseline must be none, {', '.join(BASELINES)}; got {self.baseline!r}")
        if self.pnp_solver not in SOLVERS:
            raise ConfigError(f"frontend.pnp_solver must be one of {', '.join(SOLVERS)}; got {self.pnp_solver!r}")
        if self.prefilter not in ("none", "fundamental", "homography"):
            raise ConfigError(f"frontend.prefilter must be none, fundamental or homography; got {self.prefilter!r}")
        if not (0.05 <= self.match_scale <= 2.0):
            raise ConfigError(f"frontend.match_scale must be in [0.05, 2], got {self.match_scale}")
        if not (self.footprint_margin >= 1.0 and self.adapter_tile_margin >= 1.0):
            raise ConfigError("frontend margins must be >= 1")
        offsets = self.yaw_check_offsets_deg
        try:
            self.yaw_check_offsets_deg = tuple(float(o) for o in (offsets if isinstance(offsets, (list, tuple)) else [offsets]))
        except (TypeError, ValueError):
            raise ConfigError(f"frontend.yaw_check_offsets_deg must be a list of degrees, got {offsets!r}") from None
        if not all(math.isfinite(o) for o in self.yaw_check_offsets_deg) or self.yaw_check_inliers < 0:
            raise ConfigError("frontend.yaw_check_offsets_deg must be finite degrees and yaw_check_inliers >= 0")
        if self.search_mode not in ("auto", "tiles", "coarse"):
            raise ConfigError(f"frontend.search_mode must be auto, tiles or coarse; got {self.search_mode!r}")
        band = self.adapter_scale_band
        try:
            lo, hi = (float(b) for b in band)
        except (TypeError, ValueError):
            raise ConfigError(f"frontend.adapter_scale_band must be [low, high], got {band!r}") from None
        if not (0 < lo <= 1 <= hi < math.inf):
            raise ConfigError(f"frontend.adapter_scale_band must satisfy 0 < low <= 1 <= high, got {band!r}")
        self.adapter_scale_band = (lo, hi)
        positive = {"map_upsample_max": self.map_upsample_max, "search_sigma_k": self.search_sigma_k,
                    "pnp_threshold_px": self.pnp_threshold_px, "min_search_radius_m": self.min_search_radius_m}
        for name, v in positive.items():
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"frontend.{name} must be a positive number, got {v}")
        if not (0.0 <= self.search_overlap_fraction <= 0.5):
            raise ConfigError(f"frontend.search_overlap_fraction must be in [0, 0.5], got {self.search_overlap_fraction}")
        if not (self.max_search_radius_m >= self.min_search_radius_m):
            raise ConfigError("frontend.max_search_radius_m must be >= min_search_radius_m")
        if self.max_search_tiles < 1 or self.min_match_image_px < 16 or not (0 <= self.min_footprint_on_map <= 1):
            raise ConfigError("frontend: max_search_tiles >= 1, min_match_image_px >= 16, 0 <= min_footprint_on_map <= 1")

    @classmethod
    def from_mapping(cls, data: dict | None) -> "LocalizerConfig":
        return from_dict(cls, data, "frontend")


@dataclass
class RegistrationAttempt:
    """One rectification hypothesis matched and solved: its status, pose (or None) and extras."""

    status: str
    result: object  # PnPResult | None (baselines return the same record)
    extras: dict

    @property
    def n_inliers(self) -> int:
        return 0 if self.result is None else int(self.result.n_inliers)


def adapter_estimate_usable(scale: float, yaw_rad: float, confidence: float, min_confidence: float) -> bool:
    """An adapter estimate is used only when it is finite, its scale positive and its
    confidence at least ``min_confidence``; otherwise the rectification falls back to the
    prior heading and footprint."""
    return bool(np.isfinite(scale) and scale > 0 and np.isfinite(yaw_rad) and confidence >= min_confidence)


def yaw_check_attempts(attempt, offsets_deg, n_inliers, enough: int) -> list[tuple[float, object]]:
    """The yaw check's order of work: ``attempt(0)``, then ``attempt(offset)`` for each of
    ``offsets_deg`` until the latest one has ``n_inliers(result) >= enough``; returns every
    (offset, result) tried.  The caller keeps the best (the localizer by PnP inliers,
    ``eval/registration.py`` by homography inliers)."""
    tried = [(0.0, attempt(0.0))]
    for offset in offsets_deg:
        if n_inliers(tried[-1][1]) >= enough:
            break
        tried.append((float(offset), attempt(float(offset))))
    return tried


def prior_horizontal_cov(prior_T_world_body: np.ndarray, prior_cov: np.ndarray) -> np.ndarray:
    """World E/N covariance (2x2, m^2) of a prior pose whose 6x6 covariance is in the body
    frame's right-perturbation tangent [rx, ry, rz, tx, ty, tz]: ``R Sigma_t R^T``, upper-left 2x2."""
    R = np.asarray(prior_T_world_body, np.float64)[:3, :3]
    cov_t = np.asarray(prior_cov, np.float64)[3:, 3:]
    return (R @ cov_t @ R.T)[:2, :2]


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


def adapter_scale_in_band(adapter_width_m: float, prior_width_m: float, band: tuple[float, float]) -> bool:
    """Whether an adapter's footprint width is within ``band`` (low, high) of the one the
    altitude prior expects (``adapter_scale_band``); outside it the prior's is used."""
    ratio = adapter_width_m / prior_width_m if prior_width_m > 0 else float("nan")
    return bool(math.isfinite(ratio) and band[0] <= ratio <= band[1])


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
    ``match_gsd_m``), the pixels clipped to [min_tile_px, max_tile_px] (the GSD follows)."""
    uav_gsd = width_m / int(image_width_px)
    if gsd_m is None:
        gsd_m = match_gsd_m(uav_gsd, map_gsd_m, width_m, config)
    side = config.footprint_margin * width_m + 2 * radius_m
    px = int(min(max(config.min_tile_px, round(side / gsd_m)), max(config.max_tile_px, config.min_tile_px)))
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
class Rectification:
    """The tile's rectification for one frame and where each part came from."""

    width_m: float  # ground width the tile treats as the UAV image's
    yaw_rad: float  # heading of the image top
    adapter_scale: float  # the adapter's raw scale (NaN: none or unusable)
    confidence: float
    source: str  # "<yaw from>/<scale from>": yaw adapter | prior | north; scale adapter | prior | refused


class Localizer:
    """``localize(image, t_capture, gimbal_rpy_deg, prior_T_world_body, prior_cov=None) -> PoseMeasurement``."""

    def __init__(self, site, camera, config: LocalizerConfig | dict | None = None, matcher: Matcher | None = None, adapter=None):
        """``matcher`` / ``adapter``: ready objects overriding the configured names (tests, sweeps)."""
        self.site = site
        self.camera = camera
        self.config = config if isinstance(config, LocalizerConfig) else LocalizerConfig.from_mapping(config)
        cfg = self.config
        self.K = np.asarray(camera.K, np.float64)
        self.dist = None if getattr(camera, "dist", None) is None else np.asarray(camera.dist, np.float64)
        self.matcher = matcher if matcher is not None else make_matcher(cfg.matcher, **cfg.matcher_config)
        self.adapter = adapter
        self._AdapterPrior = None
        if adapter is not None or cfg.adapter != "none":
            try:
                from aeromap_fg.frontend.adapters import AdapterPrior, make_adapter
            except ImportError as exc:
                if adapter is None:
                    raise ConfigError(f"frontend.adapter {cfg.adapter!r}: the adapters package is unavailable ({exc})") from None
                AdapterPrior, make_adapter = SimpleNamespace, None
            if adapter is None:
                self.adapter = make_adapter(cfg.adapter, **cfg.adapter_config)
            self._AdapterPrior = AdapterPrior
        gsd = site.grid.gsd_m
        dilate_px = int(round(cfg.osm_dilate_m / gsd))
        lean = lean_px(site.satellite_view, cfg.osm_lean_height_m, gsd)
        self.building_mask = BuildingMask(site.buildings, dilate_px, lean) if cfg.osm_mask else None
        # Site.vegetation (tree crowns lift onto the bare earth as roofs do); absent on older sites
        vegetation = getattr(site, "vegetation", None)
        self.vegetation_mask = None
        if cfg.vegetation_mask and vegetation is not None and np.any(vegetation):
            self.vegetation_mask = BuildingMask(vegetation, int(round(cfg.vegetation_dilate_m / gsd)))
        self._dem_median = float(np.nanmedian(site.dem)) if np.isfinite(site.dem).any() else 0.0

    # --- geometry of the tile -------------------------------------------------------------
    def ground_height(self, e: float, n: float) -> float:
        h = float(self.site.height(e, n))
        return h if math.isfinite(h) else self._dem_median

    def nadir_gsd_m(self, agl_m: float) -> float:
        """Ground size of one UAV pixel at the image centre for a nadir view."""
        return agl_m / float(np.sqrt(self.K[0, 0] * self.K[1, 1]))

    def search_radius_m(self, prior_T: np.ndarray, prior_cov: np.ndarray | None) -> float:
        """Horizontal search radius around the prior: ``prior_radius_m`` without a covariance,
        else ``search_sigma_k`` x the 1-sigma semi-major axis, clipped to the configured band."""
        cfg = self.config
        if prior_cov is None:
            return float(cfg.prior_radius_m)
        sigma_major = math.sqrt(max(0.0, float(np.linalg.eigvalsh(prior_horizontal_cov(prior_T, prior_cov))[-1])))
        return float(np.clip(cfg.search_sigma_k * sigma_major, cfg.min_search_radius_m, cfg.max_search_radius_m))

    def footprint_on_map(self, e: float, n: float, width_m: float, heading_rad: float) -> float:
        """Fraction of the UAV footprint (``width_m`` wide, the image's aspect, turned to
        ``heading_rad``) that lies on the map, from a 9 x 9 grid of points."""
        aspect = int(self.camera.height) / int(self.camera.width)
        u, v = np.meshgrid(np.linspace(-0.5, 0.5, 9), np.linspace(-0.5, 0.5, 9))
        x, y = u.ravel() * width_m, v.ravel() * width_m * aspect
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        return float(np.mean(self.site.grid.contains(e + x * c + y * s, n - x * s + y * c)))

    def rectification(self, image: np.ndarray, prior_T: np.ndarray, agl_m: float) -> tuple[float, float, float, float]:
        """(footprint width m, heading rad, adapter scale, confidence) for this frame: ``rectify``
        with the prior body's heading (withheld with ``no_heading``), not trusted."""
        heading = None if self.config.no_heading else heading_of(prior_T[:3, :3])
        r = self.rectify(image, prior_T, agl_m, heading, False)
        return r.width_m, r.yaw_rad, r.adapter_scale, r.confidence

    def rectify(self, image: np.ndarray, prior_T: np.ndarray, agl_m: float, heading_rad: float | None,
                trust_heading: bool = False) -> Rectification:
        """The tile's rectification: footprint width from the altitude prior or the adapter's
        scale (refused outside ``adapter_scale_band``), heading from the prior (``heading_rad``;
        None = withheld) when trusted or without an adapter, else the adapter's yaw.

        The footprint width is the ground width of the UAV image (its ``width`` pixels).
        """
        cfg = self.config
        cam_w, cam_h = int(self.camera.width), int(self.camera.height)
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

    # --- one registration: tile, matches, mask + lifting, PnP -----------------------------------
    def _register(self, image: np.ndarray, e0: float, n0: float, width_m: float, yaw: float,
                  radius_m: float | None = None, gsd_m: float | None = None) -> "RegistrationAttempt":
        """Match the tile centred at (``e0``, ``n0``) rectified to heading ``yaw`` (footprint
        ``width_m``, search half extent ``radius_m``) at ``gsd_m`` metres per pixel, and solve
        the camera pose."""
        cfg = self.config
        extras: dict = {"n_raw": 0, "n_masked": 0}

        def failed(reason: str) -> RegistrationAttempt:
            return RegistrationAttempt(reason, None, extras)

        radius_m = cfg.prior_radius_m if radius_m is None else radius_m
        uav_gsd = width_m / int(self.camera.width)
        geo = tile_geometry(width_m, radius_m, int(self.camera.width), self.site.grid.gsd_m, cfg, gsd_m)
        side, px, gsd_m, match_scale = geo.side_m, geo.px, geo.gsd_m, geo.match_scale  # the UAV image is resampled to the tile's GSD
        tile = self.site.tile((e0, n0), side, px, yaw_rad=yaw)
        thr_uav = cfg.pnp_threshold_px * gsd_m / uav_gsd  # matching pixels -> full-resolution UAV pixels
        extras.update(tile_size_m=side, tile_px=px, match_scale=match_scale, match_gsd_m=gsd_m, pnp_threshold_uav_px=thr_uav)

        tm = time.perf_counter()
        if abs(match_scale - 1.0) > 1e-3:
            size = (max(16, round(image.shape[1] * match_scale)), max(16, round(image.shape[0] * match_scale)))
            small = cv2.resize(image, size, interpolation=cv2.INTER_AREA if match_scale < 1 else cv2.INTER_LINEAR)
            matches = self.matcher.match(small, tile.image)
            # back to full-resolution pixel coordinates (pixel centres at integers)
            sx, sy = image.shape[1] / size[0], image.shape[0] / size[1]
            matches = Matches((matches.kpts_uav + 0.5) * [sx, sy] - 0.5, matches.kpts_tile, matches.confidence)
        else:
            sx = sy = 1.0
            matches = self.matcher.match(image, tile.image)
        if len(matches):
            kt = np.round(matches.kpts_tile).astype(int).clip(0, px - 1)
            matches = matches.subset(tile.valid_mask[kt[:, 1], kt[:, 0]])
        extras["ms_matching"] = 1000 * (time.perf_counter() - tm)
        extras["n_raw"] = len(matches)
        if len(matches) < cfg.min_matches:
            return failed("too_few_matches")
        if cfg.prefilter != "none":
            # in matching pixels, where the threshold is defined
            v = verify((matches.kpts_uav + 0.5) / [sx, sy] - 0.5, matches.kpts_tile, cfg.prefilter, cfg.prefilter_threshold_px)
            if not v.ok:
                return failed("verification_failed")
            matches = matches.subset(v.inliers)

        tp = time.perf_counter()
        map_uv = tile.tile_px_to_map_px(matches.kpts_tile)
        # baselines fit their homography in map pixels: one tile pixel is this many map pixels
        thr_map = cfg.pnp_threshold_px * tile.gsd_m / self.site.grid.gsd_m
        if cfg.baseline == "homography":
            heights = self.site.lift_pixels(map_uv[:, 0], map_uv[:, 1])[:, 2]
            h0 = float(np.nanmedian(heights)) if np.isfinite(heights).any() else self._dem_median  # flat ground at the DEM median
            extras["n_masked"] = len(matches)
            result = homography_pose(
                matches.kpts_uav, map_uv, self.site.grid.pixel_to_enu_matrix, h0, self.K, self.dist, thr_map,
                cfg.min_inliers, cfg.min_sigma_px,
            )
        elif cfg.baseline == "footprint-pnp":
            extras["n_masked"] = len(matches)
            result = footprint_pnp_pose(
                matches.kpts_uav, map_uv, (int(self.camera.width), int(self.camera.height)), self.site.lift_pixels,
                self.K, self.dist, thr_map, cfg.min_inliers, cfg.min_sigma_px,
            )
        else:
            lifted = lift_matches(self.site, map_uv, self.building_mask, self.vegetation_mask)
            extras["n_masked"] = int(lifted.keep.sum())
            extras["n_vegetation"] = lifted.n_vegetation
            if lifted.keep.sum() < cfg.min_matches:
                extras["ms_pnp"] = 1000 * (time.perf_counter() - tp)
                return failed("too_few_matches_after_mask")
            result = solve_pnp(
                matches.kpts_uav[lifted.keep], lifted.points_world, self.K, self.dist, cfg.pnp_solver, thr_uav,
                max_iters=cfg.pnp_max_iters, min_inliers=cfg.min_inliers, min_sigma_px=cfg.min_sigma_px, seed=cfg.seed,
            )
        extras["ms_pnp"] = 1000 * (time.perf_counter() - tp)
        return RegistrationAttempt("ok" if result is not None else "pnp_failed", result, extras)

    # --- the measurement ----------------------------------------------------------------------
    def localize(self, image: np.ndarray, t_capture: float, gimbal_rpy_deg, prior_T_world_body: np.ndarray,
                 prior_cov: np.ndarray | None = None) -> PoseMeasurement:
        """One frame's body pose in site ENU, or a failed measurement with its reason.

        ``prior_cov``: the prior's 6x6 covariance (tangent order of ``aeromap_fg.types``); it
        sizes the search region (``search_extents_m``) and says whether the prior heading is
        trusted (``heading_trust_sigma_deg``); None: ``prior_radius_m`` and the adapter's yaw."""
        cfg = self.config
        prior_cov = check_prior_cov(prior_cov)
        t0 = time.perf_counter()
        extras: dict = {"n_raw": 0, "n_masked": 0, "n_inliers": 0}
        prior_T = np.asarray(prior_T_world_body, np.float64)

        def failed(reason: str) -> PoseMeasurement:
            extras["ms_total"] = 1000 * (time.perf_counter() - t0)
            return PoseMeasurement(float(t_capture), np.full((4, 4), np.nan), np.full((6, 6), np.nan), None, reason, extras)

        e0, n0, u0 = (float(x) for x in prior_T[:3, 3])
        agl = u0 - self.ground_height(e0, n0)
        T_body_camera = np.asarray(self.camera.T_body_camera(gimbal_rpy_deg), np.float64)
        heading = None if cfg.no_heading else camera_heading(prior_T[:3, :3], T_body_camera)
        sigma_heading = prior_heading_sigma(prior_T, prior_cov) if prior_cov is not None else float("nan")
        extras.update(heading_sigma_deg=math.degrees(sigma_heading), map_gsd_m=float(self.site.grid.gsd_m))
        if agl >= cfg.min_agl_m:
            # the prior footprint, not its centre, decides whether the map can hold the frame
            on_map = self.footprint_on_map(e0, n0, self.nadir_gsd_m(agl) * int(self.camera.width), heading or 0.0)
            extras["footprint_on_map"] = on_map
            if on_map < max(cfg.min_footprint_on_map, 1e-9):
                return failed("prior_outside_map")
        elif not self.site.grid.contains(e0, n0):
            return failed("prior_outside_map")
        else:
            return failed("prior_below_ground")

        ta = time.perf_counter()
        trusted = heading is not None and math.degrees(sigma_heading) <= cfg.heading_trust_sigma_deg  # NaN: not trusted
        rect = self.rectify(image, prior_T, agl, heading, trusted)
        width_m, yaw = rect.width_m, rect.yaw_rad
        extras["ms_adapter"] = 1000 * (time.perf_counter() - ta)
        uav_gsd = width_m / int(self.camera.width)
        extras.update(adapter_scale=rect.adapter_scale, adapter_yaw_deg=math.degrees(yaw), adapter_confidence=rect.confidence,
                      rectification=rect.source, uav_gsd_m=uav_gsd)
        # An adapter's yaw is 180-degree ambiguous (a log-polar spectrum is point-symmetric),
        # street grids add 90-degree ones and a metadata heading can be a half turn off: when
        # the rectification registers weakly, the turned ones are tried too and the best kept
        # (pointless for a rotation-invariant matcher).
        check = cfg.yaw_check_inliers > 0 and not getattr(self.matcher, "rotation_invariant", False)
        offsets = cfg.yaw_check_offsets_deg if check else ()
        cov_en = None if prior_cov is None else prior_horizontal_cov(prior_T, prior_cov)
        extras["search_radius_m"] = self.search_radius_m(prior_T, prior_cov)
        gsd0 = match_gsd_m(uav_gsd, self.site.grid.gsd_m, width_m, cfg)
        enough = cfg.yaw_check_inliers or 2 * cfg.min_inliers

        def attempt_at(offset_deg: float, centre: tuple[float, float], layout: SearchLayout) -> RegistrationAttempt:
            return self._register(image, centre[0], centre[1], width_m, yaw + math.radians(offset_deg), layout.half_extent_m, layout.gsd_m)

        tried: list[tuple[float, RegistrationAttempt]] = []
        # a square tile turned by a quarter turn covers the same ground, so one layout serves
        # every hypothesis; the prior's centre is tried first, then the other tiles nearest first
        layout = search_layout(width_m, search_extents_m(cov_en, yaw, cfg, width_m), gsd0, cfg)
        c, s = math.cos(yaw), math.sin(yaw)
        tiles_tried = 0
        for dx, dy in layout.offsets_m:
            e, n = e0 + dx * c + dy * s, n0 - dx * s + dy * c
            tiles_tried += 1
            tried += yaw_check_attempts(
                lambda offset, e=e, n=n: self._register(image, e, n, width_m, yaw + math.radians(offset), layout.half_extent_m, layout.gsd_m),
                offsets, lambda a: a.n_inliers, cfg.yaw_check_inliers)
            if max(a.n_inliers for _, a in tried) >= enough:
                break
        offset_used, best = max(tried, key=lambda t: (t[1].result is not None, t[1].n_inliers))
        for key in ("ms_matching", "ms_pnp"):
            extras[key] = sum(a.extras.get(key, 0.0) for _, a in tried)
        extras.update({k: v for k, v in best.extras.items() if k not in ("ms_matching", "ms_pnp")})
        extras.update(yaw_hypotheses=len(tried), yaw_offset_deg=offset_used, search_mode=layout.mode, search_tiles=tiles_tried)
        if best.result is None:
            return failed(best.status)
        result = best.result
        extras.update(n_inliers=result.n_inliers, reproj_rmse_px=result.rmse_px, sigma_px=result.sigma_px)
        if result.n_inliers < cfg.min_inliers:
            return failed("too_few_inliers")

        T_world_body = result.T_world_camera @ inv_T(T_body_camera)
        cov_body = camera_to_body_covariance(result.cov_camera, T_body_camera)
        gate = cfg.max_prior_offset_m or 0.5 * cfg.footprint_margin * width_m + max(search_extents_m(cov_en, yaw, cfg, width_m))
        if np.linalg.norm(T_world_body[:2, 3] - prior_T[:2, 3]) > gate:
            return failed("pose_far_from_prior")
        lat, lon, h = self.site.frame.enu_to_wgs84(*T_world_body[:3, 3])
        extras.update(lat=float(lat), lon=float(lon), h=float(h))
        extras["ms_total"] = 1000 * (time.perf_counter() - t0)
        return PoseMeasurement(float(t_capture), T_world_body, cov_body, None, "ok", extras)
