"""Map-side matcher features computed once per site and cropped per registration.

A rotation-invariant matcher (SIFT) finds the same map features in a tile whatever its
heading, so the localizer need not render and detect a fresh tile for every frame, search
tile and turn: the map is cut, north-up, into square chunks at a few fixed matching
resolutions (``levels_per_octave`` per halving of the map GSD; a tile's GSD is snapped to
the nearest), each chunk's features are computed the first time a
tile overlaps it and kept (in memory, and with ``cache_dir`` on disk, so a later run over
the same site and matcher settings detects nothing), and a registration takes the features
that fall inside its own tile, in that tile's pixels.  Chunks are detected with a margin and
only the features of their inner square kept, so a feature near a chunk border sees the
same neighbourhood as in a tile.

Used by ``Localizer._register`` when the matcher has ``supports_features`` and is
``rotation_invariant`` and no grey-level normalisation (which depends on the tile) is set.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from aeromap_fg.frontend.matchers.base import Features, Matcher
from aeromap_fg.site.tile import tile_to_ground_matrix



#: part of the on-disk cache's name: raise it when the chunking, cropping or file layout
#: changes, so that files written by older code are not read
MAP_FEATURES_VERSION = 1

def default_cache_dir() -> Path:
    """``$AEROMAP_FG_CACHE/map_features`` or ``~/.cache/aeromap_fg/map_features``."""
    root = os.environ.get("AEROMAP_FG_CACHE")
    return Path(root) / "map_features" if root else Path.home() / ".cache" / "aeromap_fg" / "map_features"


def snap_gsd(gsd_m: float, map_gsd_m: float, levels_per_octave: int) -> float:
    """The cache level ``map_gsd_m x 2**(-k / levels_per_octave)`` (integer k) nearest to ``gsd_m``
    in log scale (within 2**(1 / (2 levels_per_octave)): 9 % with 4 levels)."""
    k = round(levels_per_octave * math.log2(map_gsd_m / gsd_m))
    return float(map_gsd_m * 2.0 ** (-k / levels_per_octave))


class MapFeatureCache:
    """``features_in(center_en, side_m, px, yaw_rad) -> Features`` in tile pixels, at the level of the tile's GSD."""

    def __init__(self, site, matcher: Matcher, chunk_px: int = 512, margin_px: int = 64, levels_per_octave: int = 4,
                 cache_dir: str | Path | None = None):
        self.site = site
        self.matcher = matcher
        self.chunk_px = int(chunk_px)
        self.margin_px = int(margin_px)
        self.levels_per_octave = int(levels_per_octave)
        self._chunks: dict[tuple[float, int, int], Features] = {}  # (level gsd, i, j) -> features in ENU
        e_min, _, _, n_max = site.grid.bounds_enu
        self._origin = (float(e_min), float(n_max))  # chunk (0, 0)'s north-west corner
        self.chunks_computed = 0
        self.chunks_loaded = 0
        self._dir = None
        if cache_dir is not None:
            # the files are named by what determines them: the map's pixels and grid, the
            # matcher's feature settings and the chunking
            h = hashlib.blake2b(digest_size=12)
            h.update(np.ascontiguousarray(site.satellite).tobytes())
            h.update(repr((MAP_FEATURES_VERSION, site.grid.to_dict(), matcher.features_key, self.chunk_px,
                           self.margin_px)).encode())
            self._dir = Path(cache_dir) / h.hexdigest()

    def level(self, gsd_m: float) -> float:
        """The cached matching GSD nearest ``gsd_m`` (the map GSD x 2^(-k/levels_per_octave))."""
        return snap_gsd(gsd_m, float(self.site.grid.gsd_m), self.levels_per_octave)

    def _path(self, gsd: float, i: int, j: int) -> Path:
        return self._dir / f"{gsd:.6f}_{i}_{j}.npz"

    def _chunk(self, gsd: float, i: int, j: int) -> Features:
        key = (gsd, i, j)
        if key in self._chunks:
            return self._chunks[key]
        path = self._path(gsd, i, j) if self._dir is not None else None
        if path is not None and path.exists():
            with np.load(path) as z:
                f = Features(z["points"], z["descriptors"], z["scores"])
            self.chunks_loaded += 1
        else:
            side = self.chunk_px * gsd
            centre = (self._origin[0] + (i + 0.5) * side, self._origin[1] - (j + 0.5) * side)
            px = self.chunk_px + 2 * self.margin_px
            tile = self.site.tile(centre, px * gsd, px)
            f = self.matcher.features(tile.image)
            f = f.subset(np.all((f.points >= self.margin_px - 0.5) & (f.points < self.margin_px + self.chunk_px - 0.5), axis=1))
            en = tile.tile_px_to_enu(f.points)
            on_map = self.site.grid.contains(en[:, 0], en[:, 1])  # off the map the chunk is filled with 0
            f = Features(en[on_map], f.descriptors[on_map], f.scores[on_map])
            self.chunks_computed += 1
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")  # whole files only, also with two writers
                np.savez(tmp, points=f.points, descriptors=f.descriptors, scores=f.scores)
                os.replace(tmp, path)
        self._chunks[key] = f
        return f

    def features_in(self, center_en, side_m: float, px: int, yaw_rad: float, max_features: int | None = None) -> Features:
        """The cached map features inside the tile (``MapTile`` geometry of ``site.tile`` with the
        same arguments) at the level of its GSD, in its pixels; the ``max_features`` best scored."""
        gsd = self.level(side_m / px)
        a = tile_to_ground_matrix(center_en, side_m, px, yaw_rad)
        corners = a[:2, :2] @ np.array([[0, px, 0, px], [0, 0, px, px]], float) + a[:2, 2:3]
        side = self.chunk_px * gsd
        i0, i1 = (int(math.floor((x - self._origin[0]) / side)) for x in (corners[0].min(), corners[0].max()))
        j0, j1 = (int(math.floor((self._origin[1] - y) / side)) for y in (corners[1].max(), corners[1].min()))
        e_min, n_min, e_max, n_max = self.site.grid.bounds_enu
        n_i = int(math.ceil((e_max - e_min) / side))
        n_j = int(math.ceil((n_max - n_min) / side))
        parts = [self._chunk(gsd, i, j) for i in range(max(i0, 0), min(i1, n_i - 1) + 1)
                 for j in range(max(j0, 0), min(j1, n_j - 1) + 1)]
        if not parts:
            return Features.empty(self.matcher.descriptor_size)
        en = np.concatenate([p.points for p in parts])
        desc = np.concatenate([p.descriptors for p in parts])
        scores = np.concatenate([p.scores for p in parts])
        uv = (en - a[:2, 2]) @ np.linalg.inv(a[:2, :2]).T
        inside = np.all((uv >= -0.5) & (uv < px - 0.5), axis=1)
        f = Features(uv[inside], desc[inside], scores[inside])
        if max_features is not None and len(f) > max_features:
            f = f.subset(np.argsort(-f.scores, kind="stable")[:max_features])
        return f
