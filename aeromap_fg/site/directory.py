"""The site directory: ``site.yaml`` plus GeoTIFF layers on the site grid (see docs/formats.md).

``write_site`` is used by ``aeromap-fg site build`` and by the simulator; ``load_site``
by every later command. Layers are GeoTIFFs in the site CRS (PROJ orthographic on WGS84
at the origin), so QGIS/GDAL open them as they are.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from aeromap_fg.config import read_yaml_mapping
from aeromap_fg.errors import InputError
from aeromap_fg.geo.frame import WGS84_CRS, SiteFrame
from aeromap_fg.geo.raster import bilinear
from aeromap_fg.geo.vertical import VerticalDatum
from aeromap_fg.site.grid import MapGrid
from aeromap_fg.site.tile import MapTile, TileSampler

SITE_FORMAT = "aeromap-fg site"
SITE_VERSION = 1
LAYER_FILES = {
    "satellite": "satellite.tif",
    "dem": "dem.tif",
    "buildings": "buildings.tif",
    "footprints": "footprints.geojson",
    "vegetation": "vegetation.tif",
    "dsm": "dsm.tif",
}
#: layers a site may lack (a missing vegetation layer loads as all False, a missing DSM as None)
OPTIONAL_LAYERS = ("footprints", "vegetation", "dsm")
_RESERVED_KEYS = {
    "format", "version", "name", "created", "software", "origin", "crs", "crs_wkt", "gsd_m", "width",
    "height", "e_min", "n_max", "vertical", "layers", "provenance", "stats", "satellite_view",
}  # fmt: skip


def check_satellite_view(view, where: str = "satellite_view") -> dict | None:
    """``{off_nadir_deg, azimuth_deg}`` of the orthophoto's sensor (None = a true orthophoto / unknown)."""
    if view is None:
        return None
    if isinstance(view, dict):
        values = (view.get("off_nadir_deg"), view.get("azimuth_deg"))
    elif isinstance(view, (list, tuple)) and len(view) == 2:
        values = tuple(view)
    else:
        raise InputError(f"{where} must be {{off_nadir_deg, azimuth_deg}} or a pair, got {view!r}")
    try:
        off, az = (float(v) for v in values)
    except (TypeError, ValueError):
        raise InputError(f"{where} needs numeric off_nadir_deg and azimuth_deg, got {view!r}") from None
    if not (np.isfinite(off) and 0.0 <= off < 60.0 and np.isfinite(az)):
        raise InputError(f"{where}: off_nadir_deg must be in [0, 60) and azimuth_deg finite, got {off}, {az}")
    return {"off_nadir_deg": off, "azimuth_deg": az % 360.0}


class Site:
    """A loaded site: layers on one grid, frame conversions, DEM lifting and tile extraction."""

    def __init__(
        self,
        *,
        path: Path | None,
        name: str,
        frame: SiteFrame,
        grid: MapGrid,
        satellite: np.ndarray,
        dem: np.ndarray,
        buildings: np.ndarray,
        metadata: dict,
        vegetation: np.ndarray | None = None,
        dsm: np.ndarray | None = None,
    ) -> None:
        _check_layers(grid, satellite, dem, buildings, vegetation, dsm)
        self.path = path
        self.name = name
        self.frame = frame
        self.grid = grid
        self.satellite = satellite
        self.dem = dem.astype(np.float32, copy=False)
        self.buildings = buildings.astype(bool, copy=False)
        # tree crowns (woods, scrub, forests, orchards, tree rows): all False when the site has no layer
        self.vegetation = (np.zeros(grid.shape, dtype=bool) if vegetation is None else vegetation.astype(bool, copy=False))
        # surface model (ellipsoidal heights of roofs, crowns and ground; NaN = nodata), or None
        self.dsm = None if dsm is None else dsm.astype(np.float32, copy=False)
        self.metadata = metadata
        self._samplers: dict[str, TileSampler] = {}
        self._footprints: list | None = None

    def __repr__(self) -> str:
        g = self.grid
        return f"Site({self.name!r}, {g.width}x{g.height} px at {g.gsd_m:g} m, origin {self.frame.origin_lat:.6f}, {self.frame.origin_lon:.6f})"

    # --- metadata views -------------------------------------------------------------------
    @property
    def vertical(self) -> VerticalDatum:
        return VerticalDatum.from_dict(self.metadata.get("vertical"))

    @property
    def provenance(self) -> dict:
        return dict(self.metadata.get("provenance") or {})

    @property
    def satellite_view(self) -> dict | None:
        """The orthophoto's sensor direction ``{off_nadir_deg, azimuth_deg}`` (toward the sensor,
        clockwise from north), or None for a true orthophoto / unknown: roofs lean away from it."""
        return check_satellite_view(self.metadata.get("satellite_view"), f"{self.path or self.name}: site.yaml satellite_view")

    @property
    def footprints(self) -> list:
        """Building footprints as shapely geometries in site (E, N); empty when the site has none."""
        if self._footprints is None:
            self._footprints = []
            fname = (self.metadata.get("layers") or {}).get("footprints")
            if fname and self.path is not None and (self.path / fname).is_file():
                from aeromap_fg.site.footprints import read_geojson_geometries, to_site_frame

                geoms = read_geojson_geometries(self.path / fname)
                self._footprints = to_site_frame(geoms, WGS84_CRS, self.frame)
        return self._footprints

    # --- geometry ---------------------------------------------------------------------------
    def height(self, e, n) -> np.ndarray:
        """Bilinear DEM height (ellipsoidal m) at site (E, N); NaN outside the map or on nodata."""
        u, v = self.grid.enu_to_pixel(e, n)
        return bilinear(self.dem, u, v)

    def lift(self, e, n) -> np.ndarray:
        """DEM lifting l(m) = [E, N, h_DEM(E, N)], shape (..., 3); h is NaN outside/nodata."""
        e = np.asarray(e, dtype=float)
        n = np.asarray(n, dtype=float)
        e, n = np.broadcast_arrays(e, n)
        return np.stack([e, n, self.height(e, n)], axis=-1)

    def lift_pixels(self, u, v) -> np.ndarray:
        """DEM lifting of map pixels (u, v): (..., 3) site [E, N, h]."""
        e, n = self.grid.pixel_to_enu(u, v)
        return self.lift(e, n)

    def in_buildings(self, e, n) -> np.ndarray:
        """True where (E, N) falls in a building-mask pixel (nearest pixel); False outside the map."""
        return self._in_mask(self.buildings, e, n)

    def in_vegetation(self, e, n) -> np.ndarray:
        """True where (E, N) falls in a vegetation-mask pixel (nearest pixel); False outside the map."""
        return self._in_mask(self.vegetation, e, n)

    @property
    def has_vegetation(self) -> bool:
        """Whether the site directory has a vegetation layer (else ``vegetation`` is all False)."""
        return "vegetation" in (self.metadata.get("layers") or {})

    @property
    def has_dsm(self) -> bool:
        """Whether the site has a surface model (``dsm.tif``)."""
        return self.dsm is not None

    def _in_mask(self, mask: np.ndarray, e, n) -> np.ndarray:
        u, v = self.grid.enu_to_pixel(e, n)
        j = np.floor(np.asarray(u) + 0.5)
        i = np.floor(np.asarray(v) + 0.5)
        inside = (j >= 0) & (j < self.grid.width) & (i >= 0) & (i < self.grid.height)
        jj = np.where(inside, j, 0).astype(np.int64)
        ii = np.where(inside, i, 0).astype(np.int64)
        return inside & mask[ii, jj]

    def tile(
        self,
        center_en,
        size_m: float,
        out_px: int,
        yaw_rad: float = 0.0,
        scale: float = 1.0,
        *,
        layer: str = "satellite",
    ) -> MapTile:
        """A square tile of ground side ``size_m * scale`` at ``out_px`` px around ``center_en``.

        ``layer`` is ``satellite`` (bilinear, antialiased), ``dem`` (bilinear, NaN outside),
        ``buildings`` or ``vegetation`` (nearest, uint8 0/1). See ``aeromap_fg.site.tile`` for the geometry.
        """
        return self._sampler(layer).sample(center_en, size_m, out_px, yaw_rad, scale)

    def _sampler(self, layer: str) -> TileSampler:
        import cv2

        if layer not in self._samplers:
            if layer == "satellite":
                s = TileSampler(self.satellite, self.grid, layer, interpolation=cv2.INTER_LINEAR, antialias=True)
            elif layer == "dem":
                s = TileSampler(self.dem, self.grid, layer, interpolation=cv2.INTER_LINEAR, antialias=False)
            elif layer in ("buildings", "vegetation"):
                mask = self.buildings if layer == "buildings" else self.vegetation
                s = TileSampler(mask.astype(np.uint8), self.grid, layer, interpolation=cv2.INTER_NEAREST, antialias=False)
            else:
                raise InputError(f"unknown site layer {layer!r} (satellite, dem, buildings, vegetation)")
            self._samplers[layer] = s
        return self._samplers[layer]

    # --- summaries ----------------------------------------------------------------------------
    def bounds_wgs84(self) -> list[float]:
        """[min_lon, min_lat, max_lon, max_lat] of the map extent (densified edges)."""
        e0, n0, e1, n1 = self.grid.bounds_enu
        t = np.linspace(0.0, 1.0, 33)
        e = np.concatenate([e0 + (e1 - e0) * t, np.full_like(t, e1), e1 - (e1 - e0) * t, np.full_like(t, e0)])
        n = np.concatenate([np.full_like(t, n0), n0 + (n1 - n0) * t, np.full_like(t, n1), n1 - (n1 - n0) * t])
        lat, lon, _ = self.frame.enu_to_wgs84(e, n, 0.0)
        return [float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())]

    def stats(self) -> dict:
        finite = np.isfinite(self.dem)
        return {
            "dem_min_m": float(np.min(self.dem[finite])) if finite.any() else None,
            "dem_max_m": float(np.max(self.dem[finite])) if finite.any() else None,
            "dem_valid_fraction": float(finite.mean()),
            "building_fraction": float(self.buildings.mean()),
            "vegetation_fraction": float(self.vegetation.mean()),
            **({"dsm_valid_fraction": float(np.isfinite(self.dsm).mean())} if self.dsm is not None else {}),
        }

    def info(self) -> dict:
        """The summary printed by ``aeromap-fg site info`` (JSON-serialisable)."""
        g = self.grid
        e0, n0, e1, n1 = g.bounds_enu
        d = {
            "name": self.name,
            "path": str(self.path) if self.path else None,
            "crs": self.frame.proj_string,
            "origin": self.frame.to_dict(),
            "gsd_m": g.gsd_m,
            "width": g.width,
            "height": g.height,
            "bounds_wgs84": self.bounds_wgs84(),
            "bounds_enu": [e0, n0, e1, n1],
            "extent_m": [e1 - e0, n1 - n0],
            "satellite_bands": int(self.satellite.shape[2]),
            "vertical": self.vertical.to_dict(),
            "satellite_view": self.satellite_view,
        }
        d.update(self.stats())
        d["n_footprints"] = len(self.footprints)
        d["has_truth"] = bool(self.path is not None and (self.path / "truth").is_dir())
        d["has_vegetation"] = self.has_vegetation
        d["has_dsm"] = self.has_dsm
        return d


def _check_layers(grid: MapGrid, satellite: np.ndarray, dem: np.ndarray, buildings: np.ndarray,
                  vegetation: np.ndarray | None = None, dsm: np.ndarray | None = None) -> None:
    hw = grid.shape
    if satellite.ndim != 3 or satellite.shape[:2] != hw or satellite.shape[2] not in (3, 4):
        raise InputError(f"satellite layer must be (H, W, 3|4) = {hw} + bands, got {satellite.shape}")
    if satellite.dtype != np.uint8:
        raise InputError(f"satellite layer must be uint8, got {satellite.dtype}")
    if dem.shape != hw:
        raise InputError(f"DEM layer must be {hw}, got {dem.shape}")
    if buildings.shape != hw:
        raise InputError(f"buildings layer must be {hw}, got {buildings.shape}")
    if vegetation is not None and vegetation.shape != hw:
        raise InputError(f"vegetation layer must be {hw}, got {vegetation.shape}")
    if dsm is not None and dsm.shape != hw:
        raise InputError(f"DSM layer must be {hw}, got {dsm.shape}")


# --- writing --------------------------------------------------------------------------------
def write_site(
    out_dir: str | Path,
    *,
    name: str,  # site.yaml ``name``
    frame: SiteFrame,  # the local ENU frame (origin, CRS)
    grid: MapGrid,  # the raster grid every layer shares
    satellite: np.ndarray,  # (H, W, 3|4) uint8 orthophoto (a grey (H, W) one is repeated to RGB)
    dem: np.ndarray,  # (H, W) ellipsoidal heights, m
    buildings: np.ndarray,  # (H, W) building mask (any truthy dtype)
    provenance: dict,
    vertical: VerticalDatum | dict | None = None,
    footprints: Iterable | None = None,
    extra_metadata: dict | None = None,
    satellite_view: dict | tuple | None = None,
    vegetation: np.ndarray | None = None,
    dsm: np.ndarray | None = None,
) -> Path:
    """Write a site directory; ``dem`` is already ellipsoidal, ``footprints`` shapely polygons in site (E, N).

    ``vegetation``: optional bool mask of tree crowns on the grid (``vegetation.tif``); None
    writes no vegetation layer (readers then see an all-False mask).  ``dsm``: optional
    surface model on the grid, ellipsoidal heights, NaN = nodata (``dsm.tif``).
    """
    import rasterio

    satellite = np.asarray(satellite)
    if satellite.ndim == 2:
        satellite = np.repeat(satellite[:, :, None], 3, axis=2)
    dem = np.asarray(dem, dtype=np.float32)
    buildings = np.asarray(buildings).astype(bool)
    vegetation = None if vegetation is None else np.asarray(vegetation).astype(bool)
    dsm = None if dsm is None else np.asarray(dsm, dtype=np.float32)
    _check_layers(grid, satellite, dem, buildings, vegetation, dsm)
    if isinstance(vertical, dict) or vertical is None:
        vertical = VerticalDatum.from_dict(vertical)
    satellite_view = check_satellite_view(satellite_view)
    extra = dict(extra_metadata or {})
    clash = sorted(set(extra) & _RESERVED_KEYS)
    if clash:
        raise InputError(f"extra_metadata may not override reserved site.yaml keys: {', '.join(clash)}")

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"site output {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    crs = rasterio.crs.CRS.from_wkt(frame.crs.to_wkt())
    profile = dict(driver="GTiff", width=grid.width, height=grid.height, crs=crs, transform=grid.transform,
                   tiled=True, blockxsize=256, blockysize=256, compress="deflate")  # fmt: skip
    if grid.width < 256 or grid.height < 256:
        profile.update(tiled=False)
        profile.pop("blockxsize")
        profile.pop("blockysize")

    nb = satellite.shape[2]
    with rasterio.open(out / LAYER_FILES["satellite"], "w", count=nb, dtype="uint8", photometric="RGB",
                       predictor=2, **profile) as dst:  # fmt: skip
        dst.write(np.moveaxis(satellite, 2, 0))
        for b, desc in enumerate(("red", "green", "blue", "nir")[:nb], start=1):
            dst.set_band_description(b, desc)
    with rasterio.open(out / LAYER_FILES["dem"], "w", count=1, dtype="float32", nodata=float("nan"),
                       predictor=3, **profile) as dst:  # fmt: skip
        dst.write(dem, 1)
        dst.set_band_description(1, "ellipsoidal height (m, WGS84)")
    with rasterio.open(out / LAYER_FILES["buildings"], "w", count=1, dtype="uint8", **profile) as dst:
        dst.write(buildings.astype(np.uint8), 1)
        dst.set_band_description(1, "building mask (1 = building)")

    layers = {k: LAYER_FILES[k] for k in ("satellite", "dem", "buildings")}
    if vegetation is not None:
        with rasterio.open(out / LAYER_FILES["vegetation"], "w", count=1, dtype="uint8", **profile) as dst:
            dst.write(vegetation.astype(np.uint8), 1)
            dst.set_band_description(1, "vegetation mask (1 = tree crowns: wood, scrub, forest, orchard, tree rows)")
        layers["vegetation"] = LAYER_FILES["vegetation"]
    elif (out / LAYER_FILES["vegetation"]).exists():
        (out / LAYER_FILES["vegetation"]).unlink()  # stale layer of an earlier build
    if dsm is not None:
        with rasterio.open(out / LAYER_FILES["dsm"], "w", count=1, dtype="float32", nodata=float("nan"),
                           predictor=3, **profile) as dst:  # fmt: skip
            dst.write(dsm, 1)
            dst.set_band_description(1, "surface height (m, WGS84 ellipsoidal): roofs, crowns, ground")
        layers["dsm"] = LAYER_FILES["dsm"]
    elif (out / LAYER_FILES["dsm"]).exists():
        (out / LAYER_FILES["dsm"]).unlink()  # stale layer of an earlier build
    footprints = list(footprints) if footprints is not None else None
    if footprints is not None:
        from aeromap_fg.site.footprints import write_geojson

        write_geojson(out / LAYER_FILES["footprints"], footprints, frame)
        layers["footprints"] = LAYER_FILES["footprints"]
    elif (out / LAYER_FILES["footprints"]).exists():
        (out / LAYER_FILES["footprints"]).unlink()  # stale footprints of an earlier build

    from aeromap_fg import __version__

    site = Site(path=out, name=name, frame=frame, grid=grid, satellite=satellite, dem=dem, buildings=buildings, metadata={},
                vegetation=vegetation, dsm=dsm)
    meta: dict[str, Any] = {
        "format": SITE_FORMAT,
        "version": SITE_VERSION,
        "name": str(name),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "software": f"aeromap_fg {__version__}",
        "origin": frame.to_dict(),
        "crs": frame.proj_string,
        **grid.to_dict(),
        "vertical": vertical.to_dict(),
        "layers": layers,
        "provenance": _plain(provenance or {}),
        "stats": {**site.stats(), "bounds_wgs84": site.bounds_wgs84()},
    }
    if satellite_view is not None:
        meta["satellite_view"] = satellite_view
    meta.update(_plain(extra))
    with open(out / "site.yaml", "w") as fh:
        yaml.safe_dump(meta, fh, sort_keys=False, width=120)
    return out


def _plain(obj):
    """Numpy scalars/arrays and paths to plain YAML-safe Python."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


# --- reading --------------------------------------------------------------------------------
def load_site(path: str | Path) -> Site:
    """Load a site directory (``site.yaml`` + layers); raises InputError on anything missing or inconsistent."""
    from aeromap_fg.geo.raster import open_raster

    root = Path(path)
    if root.is_file() and root.name == "site.yaml":
        root = root.parent
    if not root.is_dir():
        raise InputError(f"site directory not found: {root}")
    meta_path = root / "site.yaml"
    if not meta_path.is_file():
        raise InputError(f"{root} is not a site directory (no site.yaml); build one with 'aeromap-fg site build'")
    meta = read_yaml_mapping(meta_path, InputError)
    version = meta.get("version", SITE_VERSION)
    if not isinstance(version, int) or version > SITE_VERSION:
        raise InputError(f"{meta_path} has site format version {version!r}; this aeromap_fg reads up to {SITE_VERSION}")
    frame = SiteFrame.from_dict(meta.get("origin") or {})
    grid = MapGrid.from_dict(meta)
    listed = meta.get("layers") or {}
    layers = {**{k: v for k, v in LAYER_FILES.items() if k not in OPTIONAL_LAYERS}, **listed}

    def read(layer: str, what: str):
        with open_raster(root / layers[layer], f"site {what} layer") as src:
            if (src.height, src.width) != grid.shape:
                raise InputError(f"{root / layers[layer]} is {src.width}x{src.height} px, site.yaml says {grid.width}x{grid.height}")
            if not np.allclose(tuple(src.transform)[:6], tuple(grid.transform)[:6], rtol=0, atol=1e-6 * max(1.0, grid.gsd_m)):
                raise InputError(f"{root / layers[layer]} geotransform disagrees with the grid in site.yaml")
            return src.read(masked=False), src.nodata

    sat, _ = read("satellite", "satellite")
    if sat.shape[0] == 1:
        sat = np.repeat(sat, 3, axis=0)
    if sat.dtype != np.uint8 or sat.shape[0] not in (3, 4):
        raise InputError(f"{root / layers['satellite']} must be uint8 with 3 or 4 bands, got {sat.dtype} x {sat.shape[0]}")
    dem, dem_nodata = read("dem", "DEM")
    dem = dem[0].astype(np.float32)
    if dem_nodata is not None and np.isfinite(dem_nodata):
        dem[dem == dem_nodata] = np.nan
    bld, _ = read("buildings", "buildings")
    veg = None
    if "vegetation" in layers:  # optional: older sites have none
        if not (root / layers["vegetation"]).is_file():
            raise InputError(f"{meta_path} lists a vegetation layer {layers['vegetation']} that does not exist")
        veg = read("vegetation", "vegetation")[0][0] > 0
    dsm = None
    if "dsm" in layers:  # optional: a surface model for lifting roof matches
        if not (root / layers["dsm"]).is_file():
            raise InputError(f"{meta_path} lists a DSM layer {layers['dsm']} that does not exist")
        dsm_raw, dsm_nodata = read("dsm", "DSM")
        dsm = dsm_raw[0].astype(np.float32)
        if dsm_nodata is not None and np.isfinite(dsm_nodata):
            dsm[dsm == dsm_nodata] = np.nan
    check_satellite_view(meta.get("satellite_view"), f"{meta_path}: satellite_view")
    return Site(
        path=root,
        name=str(meta.get("name", root.name)),
        frame=frame,
        grid=grid,
        satellite=np.ascontiguousarray(np.moveaxis(sat, 0, 2)),
        dem=dem,
        buildings=bld[0] > 0,
        metadata=meta,
        vegetation=veg,
        dsm=dsm,
    )


def format_info(info: dict) -> str:
    """``Site.info()`` as the aligned lines ``aeromap-fg site info`` prints."""
    e0, n0, e1, n1 = info["bounds_enu"]
    lon0, lat0, lon1, lat1 = info["bounds_wgs84"]
    fmt = lambda x: "n/a" if x is None else f"{x:.2f}"  # noqa: E731
    lines = [
        f"site        {info['name']}  ({info['path']})",
        f"origin      lat {info['origin']['lat']:.7f}  lon {info['origin']['lon']:.7f}  h {info['origin']['h']:.2f} m",
        f"crs         {info['crs']}",
        f"grid        {info['width']} x {info['height']} px at {info['gsd_m']:g} m/px  ({info['extent_m'][0]:.1f} x {info['extent_m'][1]:.1f} m)",
        f"extent ENU  E {e0:.2f} .. {e1:.2f}  N {n0:.2f} .. {n1:.2f} m",
        f"extent WGS  lon {lon0:.7f} .. {lon1:.7f}  lat {lat0:.7f} .. {lat1:.7f}",
        f"DEM         {fmt(info['dem_min_m'])} .. {fmt(info['dem_max_m'])} m ellipsoidal  (valid {100 * info['dem_valid_fraction']:.1f}%)",
        f"vertical    {info['vertical']}",
        f"buildings   {100 * info['building_fraction']:.2f}% of the map, {info['n_footprints']} footprints",
        f"vegetation  " + (f"{100 * info['vegetation_fraction']:.2f}% of the map" if info.get("has_vegetation") else "no layer"),
        f"dsm         " + (f"valid {100 * info['dsm_valid_fraction']:.1f}%" if info.get("has_dsm") else "no layer"),
        f"satellite   {info['satellite_bands']} bands, "
        + ("true orthophoto (no satellite_view)" if not info["satellite_view"] else
           f"seen {info['satellite_view']['off_nadir_deg']:g} deg off nadir from azimuth {info['satellite_view']['azimuth_deg']:g} deg"),
    ]
    return "\n".join(lines)
