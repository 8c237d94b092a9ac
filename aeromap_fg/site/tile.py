"""Map tiles: a square, optionally rotated and scaled window of a site layer around an ENU point.

Tile pixel (ut, vt), with c = (out_px - 1) / 2 and s = size_m * scale / out_px, sits at the
ground offset dx = (ut - c) * s (tile right), dy = -(vt - c) * s (tile up); the tile's up
axis points along heading yaw (clockwise from north):
    E = E0 + dx cos(yaw) + dy sin(yaw),   N = N0 - dx sin(yaw) + dy cos(yaw).
So a tile of heading psi looks like a nadir UAV image flown at heading psi. The mapping
tile pixel -> map pixel is one exact 3x3 affine (``MapTile.tile_to_map``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.site.grid import MapGrid


def tile_to_ground_matrix(center_en, size_m: float, out_px: int, yaw_rad: float = 0.0, scale: float = 1.0) -> np.ndarray:
    """3x3 affine [E, N, 1] = A @ [ut, vt, 1] of a tile (see the module docstring)."""
    if not (np.isfinite(size_m) and size_m > 0):
        raise InputError(f"tile size must be a positive number of metres, got {size_m}")
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"tile scale must be positive, got {scale}")
    if int(out_px) != out_px or out_px < 1:
        raise InputError(f"tile size in pixels must be a positive integer, got {out_px}")
    e0, n0 = (float(x) for x in np.asarray(center_en, dtype=float).reshape(2))
    c = (out_px - 1) / 2.0
    s = size_m * scale / out_px
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    # [dx, dy] = [[s, 0], [0, -s]] @ [ut - c, vt - c];  [E, N] = [[cy, sy], [-sy, cy]] @ [dx, dy] + [E0, N0]
    rot = np.array([[cy, sy], [-sy, cy]])
    lin = rot @ np.array([[s, 0.0], [0.0, -s]])
    a = np.eye(3)
    a[:2, :2] = lin
    a[:2, 2] = np.array([e0, n0]) - lin @ np.array([c, c])
    return a


@dataclass(frozen=True)
class MapTile:
    """A tile image plus its exact pixel mapping into the full map (see the module docstring)."""

    image: np.ndarray
    tile_to_map: np.ndarray  # 3x3: [u, v, 1] = tile_to_map @ [ut, vt, 1] (full-map pixels)
    grid: MapGrid
    center_en: tuple[float, float]
    size_m: float
    out_px: int
    yaw_rad: float = 0.0
    scale: float = 1.0
    layer: str = "satellite"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def map_to_tile(self) -> np.ndarray:
        """3x3 affine [ut, vt, 1] = map_to_tile @ [u, v, 1]."""
        if "inv" not in self._cache:
            self._cache["inv"] = np.linalg.inv(self.tile_to_map)
        return self._cache["inv"]

    @property
    def gsd_m(self) -> float:
        """Ground size of one tile pixel (m)."""
        return self.size_m * self.scale / self.out_px

    @property
    def tile_to_enu(self) -> np.ndarray:
        """3x3 affine [E, N, 1] = tile_to_enu @ [ut, vt, 1]."""
        return self.grid.pixel_to_enu_matrix @ self.tile_to_map

    def tile_px_to_map_px(self, uv) -> np.ndarray:
        """Tile pixels (N, 2) to full-map pixels (N, 2)."""
        return _apply(self.tile_to_map, uv)

    def map_px_to_tile_px(self, uv) -> np.ndarray:
        """Full-map pixels (N, 2) to tile pixels (N, 2)."""
        return _apply(self.map_to_tile, uv)

    def tile_px_to_enu(self, uv) -> np.ndarray:
        """Tile pixels (N, 2) to site (E, N) (N, 2)."""
        return _apply(self.tile_to_enu, uv)

    def enu_to_tile_px(self, en) -> np.ndarray:
        """Site (E, N) (N, 2) to tile pixels (N, 2)."""
        return _apply(np.linalg.inv(self.tile_to_enu), en)

    def valid_at(self, uv: np.ndarray) -> np.ndarray:
        """True where tile pixel ``uv`` ((N, 2) as (u, v)) has its centre inside the map; the
        mask at those pixels only (a frame's matches cost a fraction of the whole mask)."""
        uv = np.asarray(uv, dtype=float)
        ut, vt, a, g = uv[..., 0], uv[..., 1], self.tile_to_map, self.grid
        # elementwise, not a matrix product: every caller rounds a pixel the same way at the map edge
        u = a[0, 0] * ut + a[0, 1] * vt + a[0, 2]
        v = a[1, 0] * ut + a[1, 1] * vt + a[1, 2]
        return (u >= -0.5) & (u <= g.width - 0.5) & (v >= -0.5) & (v <= g.height - 0.5)

    @property
    def valid_mask(self) -> np.ndarray:
        """True where the tile pixel's centre falls inside the map (outside pixels are filled with 0)."""
        if "valid" not in self._cache:
            ut, vt = np.meshgrid(np.arange(self.out_px, dtype=float), np.arange(self.out_px, dtype=float))
            self._cache["valid"] = self.valid_at(np.stack([ut, vt], axis=-1))
        return self._cache["valid"]


def _apply(a: np.ndarray, pts) -> np.ndarray:
    pts = np.asarray(pts, dtype=float)
    flat = pts.reshape(-1, 2)
    out = flat @ a[:2, :2].T + a[:2, 2]
    return out.reshape(pts.shape)


class TileSampler:
    """Samples tiles of one layer; keeps a lazily built Gaussian pyramid to avoid aliasing.

    When a tile pixel covers two or more map pixels, the warp reads from the pyramid level
    whose pixels are closest to (but not larger than) the tile's, so the result stays
    smooth without a per-call blur. ``cv2.pyrDown`` centres level-L pixel x on level-0
    pixel 2^L x, hence map pixel u0 = 2^L uL exactly.
    """

    def __init__(self, layer: np.ndarray, grid: MapGrid, name: str, *, interpolation: int, antialias: bool) -> None:
        self.name = name
        self.grid = grid
        self.interpolation = interpolation
        self.antialias = antialias
        self.levels: list[np.ndarray] = [np.ascontiguousarray(layer)]

    def _level(self, level: int) -> tuple[np.ndarray, int]:
        """The pyramid level closest to ``level`` that exists (tiny maps stop early)."""
        while len(self.levels) <= level and min(self.levels[-1].shape[:2]) >= 2:
            self.levels.append(cv2.pyrDown(self.levels[-1]))
        actual = min(level, len(self.levels) - 1)
        return self.levels[actual], actual

    def sample(self, center_en, size_m: float, out_px: int, yaw_rad: float = 0.0, scale: float = 1.0) -> MapTile:
        a = self.grid.enu_to_pixel_matrix @ tile_to_ground_matrix(center_en, size_m, out_px, yaw_rad, scale)
        ratio = (size_m * scale / out_px) / self.grid.gsd_m  # map pixels per tile pixel
        wanted = int(np.floor(np.log2(ratio))) if (self.antialias and ratio >= 2.0) else 0
        src, level = self._level(wanted)
        m = (np.diag([0.5**level, 0.5**level, 1.0]) @ a)[:2]
        fill = float("nan") if np.issubdtype(src.dtype, np.floating) else 0
        image = cv2.warpAffine(
            src,
            m,
            (int(out_px), int(out_px)),
            flags=self.interpolation | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(fill, fill, fill, fill),
        )
        return MapTile(
            image=image,
            tile_to_map=a,
            grid=self.grid,
            center_en=tuple(float(x) for x in np.asarray(center_en, dtype=float).reshape(2)),
            size_m=float(size_m),
            out_px=int(out_px),
            yaw_rad=float(yaw_rad),
            scale=float(scale),
            layer=self.name,
        )
