"""UAV frame renderer: one ray per pixel against the DSM, coloured from the frames' appearance.

Roof tops and ground take the top-down texture at the hit point; building walls hit by
oblique rays get a wall colour (from the roof's palette, lit by the frame's sun, with
window rows); then the camera's own degradations: optics blur, vignetting, sensor noise
(JPEG compression happens when the frame is written).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from aeromap_fg.flight import Camera
from aeromap_fg.sim.appearance import sun_vector
from aeromap_fg.sim.raycast import FACADE_X, FACADE_Y, TOP, BlockedRays, HeightfieldTracer

_WALL_LUT = np.array([(0.78, 0.70, 0.60), (0.70, 0.62, 0.55), (0.72, 0.72, 0.70), (0.55, 0.55, 0.56), (0.80, 0.75, 0.65),
                      (0.85, 0.84, 0.80), (0.65, 0.66, 0.64), (0.88, 0.88, 0.86)], dtype=np.float32)


@dataclass
class RenderedFrame:
    rgb: np.ndarray  # (h, w, 3) uint8
    depth_m: np.ndarray  # (h, w) float32 camera z-depth, NaN where no surface
    range_m: np.ndarray  # (h, w) float32 distance along the ray
    kind: np.ndarray  # (h, w) int8 hit kind (raycast.MISS/TOP/FACADE_X/FACADE_Y)


class SurfaceShader:
    """Colour of DSM hits: the top-down texture on tops, lit wall colours on facades."""

    def __init__(
        self,
        texture_rgb: np.ndarray,
        grid: tuple[float, float, float],
        dem: np.ndarray | None = None,
        building_id: np.ndarray | None = None,
        roof_colour: np.ndarray | None = None,
        sun_azimuth_deg: float = 235.0,
        sun_elevation_deg: float = 32.0,
        detail=None,
    ) -> None:
        self.gsd, self.e_min, self.n_max = grid
        self.detail = detail  # sim.detail.GroundDetail: fine ground detail at the hits on tops (None: texture only)
        self.texture = np.ascontiguousarray(texture_rgb)
        self.dem = dem
        self.building_id = building_id
        self.roof_colour = roof_colour
        self.sun = sun_vector(sun_azimuth_deg, sun_elevation_deg)

    def colour(self, o: np.ndarray, dirs: np.ndarray, rng_t: np.ndarray, kind: np.ndarray,
               pixel_angle: float | None = None) -> np.ndarray:
        """Float32 RGB in [0, 1] (h, w, 3) of rays from ``o`` along ``dirs`` (h, w, 3) hitting at range ``rng_t``.

        ``pixel_angle`` (rad, about 1 / fx): the pixel's footprint on the ground is range x
        pixel_angle, which band-limits the fine detail (when the shader has one).
        """
        o = np.asarray(o, dtype=np.float32)
        t = np.where(np.isfinite(rng_t), rng_t, np.float32(0.0))
        hit_enu = [o[..., k] + dirs[..., k] * t for k in range(3)]
        footprint = None if pixel_angle is None else t * np.float32(pixel_angle)
        img = self.colour_hits(*hit_enu, dirs, kind, footprint=footprint)
        img[~np.isfinite(rng_t)] = 0.0
        return img

    def colour_hits(self, pe: np.ndarray, pn: np.ndarray, pz: np.ndarray, dirs: np.ndarray, kind: np.ndarray,
                    footprint: np.ndarray | None = None) -> np.ndarray:
        """Float32 RGB in [0, 1] of surface hits at (``pe``, ``pn``, ``pz``) reached along ``dirs``.

        ``footprint``: each hit's footprint on the ground (m) for the fine detail; None = the grid's GSD.
        """
        pe, pn = pe.astype(np.float32), pn.astype(np.float32)
        # walls sample the texture a little inside the (taller) cell they belong to
        wall = (kind == FACADE_X) | (kind == FACADE_Y)
        rows, cols = np.nonzero(wall)  # wall pixels, in the row-major order of boolean indexing
        if rows.size:
            dw = np.broadcast_to(dirs, pe.shape + (3,))[rows, cols]
            step = np.float32(0.35 * self.gsd) / np.maximum(np.hypot(dw[:, 0], dw[:, 1]), np.float32(1e-6))
            pe[rows, cols] += dw[:, 0] * step
            pn[rows, cols] += dw[:, 1] * step
        u = (pe - np.float32(self.e_min)) * np.float32(1.0 / self.gsd) - np.float32(0.5)
        v = (np.float32(self.n_max) - pn) * np.float32(1.0 / self.gsd) - np.float32(0.5)
        img = cv2.remap(self.texture, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT).astype(np.float32)
        img *= np.float32(1.0 / 255.0)
        if self.detail is not None:
            top = kind == TOP
            fw = np.float32(self.gsd) if footprint is None else footprint[top]
            img[top] = self.detail.shade(img[top], pe[top], pn[top], fw, epoch="frame")
        if rows.size and self.building_id is not None:
            self._shade_walls(img, rows, cols, kind, dw, pz, pe, pn, u, v)
        return img

    def _shade_walls(self, img, rows, cols, kind, dw, pz, pe, pn, u, v) -> None:
        """Wall colour at the wall pixels (``rows``, ``cols``; ``dw`` their ray directions); only those are touched."""
        ui = np.clip(np.rint(u[rows, cols]).astype(np.int64), 0, self.building_id.shape[1] - 1)
        vi = np.clip(np.rint(v[rows, cols]).astype(np.int64), 0, self.building_id.shape[0] - 1)
        bid = self.building_id[vi, ui]
        is_b = bid >= 0
        if not is_b.any():
            return
        r, c = rows[is_b], cols[is_b]
        d = dw[is_b]
        k = kind[r, c]
        z = pz[r, c]
        # outward wall normal opposes the ray across the wall's axis
        normal = np.zeros((len(d), 3), dtype=np.float32)
        xs = k == FACADE_X
        normal[xs, 0] = -np.sign(d[xs, 0])
        normal[~xs, 1] = -np.sign(d[~xs, 1])
        lit = 0.45 + 0.55 * np.clip(normal @ self.sun.astype(np.float32), 0, 1)
        colour_idx = self.roof_colour[bid[is_b]] if self.roof_colour is not None else np.zeros(is_b.sum(), int)
        base = _WALL_LUT[colour_idx % len(_WALL_LUT)]
        ground = self.dem[vi[is_b], ui[is_b]] if self.dem is not None else z - 10.0
        z_rel = z - ground
        along = np.where(xs, pn[r, c], pe[r, c])
        window = (np.mod(z_rel, 3.0) > 1.0) & (np.mod(z_rel, 3.0) < 2.2) & (np.mod(along, 2.6) > 0.6) & (np.mod(along, 2.6) < 1.9)
        shade = lit * np.where(window, 0.45, 1.0)
        img[r, c] = base * shade[:, None]


class FrameRenderer:
    """Renders frames of one camera over one site (DSM + frame texture + building ids)."""

    def __init__(
        self,
        camera: Camera,
        dsm: np.ndarray,
        texture_rgb: np.ndarray,
        grid: tuple[float, float, float],
        dem: np.ndarray | None = None,
        building_id: np.ndarray | None = None,
        roof_colour: np.ndarray | None = None,
        sun_azimuth_deg: float = 235.0,
        sun_elevation_deg: float = 32.0,
        blur_sigma_px: float = 0.6,
        noise_sigma: float = 2.0,
        vignetting: float = 0.25,
        block: int = 8,
        raycast_backend: str = "auto",
        detail=None,
    ) -> None:
        gsd, e_min, n_max = grid
        self.camera = camera
        self.gsd, self.e_min, self.n_max = gsd, e_min, n_max
        self.tracer = HeightfieldTracer(dsm, gsd, e_min, n_max, backend=raycast_backend)
        self.shader = SurfaceShader(texture_rgb, grid, dem, building_id, roof_colour, sun_azimuth_deg, sun_elevation_deg,
                                    detail=detail)
        self.blur_sigma_px, self.noise_sigma = blur_sigma_px, noise_sigma
        xy = camera.undistorted_grid()
        self.rays = BlockedRays(xy, block)
        # unit ray z in the camera frame: converts range to z-depth
        self.ray_z = (1.0 / np.sqrt(1.0 + (xy**2).sum(-1))).astype(np.float32)
        h, w = camera.height, camera.width
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - camera.cx) / (0.5 * w)) ** 2 + ((yy - camera.cy) / (0.5 * h)) ** 2
        self.vignette = (1.0 - vignetting * np.clip(r2 / 2.0, 0, 1)).astype(np.float32)

    def trace(self, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Range (h, w), hit kind (h, w) and world directions (h, w, 3) for a camera pose."""
        R = T_world_camera[:3, :3]
        o = T_world_camera[:3, 3]
        dirs = self.rays.rotated(R)
        res = self.tracer.trace(o, dirs)
        return self.rays.to_image(res.t), self.rays.to_image(res.kind), self.rays.to_image(dirs)

    def render(self, T_world_camera: np.ndarray, rng: np.random.Generator | None = None) -> RenderedFrame:
        rng = rng or np.random.default_rng(0)
        rng_t, kind, dirs = self.trace(T_world_camera)
        hit = np.isfinite(rng_t)
        pixel_angle = 1.0 / float(self.camera.fx) if self.shader.detail is not None else None
        img = self.shader.colour(T_world_camera[:3, 3], dirs, rng_t, kind, pixel_angle)
        img *= self.vignette[..., None] * np.float32(255.0)
        if self.blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_sigma_px)
        if self.noise_sigma > 0:
            # signal-dependent (shot) plus read noise; cv2's generator, seeded from ``rng``
            cv2.setRNGSeed(int(rng.integers(0, 2**31 - 1)))
            noise = np.empty_like(img)
            cv2.randn(noise, 0.0, 1.0)
            std = cv2.sqrt(img * np.float32(0.02) + np.float32(self.noise_sigma**2))
            img += noise * std
        rgb = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        depth = np.where(hit, rng_t * self.ray_z, np.nan).astype(np.float32)
        return RenderedFrame(rgb=rgb, depth_m=depth, range_m=rng_t.astype(np.float32), kind=kind)

