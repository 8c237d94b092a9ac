"""The map's satellite orthophoto as real products are: an off-nadir view orthorectified on the bare earth.

Satellite and aerial orthophotos are rectified with a bare-earth DEM, not with the surface
model, so what stands above the ground is not where its footprint is: a roof at height h
appears displaced by h tan(off-nadir) *away from* the sensor ("building lean"), and the
facades that face the sensor show.  An OSM footprint therefore covers only part of a tall
building's roof in the map, and a roof pixel lifted onto the DEM is wrong by its height
*and* its lean — the error the paper's OSM mask exists for.  ``off_nadir_deg = 0`` is a
true orthophoto (roofs on their footprints).

The sensor is far away (rays parallel).  For each map pixel, the ground point G is on the
DEM; the line of sight climbs from G toward the sensor, and the pixel shows the first
surface that line meets coming from the sensor: scanning the horizontal distance r toward
the sensor from far to near, the first r where the DSM stands above the line.  Each step
is half a cell; tops are placed exactly where the line crosses the top plane.
"""

from __future__ import annotations

import math

import numpy as np

from aeromap_fg.errors import ConfigError
from aeromap_fg.sim.raycast import FACADE_X, FACADE_Y, TOP
from aeromap_fg.sim.render import SurfaceShader


def render_orthophoto(
    dsm: np.ndarray,
    dem: np.ndarray,
    shader: SurfaceShader,
    off_nadir_deg: float,
    azimuth_deg: float,
    strip_rows: int = 256,
) -> np.ndarray:
    """RGB uint8 (H, W, 3) orthophoto on the DSM's grid seen from ``off_nadir_deg`` at ``azimuth_deg``.

    ``azimuth_deg``: direction from the ground to the sensor, clockwise from north.  The
    texture of ``shader`` is the top-down appearance (roofs, crowns and ground at their
    true positions); its grid is the DSM's.
    """
    if not 0.0 <= off_nadir_deg < 45.0:
        raise ConfigError(f"map_view.off_nadir_deg must be in [0, 45), got {off_nadir_deg}")
    dsm = np.asarray(dsm, dtype=np.float32)
    dem = np.asarray(dem, dtype=np.float32)
    if off_nadir_deg == 0.0:
        return np.clip(shader.texture, 0, 255).astype(np.uint8)
    H, W = dsm.shape
    gsd = shader.gsd
    tan_t = math.tan(math.radians(off_nadir_deg))
    cot_t = 1.0 / tan_t
    az = math.radians(azimuth_deg)
    to_sensor = np.array([math.sin(az), math.cos(az)])  # horizontal unit (E, N)
    # line of sight (sensor -> ground), unit
    view_dir = np.array([-to_sensor[0] * tan_t, -to_sensor[1] * tan_t, -1.0], dtype=np.float32)
    view_dir /= np.linalg.norm(view_dir)
    step = 0.5 * gsd
    # hits lie within the tallest object's lean (+ a margin for ground rising toward the sensor)
    r_max = (float(np.nanmax(dsm - dem)) + 5.0) * tan_t  # NaN: DEM nodata
    n_steps = int(math.ceil(r_max / step))
    dcol, drow = to_sensor[0] / gsd, -to_sensor[1] / gsd  # grid cells per metre toward the sensor
    cols = np.arange(W, dtype=np.float32) + 0.5
    out = np.empty((H, W, 3), dtype=np.uint8)
    for r0 in range(0, H, strip_rows):
        r1 = min(H, r0 + strip_rows)
        rows = (np.arange(r0, r1, dtype=np.float32) + 0.5)[:, None]
        z0 = dem[r0:r1]
        hit_r = np.full((r1 - r0, W), -1.0, dtype=np.float32)
        kind = np.zeros((r1 - r0, W), dtype=np.int8)
        prev_ci = None
        for k in range(n_steps, -1, -1):
            r = np.float32(k * step)
            # the displacement is the same for every pixel: columns and rows shift independently
            ci = np.floor(cols + r * dcol).astype(np.int64)[None, :]
            ri = np.floor(rows + r * drow).astype(np.int64)
            inside = ((ci >= 0) & (ci < W)) & ((ri >= 0) & (ri < H))
            h = np.where(inside, dsm[ri.clip(0, H - 1), ci.clip(0, W - 1)], -np.inf)
            line = z0 + r * np.float32(cot_t)
            new = (hit_r < 0) & (h >= line)
            if new.any():
                if prev_ci is None:  # the farthest step: nothing farther out to come from
                    top = np.ones_like(new)
                    wall_kind = np.full(new.shape, TOP, np.int8)
                else:
                    # entered through the top when the line was still above it one step farther out
                    top = h < line + np.float32(step * cot_t)
                    wall_kind = np.where(np.broadcast_to(prev_ci != ci, new.shape), FACADE_X, FACADE_Y).astype(np.int8)
                hit_r[new] = np.where(top, (h - z0) * np.float32(tan_t), r)[new]
                kind[new] = np.where(top, TOP, wall_kind)[new]
            prev_ci = ci
        # r = 0 always hits where the DEM has data (DSM >= DEM); on nodata, the pixel's own ground
        hit_r[hit_r < 0] = 0.0
        e = shader.e_min + cols[None, :] * gsd + hit_r * to_sensor[0]
        n = shader.n_max - rows * gsd + hit_r * to_sensor[1]
        z = np.where(np.isfinite(z0), z0, dsm[r0:r1]) + hit_r * cot_t
        img = shader.colour_hits(e, n, z, view_dir, kind)
        out[r0:r1] = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return out
