"""Top-down appearances of a simulated site: the satellite orthophoto and the frames' texture.

Both appearances share the world's structure and noise fields (so features correspond),
and differ in season palette, sun direction (hill shading and cast shadows), colour
balance and blur: the appearance gap between map and UAV frames.
"""

from __future__ import annotations

import cv2
import numpy as np

from aeromap_fg.sim.config import AppearanceConfig
from aeromap_fg.sim.world import BARE, FIELD, FOREST, GARDEN, GRASS, PAVED, ROAD, ROOF, WATER, World

# RGB base colours (0..1) per land-cover class and season
_PALETTES = {
    "summer": {GRASS: (0.36, 0.52, 0.25), FIELD: (0.50, 0.55, 0.30), FOREST: (0.16, 0.27, 0.12), ROAD: (0.33, 0.33, 0.34),
               PAVED: (0.58, 0.57, 0.54), WATER: (0.10, 0.20, 0.24), BARE: (0.72, 0.64, 0.48), GARDEN: (0.33, 0.50, 0.24)},
    "autumn": {GRASS: (0.45, 0.50, 0.28), FIELD: (0.52, 0.42, 0.30), FOREST: (0.30, 0.25, 0.14), ROAD: (0.30, 0.30, 0.31),
               PAVED: (0.54, 0.53, 0.50), WATER: (0.13, 0.19, 0.22), BARE: (0.66, 0.58, 0.44), GARDEN: (0.42, 0.47, 0.26)},
    "spring": {GRASS: (0.42, 0.60, 0.30), FIELD: (0.47, 0.40, 0.32), FOREST: (0.26, 0.40, 0.18), ROAD: (0.35, 0.35, 0.36),
               PAVED: (0.60, 0.59, 0.56), WATER: (0.12, 0.22, 0.28), BARE: (0.70, 0.62, 0.47), GARDEN: (0.40, 0.57, 0.28)},
    "winter": {GRASS: (0.45, 0.44, 0.36), FIELD: (0.50, 0.46, 0.40), FOREST: (0.24, 0.23, 0.19), ROAD: (0.36, 0.36, 0.37),
               PAVED: (0.60, 0.60, 0.59), WATER: (0.16, 0.20, 0.23), BARE: (0.64, 0.60, 0.50), GARDEN: (0.43, 0.43, 0.35)},
}
# crops per season (six crop types)
_CROPS = {
    "summer": [(0.55, 0.62, 0.30), (0.72, 0.64, 0.35), (0.38, 0.55, 0.22), (0.62, 0.55, 0.30), (0.45, 0.58, 0.28), (0.68, 0.60, 0.40)],
    "autumn": [(0.50, 0.40, 0.28), (0.62, 0.52, 0.34), (0.42, 0.34, 0.26), (0.55, 0.48, 0.30), (0.47, 0.45, 0.27), (0.40, 0.32, 0.25)],
    "spring": [(0.42, 0.55, 0.28), (0.50, 0.40, 0.30), (0.45, 0.36, 0.28), (0.52, 0.60, 0.32), (0.44, 0.38, 0.29), (0.48, 0.52, 0.30)],
    "winter": [(0.52, 0.47, 0.40), (0.48, 0.42, 0.36), (0.55, 0.52, 0.45), (0.50, 0.45, 0.38), (0.46, 0.42, 0.36), (0.53, 0.49, 0.42)],
}
# roof colours (shared by both appearances, weathered slightly differently)
_ROOFS = np.array([(0.60, 0.30, 0.22), (0.45, 0.25, 0.20), (0.40, 0.40, 0.42), (0.25, 0.25, 0.27), (0.55, 0.45, 0.35),
                   (0.70, 0.68, 0.64), (0.50, 0.52, 0.50), (0.78, 0.78, 0.76)], dtype=np.float32)
_TREE = {"summer": (0.17, 0.33, 0.13), "autumn": (0.42, 0.32, 0.12), "spring": (0.28, 0.45, 0.18), "winter": (0.30, 0.27, 0.22)}


def sun_vector(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector towards the sun in ENU (azimuth clockwise from north)."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])


def cast_shadows(dsm: np.ndarray, gsd: float, azimuth_deg: float, elevation_deg: float, max_height: float = 80.0) -> np.ndarray:
    """Boolean mask of cells whose line of sight to the sun is blocked by the DSM.

    Horizon doubling: A_n(p) = max_{1<=j<=n} dsm(p + j v) - j*gsd*tan(el) over steps v
    (one pixel towards the sun), and A_2n(p) = max(A_n(p), A_n(p + n v) - n*gsd*tan(el)).
    """
    s = sun_vector(azimuth_deg, elevation_deg)
    v = np.array([s[0], -s[1]]) / max(np.hypot(s[0], s[1]), 1e-9)  # (col, row) per step
    rise = gsd * np.tan(np.radians(elevation_deg))
    n_max = int(np.ceil(max_height / max(rise, 1e-6)))
    h = dsm.astype(np.float32)
    horizon = _shift(h, v[0], v[1]) - rise
    n = 1
    while n < n_max:
        horizon = np.maximum(horizon, _shift(horizon, n * v[0], n * v[1]) - n * rise)
        n *= 2
    return horizon > h + 0.05


def _shift(a: np.ndarray, dc: float, dr: float) -> np.ndarray:
    """out[r, c] = a[r + dr, c + dc] (rounded), -inf outside."""
    dc, dr = int(round(dc)), int(round(dr))
    out = np.full_like(a, -np.inf)
    H, W = a.shape
    r0, r1 = max(0, -dr), min(H, H - dr)
    c0, c1 = max(0, -dc), min(W, W - dc)
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = a[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
    return out


def hillshade(dsm: np.ndarray, gsd: float, azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Lambertian shading n . s of the DSM surface (0..1)."""
    gy, gx = np.gradient(dsm.astype(np.float32), gsd)
    # rows go south: dz/dN = -gy
    nx, ny, nz = -gx, gy, np.ones_like(gx)
    s = sun_vector(azimuth_deg, elevation_deg)
    shade = (nx * s[0] + ny * s[1] + nz * s[2]) / np.sqrt(nx * nx + ny * ny + 1.0)
    return np.clip(shade, 0.0, 1.0)


def render_appearance(world: World, app: AppearanceConfig, rng: np.random.Generator, real_texture: np.ndarray | None = None) -> np.ndarray:
    """RGB uint8 (H, W, 3) top-down appearance of ``world`` under ``app``."""
    season = app.season if app.season in _PALETTES else "summer"
    pal = _PALETTES[season]
    fine, mid, coarse = world.noise["fine"], world.noise["mid"], world.noise["coarse"]
    lc = world.landcover
    H, W = lc.shape
    img = np.zeros((H, W, 3), dtype=np.float32)
    lut = np.zeros((9, 3), dtype=np.float32)
    for k, c in pal.items():
        lut[k] = c
    img[:] = lut[lc]
    # texture: class-dependent noise strength
    # (bare ground is the sand of layout.sand_fraction only: a light, low-texture class)
    amp_fine = np.array([0.10, 0.06, 0.12, 0.05, 0.05, 0.03, 0.04, 0.03, 0.12], dtype=np.float32)[lc]
    amp_mid = np.array([0.10, 0.05, 0.10, 0.04, 0.06, 0.05, 0.0, 0.04, 0.10], dtype=np.float32)[lc]
    mod = 1.0 + amp_fine * fine + amp_mid * mid + 0.05 * coarse
    img *= mod[..., None]

    # fields: crop colours and row stripes
    fid = world.field_id
    on_field = fid >= 0
    if on_field.any():
        crops = np.array(_CROPS[season], dtype=np.float32)
        f = fid[on_field]
        rows, cols = np.nonzero(on_field)
        e = world.e_min + (cols + 0.5) * world.gsd
        n = world.n_max - (rows + 0.5) * world.gsd
        ang = world.field_angle[f]
        across = -e * np.sin(ang) + n * np.cos(ang)
        period = 2.5 + (f % 3)
        stripe = 0.5 + 0.5 * np.sin(2 * np.pi * across / period)
        base = crops[world.field_crop[f] % len(crops)]
        strength = 0.10 if season in ("summer", "spring") else 0.18
        img[on_field] = base * (1.0 - strength * stripe)[:, None] * mod[on_field][:, None]

    # roofs: per building colour, parapet edges
    bid = world.building_id
    roof = bid >= 0
    if roof.any():
        colours = np.array([b.colour for b in world.buildings], dtype=np.int32)
        rc = _ROOFS[colours[bid[roof]] % len(_ROOFS)]
        weather = 0.97 if season == "autumn" else 1.0
        detail = world.roof_detail[roof] if world.roof_detail is not None else 1.0
        img[roof] = rc * weather * (detail * (1.0 + 0.04 * fine[roof] + 0.03 * mid[roof]))[:, None]
        edge = roof & ~cv2.erode(roof.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        img[edge] *= 0.82

    # road markings
    m = world.road_marking
    img = img * (1.0 - m[..., None]) + 0.85 * m[..., None]

    # trees: per-crown colour variation
    tid = world.tree_id
    tree = tid >= 0
    if tree.any():
        base = np.array(_TREE[season], dtype=np.float32)
        jitter = np.random.default_rng(12345).normal(0, 1, (int(tid.max()) + 1, 3)).astype(np.float32)
        var = 0.06 if season != "autumn" else 0.14
        tc = base * (1.0 + var * jitter[tid[tree]]) * (1.0 + 0.12 * fine[tree])[:, None]
        img[tree] = tc

    if real_texture is not None:
        ground = ~(roof | tree)
        img[ground] = real_texture[ground].astype(np.float32) / 255.0

    # sun: hill shading of the true surface and cast shadows
    dsm = world.dsm
    shade = hillshade(dsm, world.gsd, app.sun_azimuth_deg, app.sun_elevation_deg)
    flat_shade = np.sin(np.radians(app.sun_elevation_deg))
    lit = 0.55 + 0.45 * shade / max(flat_shade, 1e-3)
    shadow = cast_shadows(dsm, world.gsd, app.sun_azimuth_deg, app.sun_elevation_deg, max_height=float(dsm.max() - dsm.min()) + 1)
    shadow_f = cv2.GaussianBlur(shadow.astype(np.float32), (0, 0), 0.6)
    light = lit * (1.0 - 0.55 * shadow_f)
    img *= light[..., None]
    img += (0.03 * shadow_f)[..., None] * np.array([0.2, 0.5, 1.0], dtype=np.float32)  # bluish sky light in shadows

    # global colour: white balance, saturation, brightness, blur
    img *= np.asarray(app.white_balance, dtype=np.float32) * app.brightness
    grey = img.mean(axis=2, keepdims=True)
    img = grey + (img - grey) * app.saturation
    if app.haze > 0:  # path radiance: contrast lost toward a bright bluish grey
        img = img * np.float32(1.0 - app.haze) + np.float32(app.haze) * np.array([0.62, 0.66, 0.72], dtype=np.float32)
    if app.gamma != 1.0:
        img = np.power(np.clip(img, 0.0, None), np.float32(1.0 / app.gamma))
    if app.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), app.blur_sigma_px)
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
