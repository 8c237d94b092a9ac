"""Raster helpers shared by the geodesy and the site: safe opening and NaN-aware bilinear sampling."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from aeromap_fg.errors import InputError


@contextmanager
def open_raster(path: str | Path, what: str, *, require_crs: bool = True) -> Iterator["rasterio.io.DatasetReader"]:  # noqa: F821
    """Open a GeoTIFF (or any GDAL raster) for reading; bad input becomes a one-line InputError."""
    import rasterio
    from rasterio.errors import RasterioIOError

    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} not found: {path}")
    if not path.is_file():
        raise InputError(f"{what} is not a file: {path}")
    try:
        src = rasterio.open(path)
    except (RasterioIOError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{what} {path} is not a readable raster: {first}") from exc
    try:
        if require_crs and src.crs is None:
            raise InputError(f"{what} {path} has no coordinate reference system (georeference it, e.g. gdal_edit.py -a_srs)")
        if require_crs and src.transform.is_identity:
            raise InputError(f"{what} {path} has no geotransform (it is not georeferenced)")
        yield src
    finally:
        src.close()


def apply_affine(t, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Apply an ``affine.Affine`` (e.g. a rasterio transform or its inverse) to arrays x, y."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return t.a * x + t.b * y + t.c, t.d * x + t.e * y + t.f


def bilinear(grid: np.ndarray, u, v) -> np.ndarray:
    """Bilinear sample of a 2-D grid at pixel coordinates (u=column, v=row; centre of pixel (i, j) at (j, i)).

    NaN where the point lies outside the raster's extent (more than half a pixel beyond the
    outermost centres) or where a neighbour that carries weight is NaN. Within the outer
    half-pixel border the edge value is extended.
    """
    grid = np.asarray(grid)
    h, w = grid.shape[:2]
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    shape = np.broadcast_shapes(u.shape, v.shape)
    u = np.broadcast_to(u, shape).ravel()
    v = np.broadcast_to(v, shape).ravel()
    inside = (u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)
    uc = np.clip(np.nan_to_num(u), 0.0, w - 1.0)
    vc = np.clip(np.nan_to_num(v), 0.0, h - 1.0)
    j0 = np.minimum(np.floor(uc).astype(np.int64), max(w - 2, 0))
    i0 = np.minimum(np.floor(vc).astype(np.int64), max(h - 2, 0))
    j1 = np.minimum(j0 + 1, w - 1)
    i1 = np.minimum(i0 + 1, h - 1)
    fu = uc - j0
    fv = vc - i0
    out = np.zeros(u.shape, dtype=float)
    ok = inside.copy()
    for ii, jj, wt in ((i0, j0, (1 - fu) * (1 - fv)), (i0, j1, fu * (1 - fv)), (i1, j0, (1 - fu) * fv), (i1, j1, fu * fv)):
        val = grid[ii, jj].astype(float)
        used = wt > 0
        finite = np.isfinite(val)
        ok &= finite | ~used
        out += np.where(used & finite, wt * np.where(finite, val, 0.0), 0.0)
    out[~ok] = np.nan
    return out.reshape(shape)
