"""One UAV frame + map priors -> a metric 6-DoF body-pose measurement (the AeroMap3D front end).

The orchestration of one frame: the prior pose fixes a map tile around the prior position
sized from the prior height above the DEM and the camera's field of view (``search``); the
scale-yaw adapter (or the prior heading, with ``adapter: none``) gives the rectification
(``rectification``); the rectified tile is rendered at the matching resolution and matched;
tile pixels go back to the map through ``MapTile.tile_to_map``; the pose solver
(``solvers``: DEM-PnP by default, with the OSM / vegetation mask) gives the camera pose and
its covariance, which the gimbal extrinsics carry to the body.  A weak registration is
retried turned (the yaw check) and over further tiles of a large search region.

Other code imports the search-geometry and rectification helpers from here too; they live
in ``frontend.search`` and ``frontend.rectification``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from aeromap_fg.frontend.config import LocalizerConfig
from aeromap_fg.frontend.covariance import camera_to_body_covariance
from aeromap_fg.frontend.lifting import BuildingMask, SurfaceLift, lean_px
from aeromap_fg.frontend.map_features import MapFeatureCache, default_cache_dir
from aeromap_fg.frontend.matchers import Matcher, Matches, make_matcher
from aeromap_fg.frontend.photometric import normalise_pair, psf_sigma_px, resize_for_matching
from aeromap_fg.frontend.pnp import PnPSettings
from aeromap_fg.frontend.rectification import (  # noqa: F401  (re-exported)
    Rectification,
    Rectifier,
    adapter_estimate_usable,
    adapter_scale_in_band,
    build_adapter_prior,
    camera_heading,
    heading_of,
)
from aeromap_fg.frontend.search import (  # noqa: F401  (re-exported)
    SearchLayout,
    TileGeometry,
    check_prior_cov,
    match_gsd_m,
    plausible_agl,
    prior_heading_sigma,
    prior_horizontal_cov,
    prior_vertical_sigma,
    search_extents_m,
    search_layout,
    tile_geometry,
)
from aeromap_fg.frontend.solvers import Correspondences, SolverScene
from aeromap_fg.frontend.verification import verify
from aeromap_fg.lie import inv_T
from aeromap_fg.site.tile import tile_to_ground_matrix
from aeromap_fg.plugins import POSE_SOLVERS
from aeromap_fg.types import EXTRA_COLUMNS, FrontendExtras, PoseMeasurement  # noqa: F401  (EXTRA_COLUMNS re-exported)

log = logging.getLogger(__name__)


@dataclass
class RegistrationAttempt:
    """One rectification hypothesis matched and solved: its status, pose (or None) and extras."""

    status: str
    result: object  # PnPResult | None (every pose solver returns one)
    extras: FrontendExtras  # the attempt's own fields: tile, matches, thresholds, its milliseconds

    @property
    def n_inliers(self) -> int:
        return 0 if self.result is None else int(self.result.n_inliers)


def yaw_check_attempts(attempt, offsets_deg, n_inliers, enough: int) -> list[tuple[float, object]]:
    """The yaw check's order of work: ``attempt(0)``, then ``attempt(offset)`` for each of
    ``offsets_deg`` until the latest one has ``n_inliers(result) >= enough``; returns every
    (offset, result) tried.  The caller keeps the best (the localizer by PnP inliers,
    ``aeromap_fg.benchmarks.registration`` by homography inliers)."""
    tried = [(0.0, attempt(0.0))]
    for offset in offsets_deg:
        if n_inliers(tried[-1][1]) >= enough:
            break
        tried.append((float(offset), attempt(float(offset))))
    return tried


#: matches within this many pixels of the frame's edge are dropped after a turn that is not a
#: quarter turn (its canvas adds a black border, whose edge the detector finds)
TURN_BORDER_PX = 8


def is_quarter_turn(deg: float) -> bool:
    """Whether ``deg`` is a whole number of quarter turns (an exact ``np.rot90``, no border)."""
    q = float(deg) / 90.0
    return abs(q - round(q)) < 1e-9


def turn_frame(image: np.ndarray, deg: float) -> tuple[np.ndarray, np.ndarray]:
    """``image`` turned clockwise by ``deg`` on a canvas that holds all of it (what a tile rendered
    ``deg`` further clockwise shows, turned back), and the 2x3 affine from its pixels back to
    ``image``'s (pixel centres at integers).  Quarter turns are exact (``np.rot90``), others bilinear."""
    h, w = image.shape[:2]
    q = float(deg) / 90.0
    quarter = is_quarter_turn(deg)
    if quarter:
        size = (h, w) if round(q) % 2 else (w, h)
    else:
        c, s = abs(math.cos(math.radians(deg))), abs(math.sin(math.radians(deg)))
        size = (int(math.ceil(w * c + h * s)), int(math.ceil(w * s + h * c)))
    M = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), -float(deg), 1.0)  # image -> turned (OpenCV: + is counter-clockwise)
    M[:, 2] += [(size[0] - 1) / 2 - (w - 1) / 2, (size[1] - 1) / 2 - (h - 1) / 2]
    if not quarter:
        out = cv2.warpAffine(image, M, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    else:
        out = image if round(q) % 4 == 0 else np.ascontiguousarray(np.rot90(image, -int(round(q))))
    return out, cv2.invertAffineTransform(M)


@dataclass(frozen=True)
class MatchingFrame:
    """A UAV frame at the matching resolution: the image, its factors back to full
    resolution, the tile geometry and the registration extras that follow from them."""

    image: np.ndarray
    sx: float
    sy: float
    geometry: TileGeometry
    extras: dict
    screen_factor: float  # the screening resolution is this many times coarser (``screen_gsd_factor``)
    screen_px: int  # the tile's pixels at the screening resolution
    _turns: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def screen_image(self) -> np.ndarray:
        """The image at the screening resolution, made at the first request (only a screened
        search needs it; area resize: ``image`` is already antialiased)."""
        if "screen" not in self._turns:
            f, small = self.screen_factor, self.image
            self._turns["screen"] = small if f == 1 else resize_for_matching(
                small, (max(16, round(small.shape[1] / f)), max(16, round(small.shape[0] / f))), "area", 0.0)
        return self._turns["screen"]

    def turned(self, deg: float, level: str = "full") -> tuple[np.ndarray, np.ndarray]:
        """:func:`turn_frame` of the image (``full``) or the screening image (``screen``), once each."""
        key = (level, float(deg) % 360.0)
        if key not in self._turns:
            self._turns[key] = turn_frame(self.image if level == "full" else self.screen_image, key[1])
        return self._turns[key]


class SearchTile:
    """One search tile of a frame: the rendered ``MapTile`` (None with cached map features),
    its tile -> map pixel matrix, and its features at the matching resolution and at the
    screening one, each computed at the first request."""

    def __init__(self, tile, tile_to_map: np.ndarray, compute_features, compute_screen_features) -> None:
        self.tile, self.tile_to_map = tile, tile_to_map
        self._compute = {"full": compute_features, "screen": compute_screen_features}
        self._features: dict = {}

    def features(self, level: str = "full"):
        if level not in self._features:
            self._features[level] = self._compute[level]()
        return self._features[level]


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
        image_wh = (int(camera.width), int(camera.height))
        self.rectifier = Rectifier(site, image_wh, self.K, cfg, adapter)
        gsd = site.grid.gsd_m
        dilate_px = int(round(cfg.osm_dilate_m / gsd))
        lean = lean_px(site.satellite_view, cfg.osm_lean_height_m, gsd)
        building_mask = BuildingMask(site.buildings, dilate_px, lean) if cfg.osm_mask else None
        # Site.vegetation (tree crowns lift onto the bare earth as roofs do); absent on older sites
        vegetation = getattr(site, "vegetation", None)
        vegetation_mask = None
        if cfg.vegetation_mask and vegetation is not None and np.any(vegetation):
            vegetation_mask = BuildingMask(vegetation, int(round(cfg.vegetation_dilate_m / gsd)))
        self._dem_median = float(np.nanmedian(site.dem)) if np.isfinite(site.dem).any() else 0.0
        self.pose_solver = POSE_SOLVERS.create(cfg.pose_solver, **cfg.pose_solver_config)
        pnp = PnPSettings(solver=cfg.pnp_solver, max_iters=cfg.pnp_max_iters, min_inliers=cfg.min_inliers,
                          min_sigma_px=cfg.min_sigma_px, seed=cfg.seed)
        # map features once per site for a rotation-invariant matcher that can match features
        # apart from images (frontend.map_features); a normalisation depends on each tile
        use_cache = cfg.map_feature_cache != "off" and cfg.normalise == "none" \
            and getattr(self.matcher, "supports_features", False) and getattr(self.matcher, "rotation_invariant", False)
        cache_dir = (cfg.map_feature_dir or default_cache_dir()) if cfg.map_feature_cache == "disk" else None
        self.map_features = MapFeatureCache(site, self.matcher, cfg.map_feature_chunk_px, cache_dir=cache_dir) if use_cache else None
        # roofs / crowns lifted on the surface model instead of dropped (a site without dsm.tif: InputError)
        surface_layers = tuple(layer for layer, rule in (("buildings", cfg.building_lift), ("vegetation", cfg.vegetation_lift))
                               if rule == "dsm")
        surface = SurfaceLift(site) if surface_layers else None
        self.scene = SolverScene(site, self.K, self.dist, image_wh, building_mask, vegetation_mask, self._dem_median,
                                 cfg.min_matches, pnp, surface, surface_layers)
        if cfg.screen_registrations > 0 and not self._uses_features():
            log.warning("screen_registrations is ignored: matcher %s has no features API or normalise is %s "
                        "(the search registers every hypothesis in full)", type(self.matcher).__name__, cfg.normalise)

    @property
    def adapter(self):
        """The scale-yaw adapter (None: ``adapter: none``)."""
        return self.rectifier.adapter

    @property
    def building_mask(self) -> BuildingMask | None:
        return self.scene.building_mask

    @property
    def vegetation_mask(self) -> BuildingMask | None:
        return self.scene.vegetation_mask

    # --- geometry of the tile -------------------------------------------------------------
    def ground_height(self, e: float, n: float) -> float:
        h = float(self.site.height(e, n))
        return h if math.isfinite(h) else self._dem_median

    def nadir_gsd_m(self, agl_m: float) -> float:
        """Ground size of one UAV pixel at the image centre for a nadir view."""
        return self.rectifier.nadir_gsd_m(agl_m)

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
        """The tile's rectification (:meth:`Rectifier.rectify`)."""
        return self.rectifier.rectify(image, prior_T, agl_m, heading_rad, trust_heading)

    # --- one registration: the frame at the matching resolution, a tile, matches, pose solver ----
    def _matching_frame(self, image: np.ndarray, width_m: float, radius_m: float, gsd_m: float) -> "MatchingFrame":
        """The UAV image resampled to the tiles' resolution (one per frame: every tile of a
        layout has the same geometry), with the tile geometry and thresholds in ``extras``."""
        cfg = self.config
        uav_gsd = width_m / int(self.camera.width)
        geo = tile_geometry(width_m, radius_m, int(self.camera.width), self.site.grid.gsd_m, cfg, gsd_m)
        thr_uav = cfg.pnp_threshold_px * geo.gsd_m / uav_gsd  # matching pixels -> full-resolution UAV pixels
        sigma = psf_sigma_px(uav_gsd, geo.gsd_m, self.site.grid.gsd_m, cfg.map_psf_sigma_px) if cfg.antialias == "psf" else 0.0
        extras = dict(tile_size_m=geo.side_m, tile_px=geo.px, match_scale=geo.match_scale, match_gsd_m=geo.gsd_m,
                      pnp_threshold_uav_px=thr_uav, psf_sigma_px=sigma)
        small, sx, sy = image, 1.0, 1.0
        if abs(geo.match_scale - 1.0) > 1e-3 or sigma > 0:
            size = (max(16, round(image.shape[1] * geo.match_scale)), max(16, round(image.shape[0] * geo.match_scale)))
            small = resize_for_matching(image, size, cfg.antialias, sigma)
            sx, sy = image.shape[1] / size[0], image.shape[0] / size[1]
        # screening: the same ground at screen_gsd_factor x the matching GSD
        f = cfg.screen_gsd_factor
        return MatchingFrame(small, sx, sy, geo, extras, f, max(32, round(geo.px / f)))

    def _tile(self, frame: "MatchingFrame", e0: float, n0: float, yaw: float) -> "SearchTile":
        """The tile centred at (``e0``, ``n0``) rectified to heading ``yaw`` at the frame's
        geometry; rendered (or, with cached map features, only placed) once per frame, and at
        the screening resolution (the same ground in ``frame.screen_px`` pixels) when screened."""
        side, px, spx = frame.geometry.side_m, frame.geometry.px, frame.screen_px
        if self.map_features is not None:  # the cached map features need no tile image, only its geometry
            cap = getattr(self.matcher, "max_keypoints", None)
            return SearchTile(None, self.site.grid.enu_to_pixel_matrix @ tile_to_ground_matrix((e0, n0), side, px, yaw),
                              lambda: self.map_features.features_in((e0, n0), side, px, yaw, cap),
                              lambda: self.map_features.features_in((e0, n0), side, spx, yaw, cap))
        tile = self.site.tile((e0, n0), side, px, yaw_rad=yaw)
        screen_tile = lambda: self.site.tile((e0, n0), side, spx, yaw_rad=yaw).image  # noqa: E731
        return SearchTile(tile, tile.tile_to_map, lambda: self.matcher.tile_features(tile.image),
                          lambda: self.matcher.strongest_features(screen_tile(), self.config.screen_keypoints, tile=True))

    def _uses_features(self) -> bool:
        """Match through ``features`` / ``match_features`` (a tile detected once per frame); a
        normalisation depends on both images, so it needs ``match`` on the pair."""
        return getattr(self.matcher, "supports_features", False) and self.config.normalise == "none"

    def _crop(self, frame: "MatchingFrame", tile: "SearchTile", turn_deg: float, placed: np.ndarray):
        """The tile's features inside the frame's footprint (turned by ``turn_deg``) where the
        screening's similarity ``placed`` (screening UAV pixels -> screening tile pixels) put it,
        grown by ``screen_crop_margin`` x the frame's size on each side."""
        feats = tile.features()
        h, w = frame.turned(turn_deg, "screen")[0].shape[:2]
        inv = cv2.invertAffineTransform(placed)
        # tile pixels -> screening tile pixels -> the turned screening frame's pixels
        pts = feats.points * (frame.screen_px / frame.geometry.px) @ inv[:, :2].T + inv[:, 2]
        m = self.config.screen_crop_margin
        keep = np.all((pts >= [-m * w, -m * h]) & (pts <= [(1 + m) * w, (1 + m) * h]), axis=1)
        return feats.subset(keep)

    def _crop_trusted(self, placed: np.ndarray | None) -> bool:
        """Whether a screened hypothesis is registered cropped (``_crop``): the crop is on and the
        screening similarity ``placed`` scales the frame within ``screen_crop_scale_band`` (both
        images are at one GSD, so the right placement scales by about 1; a placement far from it
        is a wrong one, and cropping to it only hides the tile's other ground)."""
        if self.config.screen_crop_margin < 0 or placed is None:
            return False
        lo, hi = self.config.screen_crop_scale_band
        return lo <= math.sqrt(abs(float(np.linalg.det(placed[:, :2])))) <= hi

    def _matches(self, frame: "MatchingFrame", tile: "SearchTile", turn_deg: float, placed: np.ndarray | None = None) -> Matches:
        """Matches of the frame turned clockwise by ``turn_deg`` against ``tile`` (its features
        cropped to where ``placed``, a screening similarity, puts the frame: ``_crop``), in
        full-resolution UAV pixels and tile pixels."""
        cfg = self.config
        small, back = frame.turned(turn_deg)
        if self._uses_features():
            tile_features = tile.features() if placed is None else self._crop(frame, tile, turn_deg, placed)
            matches = self.matcher.match_features(self.matcher.uav_features(small), tile_features)
        else:
            small, tile_image = normalise_pair(small, tile.tile.image, cfg.normalise, tile.tile.valid_mask, cfg.clahe_clip, cfg.clahe_cell_px)
            matches = self.matcher.match(small, tile_image)
        kpts_uav = matches.kpts_uav @ back[:, :2].T + back[:, 2]
        if not is_quarter_turn(turn_deg):  # the turned canvas's border is no ground
            h, w = frame.image.shape[:2]
            b = TURN_BORDER_PX
            keep = np.all((kpts_uav >= b - 0.5) & (kpts_uav <= [w - 0.5 - b, h - 0.5 - b]), axis=1)
            matches, kpts_uav = matches.subset(keep), kpts_uav[keep]
        # back to full-resolution pixel coordinates (pixel centres at integers)
        matches = Matches((kpts_uav + 0.5) * [frame.sx, frame.sy] - 0.5, matches.kpts_tile, matches.confidence)
        if len(matches) and tile.tile is not None:  # (cached features lie on the map by construction)
            px = frame.geometry.px
            kt = np.round(matches.kpts_tile).astype(int).clip(0, px - 1)
            matches = matches.subset(tile.tile.valid_at(kt))
        return matches

    def _register(self, frame: "MatchingFrame", tile: "SearchTile", turn_deg: float = 0.0,
                  placed: np.ndarray | None = None) -> "RegistrationAttempt":
        """Match the frame (turned clockwise by ``turn_deg``) against ``tile`` (cropped where
        ``placed`` puts it, see ``_matches``) and solve the camera pose."""
        cfg = self.config
        extras = FrontendExtras(n_raw=0, n_masked=0)
        extras.update(**frame.extras)

        def failed(reason: str) -> RegistrationAttempt:
            return RegistrationAttempt(reason, None, extras)

        tm = time.perf_counter()
        matches = self._matches(frame, tile, turn_deg, placed)
        extras.ms_matching = 1000 * (time.perf_counter() - tm)
        extras.n_raw = len(matches)
        if len(matches) < cfg.min_matches:
            return failed("too_few_matches")
        if cfg.prefilter != "none":
            # in matching pixels, where the threshold is defined
            v = verify((matches.kpts_uav + 0.5) / [frame.sx, frame.sy] - 0.5, matches.kpts_tile, cfg.prefilter, cfg.prefilter_threshold_px)
            if not v.ok:
                return failed("verification_failed")
            matches = matches.subset(v.inliers)

        tp = time.perf_counter()
        # one ground tolerance in both pixel units: UAV pixels for PnP, map pixels for a map homography
        thr_map = cfg.pnp_threshold_px * frame.geometry.gsd_m / self.site.grid.gsd_m
        kpts_map = matches.kpts_tile @ tile.tile_to_map[:2, :2].T + tile.tile_to_map[:2, 2]
        corr = Correspondences(matches.kpts_uav, kpts_map, frame.extras["pnp_threshold_uav_px"], thr_map)
        solved = self.pose_solver.solve(corr, self.scene)
        extras.n_masked = solved.n_masked
        if solved.n_vegetation is not None:
            extras.n_vegetation = solved.n_vegetation
        extras.ms_pnp = 1000 * (time.perf_counter() - tp)
        return RegistrationAttempt(solved.status, solved.result, extras)

    def _screen_score(self, frame: "MatchingFrame", tile: "SearchTile", turn_deg: float) -> tuple[int, np.ndarray | None]:
        """A hypothesis's screening score: the matcher's cheap matches (``screen_matches``) that
        one similarity transform explains within twice the PnP threshold, at the screening
        resolution (both images at it and, for the right hypothesis, turned alike); and that
        similarity (turned screening frame pixels -> screening tile pixels; None without one)."""
        cfg = self.config
        uav = self.matcher.uav_features(frame.turned(turn_deg, "screen")[0], cfg.screen_keypoints)
        m = self.matcher.screen_matches(uav, tile.features("screen"), cfg.screen_keypoints)
        if len(m) < 3:
            return 0, None
        cv2.setRNGSeed(cfg.seed)
        placed, inliers = cv2.estimateAffinePartial2D(m.kpts_uav, m.kpts_tile, method=cv2.RANSAC,
                                                      ransacReprojThreshold=2.0 * cfg.pnp_threshold_px)
        return (0, None) if inliers is None or placed is None else (int(inliers.sum()), placed)

    def _search(self, image: np.ndarray, e0: float, n0: float, width_m: float, yaw: float, layout: "SearchLayout",
                offsets: tuple, enough: int, headed: bool = True) -> tuple[list[tuple[float, "RegistrationAttempt"]], int, float]:
        """The registrations of one frame over the layout's tiles and the yaw check's turns:
        (every (offset, attempt) registered, tiles used, milliseconds spent screening).

        Sequential (``screen_registrations`` 0): tile by tile, nearest first, each tried as it
        is and turned until one is strong.  Screened: the prior's own hypothesis (centre tile,
        no turn) is registered first when a heading rectified the tile (``headed``: without one
        it is no likelier than a turn); when weak, every (tile, turn) left is scored by
        ``_screen_score`` and the best ``screen_registrations`` registered, until one is strong."""
        cfg = self.config
        frame = self._matching_frame(image, width_m, layout.half_extent_m, layout.gsd_m)
        c, s = math.cos(yaw), math.sin(yaw)
        centres = [(e0 + dx * c + dy * s, n0 - dx * s + dy * c) for dx, dy in layout.offsets_m]
        turn_tile = cfg.yaw_check_turns == "tile"
        tiles: dict[tuple[int, float], SearchTile] = {}

        def hypothesis(i: int, offset: float) -> tuple[SearchTile, float]:
            """(tile, frame turn) of the hypothesis (centre ``i``, yaw ``offset``): the tile rendered
            turned and the frame as it is, or (``yaw_check_turns: frame``) one tile per centre and
            the frame turned."""
            key = (i, offset if turn_tile else 0.0)
            if key not in tiles:
                tiles[key] = self._tile(frame, *centres[i], yaw + math.radians(key[1]))
            return tiles[key], (0.0 if turn_tile else offset)

        def register(i: int, offset: float, placed: np.ndarray | None = None) -> RegistrationAttempt:
            return self._register(frame, *hypothesis(i, offset), placed)

        def centres_used() -> int:
            return len({i for i, _ in tiles})

        tried: list[tuple[float, RegistrationAttempt]] = []
        screen = cfg.screen_registrations > 0 and self._uses_features()
        if not screen:
            for i in range(len(centres)):
                if len(tried) >= cfg.max_registrations:
                    break
                turns = offsets[: cfg.max_registrations - len(tried) - 1]  # the tile itself is one registration
                tried += yaw_check_attempts(lambda offset, i=i: register(i, offset), turns, lambda a: a.n_inliers, cfg.yaw_check_inliers)
                if max(a.n_inliers for _, a in tried) >= enough:
                    break
            return tried, centres_used(), 0.0
        if headed:
            tried.append((0.0, register(0, 0.0)))
            if tried[0][1].n_inliers >= enough:
                return tried, 1, 0.0
        ts = time.perf_counter()
        scored = []
        for i in range(len(centres)):
            for offset in (0.0, *offsets):
                if headed and (i, offset) == (0, 0.0):
                    continue
                score, placed = self._screen_score(frame, *hypothesis(i, offset))
                scored.append((score, -len(scored), i, offset, placed))
        ms_screen = 1000 * (time.perf_counter() - ts)
        best = sorted(scored, key=lambda h: h[:2], reverse=True)[: min(cfg.screen_registrations, cfg.max_registrations - len(tried))]
        for _, _, i, offset, placed in best:
            tried.append((offset, register(i, offset, placed if self._crop_trusted(placed) else None)))
            if tried[-1][1].n_inliers >= enough:
                break
        return tried, centres_used(), ms_screen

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
        extras = FrontendExtras(n_raw=0, n_masked=0, n_inliers=0)
        prior_T = np.asarray(prior_T_world_body, np.float64)

        def failed(reason: str) -> PoseMeasurement:
            extras.ms_total = 1000 * (time.perf_counter() - t0)
            return PoseMeasurement(float(t_capture), np.full((4, 4), np.nan), np.full((6, 6), np.nan), None, reason, extras)

        e0, n0, u0 = (float(x) for x in prior_T[:3, 3])
        agl_prior = u0 - self.ground_height(e0, n0)
        T_body_camera = np.asarray(self.camera.T_body_camera(gimbal_rpy_deg), np.float64)
        heading = None if cfg.no_heading else camera_heading(prior_T[:3, :3], T_body_camera)
        sigma_heading = prior_heading_sigma(prior_T, prior_cov) if prior_cov is not None else float("nan")
        extras.update(heading_sigma_deg=math.degrees(sigma_heading), map_gsd_m=float(self.site.grid.gsd_m))
        # a predicted height below the ground is raised to one its vertical sigma admits (or refused)
        sigma_up = prior_vertical_sigma(prior_T, prior_cov) if prior_cov is not None else float("nan")
        height = plausible_agl(agl_prior, sigma_up, cfg)
        extras.update(agl_prior_m=agl_prior, agl_m=height.agl_m, height_rule=height.rule)
        if height.usable:
            agl = height.agl_m
            # the prior footprint, not its centre, decides whether the map can hold the frame
            on_map = self.footprint_on_map(e0, n0, self.nadir_gsd_m(agl) * int(self.camera.width), heading or 0.0)
            extras.footprint_on_map = on_map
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
        extras.ms_adapter = 1000 * (time.perf_counter() - ta)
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
        extras.search_radius_m = self.search_radius_m(prior_T, prior_cov)
        gsd0 = match_gsd_m(uav_gsd, self.site.grid.gsd_m, width_m, cfg)
        if self.map_features is not None:  # the nearest resolution the map's features are cached at
            gsd0 = self.map_features.level(gsd0)
        enough = cfg.yaw_check_inliers or 2 * cfg.min_inliers

        # a square tile turned by a quarter turn covers the same ground, so one layout serves
        # every hypothesis; the prior's centre is tried first, then the other tiles nearest first
        layout = search_layout(width_m, search_extents_m(cov_en, yaw, cfg, width_m), gsd0, cfg)
        tried, tiles_tried, ms_screen = self._search(image, e0, n0, width_m, yaw, layout, offsets, enough,
                                                     headed=not rect.source.startswith("north"))
        offset_used, best = max(tried, key=lambda t: (t[1].result is not None, t[1].n_inliers))
        # the stages' milliseconds over every attempt; the rest is the winner's
        extras.ms_matching = ms_screen + sum(a.extras.ms_matching or 0.0 for _, a in tried)
        extras.ms_pnp = sum(a.extras.ms_pnp or 0.0 for _, a in tried)
        extras.merge(best.extras, exclude=("ms_matching", "ms_pnp"))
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
        extras.ms_total = 1000 * (time.perf_counter() - t0)
        return PoseMeasurement(float(t_capture), T_world_body, cov_body, None, "ok", extras)
