"""The site's north-up map grid and the map-pixel <-> ENU mapping phi.

Map pixel (u, v) = (column, row) in the OpenCV convention: the centre of pixel (row i,
column j) is at (u, v) = (j, i), so E = e_min + (u + 0.5) * gsd and N = n_max - (v + 0.5) * gsd.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeromap_fg.errors import InputError


@dataclass(frozen=True)
class MapGrid:
    """A north-up grid of ``width`` x ``height`` square pixels of ``gsd_m`` metres.

    ``e_min`` is the east edge of the left-most column, ``n_max`` the north edge of the top row.
    """

    width: int
    height: int
    gsd_m: float
    e_min: float
    n_max: float

    def __post_init__(self) -> None:
        if int(self.width) != self.width or int(self.height) != self.height or self.width < 1 or self.height < 1:
            raise InputError(f"map grid size must be positive integers, got {self.width} x {self.height}")
        if not (np.isfinite(self.gsd_m) and self.gsd_m > 0):
            raise InputError(f"ground sample distance must be a positive number of metres, got {self.gsd_m}")
        if not (np.isfinite(self.e_min) and np.isfinite(self.n_max)):
            raise InputError("map grid origin must be finite")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "gsd_m", float(self.gsd_m))
        object.__setattr__(self, "e_min", float(self.e_min))
        object.__setattr__(self, "n_max", float(self.n_max))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    @property
    def e_max(self) -> float:
        return self.e_min + self.width * self.gsd_m

    @property
    def n_min(self) -> float:
        return self.n_max - self.height * self.gsd_m

    @property
    def bounds_enu(self) -> tuple[float, float, float, float]:
        """Outer extent (e_min, n_min, e_max, n_max) in site metres."""
        return (self.e_min, self.n_min, self.e_max, self.n_max)

    @property
    def pixel_to_enu_matrix(self) -> np.ndarray:
        """3x3 affine A with [E, N, 1] = A @ [u, v, 1]."""
        g = self.gsd_m
        return np.array([[g, 0.0, self.e_min + 0.5 * g], [0.0, -g, self.n_max - 0.5 * g], [0.0, 0.0, 1.0]])

    @property
    def enu_to_pixel_matrix(self) -> np.ndarray:
        """3x3 affine with [u, v, 1] = A @ [E, N, 1]."""
        g = self.gsd_m
        return np.array([[1.0 / g, 0.0, -self.e_min / g - 0.5], [0.0, -1.0 / g, self.n_max / g - 0.5], [0.0, 0.0, 1.0]])

    @property
    def transform(self):
        """The rasterio/GDAL geotransform (corner-based) of the grid in the site CRS."""
        from rasterio.transform import Affine

        return Affine(self.gsd_m, 0.0, self.e_min, 0.0, -self.gsd_m, self.n_max)

    def pixel_to_enu(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Map pixel coordinates (u=column, v=row) to site (E, N)."""
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        return self.e_min + (u + 0.5) * self.gsd_m, self.n_max - (v + 0.5) * self.gsd_m

    def enu_to_pixel(self, e, n) -> tuple[np.ndarray, np.ndarray]:
        """Site (E, N) to map pixel coordinates (u=column, v=row), fractional."""
        e = np.asarray(e, dtype=float)
        n = np.asarray(n, dtype=float)
        return (e - self.e_min) / self.gsd_m - 0.5, (self.n_max - n) / self.gsd_m - 0.5

    def contains(self, e, n) -> np.ndarray:
        """True where (E, N) lies inside the grid's outer extent."""
        e = np.asarray(e, dtype=float)
        n = np.asarray(n, dtype=float)
        return (e >= self.e_min) & (e <= self.e_max) & (n >= self.n_min) & (n <= self.n_max)

    def pixel_centres_enu(self) -> tuple[np.ndarray, np.ndarray]:
        """(E, N) of every pixel centre, each (height, width)."""
        uu, vv = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return self.pixel_to_enu(uu, vv)

    def to_dict(self) -> dict:
        return {"gsd_m": self.gsd_m, "width": self.width, "height": self.height, "e_min": self.e_min, "n_max": self.n_max}

    @classmethod
    def from_dict(cls, d: dict) -> "MapGrid":
        try:
            return cls(int(d["width"]), int(d["height"]), float(d["gsd_m"]), float(d["e_min"]), float(d["n_max"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"site grid needs width, height, gsd_m, e_min, n_max: {exc}") from exc

    @classmethod
    def around(cls, e_min: float, n_min: float, e_max: float, n_max: float, gsd_m: float) -> "MapGrid":
        """The smallest grid of pixel size gsd_m covering the box, snapped outwards to whole pixels."""
        e0 = np.floor(e_min / gsd_m) * gsd_m
        n1 = np.ceil(n_max / gsd_m) * gsd_m
        width = int(np.ceil((e_max - e0) / gsd_m - 1e-9))
        height = int(np.ceil((n1 - n_min) / gsd_m - 1e-9))
        return cls(max(width, 1), max(height, 1), gsd_m, float(e0), float(n1))
