"""The registration bench's two pair sets as :class:`PairCase` lists: NAIP views of one year
against the map of another, and simulator flight frames against their site's orthophoto.

Every matched tile comes from the localizer's own geometry (``LocalizerConfig``,
``tile_geometry``); the bench sets only the search radius (its prior sigma) and, for NAIP,
the footprint margin (``--tile-margin``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from aeromap_fg.frontend.localizer import LocalizerConfig, heading_of, tile_geometry
from aeromap_fg.frontend.verification import image_center

from .._frames import load_frames
from .pair import scaled_tile

#: the NAIP quarter-quad's folder, relative to the working directory (a checkout's root), as the adapter training reads it
NAIP_DATA = "../shared/data/naip_nd"
NAIP_YEARS = {"2009": "m_4709963_se_14_1_20090818.tif", "2012": "m_4709963_se_14_1_20120731.tif",
              "2015": "m_4709963_se_14_1_20150926.tif", "2020": "m_4709963_se_14_1_20200831.tif"}  # fmt: skip


@dataclass
class PairCase:
    """One pair: the UAV view, its tiles around the prior, and the truth ``evaluate_pair`` scores against.

    ``north_up()`` is the tile handed to adapters (ground side ``size0_m``); ``rectified(scale,
    yaw)`` the tile matched after a rectification (adapter contract w.r.t. ``north_up``);
    ``pair_kw`` the rest of ``evaluate_pair``'s keywords; ``row_extras`` columns added to the row."""

    key: int
    view: np.ndarray
    north_up: Callable
    rectified: Callable[[float, float], object]
    size0_m: float
    true_scale: float
    true_yaw: float
    centre_px: np.ndarray
    gsd_map: float
    pair_kw: dict = field(default_factory=dict)
    row_extras: dict = field(default_factory=dict)


def naip_site(path: Path):
    """A Site on the NAIP raster's own UTM grid (E, N = UTM metres; flat DEM, no buildings)."""
    import rasterio

    from aeromap_fg.site import MapGrid, Site, SiteFrame

    with rasterio.open(path) as src:
        rgb = np.ascontiguousarray(src.read([1, 2, 3]).transpose(1, 2, 0))
        t = src.transform
    h, w = rgb.shape[:2]
    grid = MapGrid(w, h, float(t.a), float(t.c), float(t.f))
    return Site(path=None, name=path.stem, frame=SiteFrame(47.0, -99.0, 0.0), grid=grid, satellite=rgb,
                dem=np.zeros((h, w), np.float32), buildings=np.zeros((h, w), bool), metadata={})


def naip_match_tile(map_site, prior_en, view_m: float, view_px: int, scale: float, yaw: float, margin: float, prior_sigma_m: float):
    """The tile matched for a NAIP pair rectified by (scale, yaw) (contract w.r.t. the north-up tile of side ``view_m``).

    ``margin`` = 0 (the old protocol): exactly the estimated footprint at ``view_px``.
    Otherwise as the localizer (``footprint_margin`` and ``2 x prior_radius_m``): side =
    margin x estimated width + 2 x prior sigma, at the estimated UAV ground resolution,
    so an under-estimated scale or the prior error still leaves overlap.
    """
    width = scale * view_m
    if margin <= 0:
        return map_site.tile(prior_en, view_m, view_px, yaw_rad=yaw, scale=scale)
    # the localizer's tile geometry (its matching-resolution rule) with this bench's margin and
    # radius; at the protocol's 5 m views over a 0.6-1 m map it matches at the view's own GSD
    geo = tile_geometry(width, prior_sigma_m, view_px, map_site.grid.gsd_m, LocalizerConfig(footprint_margin=margin))
    return scaled_tile(map_site.tile(prior_en, geo.side_m, geo.px, yaw_rad=yaw), geo.match_scale)


def naip_cases(data: Path, map_year: str, view_year: str, pairs: int, view_m: float, view_px: int, scale_range: tuple[float, float],
               prior_sigma_m: float, tile_margin: float, seed: int) -> list[PairCase]:
    """Views of ``view_year`` (random centre, any yaw, ground side ``view_m`` x U(scale_range))
    against the ``map_year`` map around the view centre plus a N(0, prior_sigma_m) error per axis."""
    map_site = naip_site(data / NAIP_YEARS[map_year])
    view_site = naip_site(data / NAIP_YEARS[view_year])
    rng = np.random.default_rng(seed)
    e_min, n_min, e_max, n_max = map_site.grid.bounds_enu
    margin = 0.5 * view_m
    cases = []
    for i in range(pairs):
        c = np.array([rng.uniform(e_min + margin, e_max - margin), rng.uniform(n_min + margin, n_max - margin)])
        s = rng.uniform(*scale_range)
        yaw = rng.uniform(-math.pi, math.pi)
        view = view_site.tile(c, view_m, view_px, yaw_rad=yaw, scale=s).image
        p = c + prior_sigma_m * rng.standard_normal(2)
        u, v = map_site.grid.enu_to_pixel(c[0], c[1])
        rectified = lambda sc, yw, p=p: naip_match_tile(map_site, p, view_m, view_px, sc, yw, tile_margin, prior_sigma_m)  # noqa: E731
        cases.append(PairCase(i, view, lambda p=p: map_site.tile(p, view_m, view_px), rectified, view_m, s, yaw,
                              np.array([float(u), float(v)]), map_site.grid.gsd_m,
                              pair_kw={"fallback_tile": lambda r=rectified: r(1.0, 0.0), "footprint_m": view_m}))
    return cases


def ground_point_of_pixel(site, T_world_camera, K, uv, iterations=8):
    """Intersect the pixel's ray with the DEM (fixed-point on the height)."""
    d = T_world_camera[:3, :3] @ np.linalg.solve(K, np.array([uv[0], uv[1], 1.0]))
    c = T_world_camera[:3, 3]
    h = float(np.nanmedian(site.dem))
    for _ in range(iterations):
        s = (h - c[2]) / d[2]
        p = c + s * d
        h_new = float(site.height(p[0], p[1]))
        if not math.isfinite(h_new):
            break
        h = h_new
    s = (h - c[2]) / d[2]
    return c + s * d


def flight_cases(flight_dirs: list[str], site_arg: str | None, every: int, limit: int, prior_sigma_m: float, seed: int) -> list[PairCase]:
    """Frames ``::every`` (the first ``limit`` per flight) against their site around a prior
    N(0, prior_sigma_m) off; truth from the reference pose.  The adapter gets the localizer's
    north-up tile (``adapter_tile_margin`` x footprint diagonal at ``adapter_tile_px``); the
    rectified tile is the localizer's ``tile_geometry`` with the prior sigma as search radius,
    and ``none`` (or a gated fallback) matches it north-up at the altitude's footprint, as the
    localizer without an adapter and without a heading prior."""
    cfg = LocalizerConfig()
    cases = []
    groups = load_frames(flight_dirs, every, limit, prior_sigma_m, 0.0, seed, site_arg)
    for flight_dir, (flight, site, items) in zip(flight_dirs, groups):
        cam = flight.camera
        K = np.asarray(cam.K, float)
        W, H = int(cam.width), int(cam.height)
        for frame, T_wb, prior in items:
            T_wc = T_wb @ cam.T_body_camera(frame.gimbal_rpy_deg)
            centre = ground_point_of_pixel(site, T_wc, K, image_center(W, H))
            agl = T_wb[2, 3] - float(site.height(T_wb[0, 3], T_wb[1, 3]))
            width_m = agl / K[0, 0] * W
            size0 = cfg.adapter_tile_margin * (width_m / W) * math.hypot(W, H)
            p = prior[:2, 3]
            u, v = site.grid.enu_to_pixel(centre[0], centre[1])

            def rectified(sc, yw, site=site, p=p, size0=size0):
                geo = tile_geometry(sc * size0, prior_sigma_m, W, site.grid.gsd_m, cfg)
                return scaled_tile(site.tile(p, geo.side_m, geo.px, yaw_rad=yw), geo.match_scale)

            cases.append(PairCase(len(cases), flight.read_image(frame), lambda site=site, p=p, size0=size0: site.tile(p, size0, cfg.adapter_tile_px),
                                  rectified, size0, width_m / size0, heading_of(T_wb[:3, :3]), np.array([float(u), float(v)]),
                                  site.grid.gsd_m, pair_kw={"agl_m": agl, "K": K, "fallback_tile": lambda r=rectified, s=width_m / size0: r(s, 0.0)},
                                  row_extras={"agl_m": float(agl), "flight": Path(flight_dir).name}))
    return cases
