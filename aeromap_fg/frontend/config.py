"""The front end's settings: one typed record, the keys of ``configs/frontend/*.yaml``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from aeromap_fg.config import from_dict
from aeromap_fg.errors import ConfigError
from aeromap_fg.frontend.photometric import ANTIALIAS, NORMALISE
from aeromap_fg.frontend.pnp import DEFAULT_SOLVER, SOLVERS

DEFAULT_POSE_SOLVER = "dem-pnp"
#: keys whose value is one of a fixed set
_CHOICES = {"antialias": ANTIALIAS, "normalise": NORMALISE, "pnp_solver": SOLVERS,
            "prefilter": ("none", "fundamental", "homography"), "search_mode": ("auto", "tiles", "coarse"),
            "map_feature_cache": ("off", "memory", "disk"), "building_lift": ("drop", "dsm"),
            "vegetation_lift": ("drop", "dsm"), "yaw_check_turns": ("tile", "frame")}
#: keys that must be finite and > 0
_POSITIVE = ("map_upsample_max", "search_sigma_k", "pnp_threshold_px", "min_search_radius_m", "clahe_clip")
#: (low, high) key pairs of a range
_ORDERED = (("min_search_radius_m", "max_search_radius_m"), ("min_agl_m", "max_agl_m"))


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
    # (the registration bench's NAME+flip, NAME+turns modes)
    yaw_check_inliers: int = 30
    # 180: the log-polar spectrum's point symmetry; 90 / 270: street grids and field patterns
    # (why these: docs/experiments.md, "yaw check")
    yaw_check_offsets_deg: tuple = (90.0, 180.0, 270.0)
    # what the yaw check turns: tile (the tile rendered at each turned heading, as before
    # December 2026: measured with every learned matcher) or frame (the UAV frame turned, each
    # tile rendered and detected once per frame: the fast preset; a matcher that is not
    # rotation-equivariant sees another input, results/frontend_timing/fast_learned/README.md)
    yaw_check_turns: str = "tile"
    osm_mask: bool = True  # drop matches on OSM buildings before lifting
    # what becomes of the matches inside the building mask: drop (the paper's rule: a bare-earth
    # DEM lifts a roof to the ground) or dsm (lift them on the site's surface model, dsm.tif,
    # along the orthophoto's line of sight; docs/online_frontend.md); dsm needs osm_mask
    building_lift: str = "drop"
    vegetation_mask: bool = True  # also drop matches on the site's vegetation layer (tree crowns)
    vegetation_dilate_m: float = 1.0
    # what becomes of the matches inside the vegetation mask: drop (a bare-earth DEM lifts a crown
    # to the ground) or dsm (lift them on dsm.tif along the line of sight, as building_lift: dsm
    # does roofs; docs/online_frontend.md); dsm needs vegetation_mask
    vegetation_lift: str = "drop"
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
    # registrations (tiles x yaw turns) matched for one frame at most, tiles nearest first: the
    # search stops at the first strong one anyway, so this bounds only frames that register
    # weakly everywhere.  36 = the default max_search_tiles x (1 + 3 turns), i.e. no cap with the
    # defaults (a preset with more tiles, fast, is capped by it); with screening it bounds the
    # full registrations only; a lower cap trades found frames for latency (docs/architecture.md)
    max_registrations: int = 36
    # a matcher with features apart from images (xfeat-lighterglue, sift): when the prior's own
    # hypothesis (centre tile, no turn) registers weakly, every other (search tile, yaw turn) is
    # scored by a cheap match (the matchers' screen_matches: mutual nearest neighbours of the
    # screen_keypoints strongest features, kept by one similarity) and only the best
    # screen_registrations are registered in full; 0 = no screening, every hypothesis in turn
    screen_registrations: int = 0
    screen_keypoints: int = 512
    # the screening's tiles and frame at this many times the matching GSD (>= 1): a tile's
    # detection costs about its pixels, and a ranking needs less detail than a pose
    screen_gsd_factor: float = 2.0
    # a screened hypothesis is registered against the tile's features inside the frame's
    # footprint that the screening's similarity placed, grown by this fraction of the frame's
    # size on each side (fewer tile keypoints: the learned matcher's cost falls with N x M);
    # negative = the whole tile
    screen_crop_margin: float = -1.0
    # ... only where the screening similarity scales the frame within this band (else the whole
    # tile): at one GSD the right placement scales by about 1 (the adapter's or the altitude
    # prior's error aside)
    screen_crop_scale_band: tuple = (0.0, math.inf)
    min_footprint_on_map: float = 0.25  # fraction of the prior footprint on the map, else prior_outside_map
    # matching resolution (see match_gsd_m): at most match_scale x the UAV resolution, the map
    # upsampled at most map_upsample_max times, the UAV image at least min_match_image_px wide
    match_scale: float = 1.0  # in [0.05, 2]
    map_upsample_max: float = 2.0  # > 0
    min_match_image_px: int = 512  # >= 16
    # photometric preprocessing before matching (frontend.photometric): antialias area = a box
    # resize; psf = the frame blurred first to the map's blur, map_psf_sigma_px map pixels (the
    # satellite's optics plus its pixel box); normalise none | clahe | meanstd | histmatch
    antialias: str = "area"
    map_psf_sigma_px: float = 0.65  # >= 0
    normalise: str = "none"
    clahe_clip: float = 2.0  # > 0, clahe only
    clahe_cell_px: int = 64  # CLAHE cell side in matching pixels (equal ground in frame and tile)
    # a rotation-invariant matcher that matches features apart from images (sift): the map's
    # features are computed once per site in chunks of map_feature_chunk_px at fixed matching
    # resolutions (the map GSD over powers of 2**(1/4), the matching GSD snapped to the finest
    # not finer) and cropped per registration (frontend.map_features): memory = for the
    # Localizer's life; disk = also kept in map_feature_dir (default $AEROMAP_FG_CACHE/map_features
    # or ~/.cache/aeromap_fg/map_features), named by the map's pixels and the matcher's
    # settings; off = a tile rendered and detected per registration.  Off by default: it pays
    # where frames revisit the map and costs where they do not (measured in
    # results/frontend/real_imagery.md, section 7)
    map_feature_cache: str = "off"
    map_feature_dir: str | None = None
    # >= 64; a chunk (with its 64 px margins) no larger than a tile, so the matcher's keypoint
    # cap per chunk keeps at least a tile's density of features (larger chunks lost matches)
    map_feature_chunk_px: int = 512
    min_tile_px: int = 128  # the matched tile's pixels are clipped to [min_tile_px, max_tile_px]
    max_tile_px: int = 1024  # (a larger search region: search_mode)
    # plausible heights above the DEM; a prior below min_agl_m is localized at a height its
    # vertical k-sigma (search_sigma_k) reaches, or refused (search.plausible_agl)
    min_agl_m: float = 5.0  # metres above the DEM
    max_agl_m: float = 3000.0  # >= min_agl_m; bounds only a raised height
    prefilter: str = "none"  # none | fundamental | homography (MAGSAC) before PnP
    prefilter_threshold_px: float = 6.0  # pixels at the matching resolution
    # the last step of a registration, by name (plugins.POSE_SOLVERS): dem-pnp | homography |
    # footprint-pnp | a plug-in; pose_solver_config: its options
    pose_solver: str | None = None  # None: the one ``baseline`` names, else dem-pnp (resolved on construction)
    pose_solver_config: dict = field(default_factory=dict)
    baseline: str = "none"  # the former name of pose_solver (users' YAMLs): none = dem-pnp
    pnp_solver: str = DEFAULT_SOLVER
    # RANSAC-PnP inlier threshold in pixels at the matching resolution (ground metres: this x
    # match_gsd_m); PnP measures UAV pixels, so it is scaled by match_gsd / uav_gsd
    pnp_threshold_px: float = 4.0
    pnp_max_iters: int = 10000  # RANSAC trials at most
    min_matches: int = 12  # fewer (after the tile, the prefilter or the masks): too_few_matches*
    min_inliers: int = 12  # fewer PnP (or homography) inliers: pnp_failed / too_few_inliers
    min_sigma_px: float = 0.5  # floor of the pixel residual scale the covariance is built from
    max_prior_offset_m: float = 0.0  # reject poses this far from the prior (0: half the tile side)
    seed: int = 0  # RANSAC's seed: runs are reproducible

    def __post_init__(self) -> None:
        if isinstance(self.map_feature_cache, bool):  # YAML 1.1 reads an unquoted off / on as a boolean
            self.map_feature_cache = "memory" if self.map_feature_cache else "off"
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ConfigError(f"frontend.{name} must be one of {', '.join(allowed)}; got {getattr(self, name)!r}")
        if self.building_lift == "dsm" and not self.osm_mask:
            raise ConfigError("frontend.building_lift: dsm lifts the matches inside the building mask: it needs osm_mask: true")
        if self.vegetation_lift == "dsm" and not self.vegetation_mask:
            raise ConfigError("frontend.vegetation_lift: dsm lifts the matches inside the vegetation mask: it needs "
                              "vegetation_mask: true")
        self._resolve_pose_solver()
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
        band = self.adapter_scale_band
        try:
            lo, hi = (float(b) for b in band)
        except (TypeError, ValueError):
            raise ConfigError(f"frontend.adapter_scale_band must be [low, high], got {band!r}") from None
        if not (0 < lo <= 1 <= hi < math.inf):
            raise ConfigError(f"frontend.adapter_scale_band must satisfy 0 < low <= 1 <= high, got {band!r}")
        self.adapter_scale_band = (lo, hi)
        band = self.screen_crop_scale_band
        try:
            lo, hi = (float(b) for b in band)
        except (TypeError, ValueError):
            raise ConfigError(f"frontend.screen_crop_scale_band must be [low, high], got {band!r}") from None
        if not (0 <= lo <= 1 <= hi):
            raise ConfigError(f"frontend.screen_crop_scale_band must satisfy 0 <= low <= 1 <= high, got {band!r}")
        self.screen_crop_scale_band = (lo, hi)
        for name in _POSITIVE:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"frontend.{name} must be a positive number, got {v}")
        if not (0.0 <= self.search_overlap_fraction <= 0.5):
            raise ConfigError(f"frontend.search_overlap_fraction must be in [0, 0.5], got {self.search_overlap_fraction}")
        for low, high in _ORDERED:
            if not getattr(self, high) >= getattr(self, low):
                raise ConfigError(f"frontend.{high} must be >= {low}")
        if not (math.isfinite(self.map_psf_sigma_px) and self.map_psf_sigma_px >= 0) or self.clahe_cell_px < 8:
            raise ConfigError(f"frontend.map_psf_sigma_px must be >= 0 and clahe_cell_px >= 8, got "
                              f"{self.map_psf_sigma_px}, {self.clahe_cell_px}")
        if self.map_feature_chunk_px < 64:
            raise ConfigError(f"frontend.map_feature_chunk_px must be >= 64, got {self.map_feature_chunk_px}")
        if not math.isfinite(self.screen_crop_margin):
            raise ConfigError(f"frontend.screen_crop_margin must be finite (negative: off), got {self.screen_crop_margin}")
        if self.screen_registrations < 0 or self.screen_keypoints < 8 or not (math.isfinite(self.screen_gsd_factor)
                                                                              and self.screen_gsd_factor >= 1):
            raise ConfigError(f"frontend: screen_registrations >= 0, screen_keypoints >= 8 and screen_gsd_factor >= 1, got "
                              f"{self.screen_registrations}, {self.screen_keypoints}, {self.screen_gsd_factor}")
        if self.max_search_tiles < 1 or self.max_registrations < 1 or self.min_match_image_px < 16 \
                or not (0 <= self.min_footprint_on_map <= 1):
            raise ConfigError("frontend: max_search_tiles >= 1, max_registrations >= 1, min_match_image_px >= 16, "
                              "0 <= min_footprint_on_map <= 1")

    def _resolve_pose_solver(self) -> None:
        """``baseline`` (the former key) names the pose solver when set; an unknown name is a PluginError."""
        from aeromap_fg.plugins import POSE_SOLVERS

        from_baseline = None if self.baseline == "none" else self.baseline
        if from_baseline is not None and self.pose_solver is not None and self.pose_solver != from_baseline:
            raise ConfigError(f"frontend.baseline {self.baseline!r} and pose_solver {self.pose_solver!r} disagree; "
                              "set pose_solver only")
        self.pose_solver = self.pose_solver or from_baseline or DEFAULT_POSE_SOLVER
        POSE_SOLVERS.get(self.pose_solver)  # PluginError naming the known ones

    @classmethod
    def from_mapping(cls, data: dict | None) -> "LocalizerConfig":
        return from_dict(cls, data, "frontend")
