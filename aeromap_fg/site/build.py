"""Build a site directory from real map priors (what ``aeromap-fg site build`` runs).

The satellite/orthophoto GeoTIFF (RGB or RGBN, any CRS) and the bare-earth DEM GeoTIFF
(any CRS, with nodata) are resampled with ``rasterio.warp.reproject`` (bilinear) onto one
north-up grid in the site frame; the grid covers the part of the satellite extent that the
DEM also covers. The site origin defaults to the centre of the satellite extent and the
GSD to the satellite's native resolution. An orthometric DEM is turned into ellipsoidal
heights h = H + N. Footprints (GeoJSON, .osm, .osm.pbf) are rasterised into the mask B.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import shapely
from tqdm import tqdm

from aeromap_fg.errors import InputError
from aeromap_fg.geo.frame import WGS84_CRS, SiteFrame, as_crs, transformer
from aeromap_fg.geo.raster import apply_affine, open_raster
from aeromap_fg.geo.vertical import VerticalDatum
from aeromap_fg.io.hashing import sha256_file
from aeromap_fg.io.outdir import atomic_output_dir, check_output_dir
from aeromap_fg.site.directory import check_satellite_view, write_site
from aeromap_fg.site.footprints import Footprints, footprint_kind, load_footprints, load_vegetation, rasterize_footprints
from aeromap_fg.site.grid import MapGrid

log = logging.getLogger(__name__)

#: ``--origin`` farther than this from the nearest point of the map (satellite and DEM
#: overlap) is refused: the site frame is a local tangent plane at the origin, whose
#: height departs from the ground by d^2 / 2R (8 m at 10 km), and such an origin is far
#: likelier a typo (swapped or mistyped LAT LON) than a choice.
MAX_ORIGIN_DISTANCE_M = 10_000.0


def raster_footprint(src, frame: SiteFrame, densify: int = 32) -> shapely.Polygon:
    """The raster's outer boundary as a polygon in site (E, N), edges densified for curvature."""
    w, h = src.width, src.height
    t = np.linspace(0.0, 1.0, densify + 1)[:-1]
    cols = np.concatenate([t * w, np.full_like(t, w), w - t * w, np.zeros_like(t)])
    rows = np.concatenate([np.zeros_like(t), t * h, np.full_like(t, h), h - t * h])
    x, y = apply_affine(src.transform, cols, rows)
    e, n = frame.from_crs(src.crs, np.asarray(x), np.asarray(y))
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(n))):
        raise InputError(f"{src.name}: raster extent cannot be expressed in the site frame (too far from the origin)")
    poly = shapely.Polygon(np.column_stack([e, n]))
    return poly if poly.is_valid else shapely.make_valid(poly)


def extent_centre_wgs84(src) -> tuple[float, float]:
    """(lat, lon) of the centre of a raster's extent (centre pixel position in its own CRS)."""
    x, y = apply_affine(src.transform, src.width / 2.0, src.height / 2.0)
    lon, lat = transformer(src.crs, WGS84_CRS).transform(x, y)
    if not (np.isfinite(lat) and np.isfinite(lon)):
        raise InputError(f"{src.name}: the centre of the raster has no WGS84 position (check its CRS)")
    return float(lat), float(lon)


def native_gsd_m(src, frame: SiteFrame) -> float:
    """The raster's pixel size in metres: its nominal resolution for a metric projected CRS,
    else measured on the ground in the site frame at the raster's centre."""
    crs = as_crs(src.crs)
    if crs.is_projected:
        factor = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
        return float(np.mean(np.abs(src.res)) * factor)
    c, r = src.width / 2.0, src.height / 2.0
    x, y = apply_affine(src.transform, [c, c + 1.0, c], [r, r, r + 1.0])
    e, n = frame.from_crs(src.crs, x, y)
    return float(np.mean([np.hypot(e[1] - e[0], n[1] - n[0]), np.hypot(e[2] - e[0], n[2] - n[0])]))


def check_grid_size(width: int, height: int, n_bands: int, gsd_m: float, out: Path) -> None:
    """Refuse a grid whose layers would not fit in memory or on disk, with the figures, before allocating any.

    Memory: the reprojected satellite bands as float32 and their uint8 stretch (about
    three float copies of every band on the way), the DEM as float32 and float64
    (geoid), the masks. Disk: the uncompressed layers.
    """
    import os
    import shutil

    pixels = float(width) * float(height)
    need_mem = pixels * (n_bands * (3 * 4 + 1) + 4 + 8 + 2)
    need_disk = pixels * (3 + 4 + 2)
    gib = 1024.0**3
    hint = f"the grid is {width} x {height} px at {gsd_m:g} m; choose a larger --gsd"
    try:
        have_mem = float(os.sysconf("SC_PAGE_SIZE")) * float(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        have_mem = float("inf")
    if need_mem > have_mem:
        raise InputError(f"site layers would need about {need_mem / gib:,.1f} GiB of memory, this machine has "
                         f"{have_mem / gib:,.1f} GiB ({hint})")
    parent = next((p for p in [out.parent, *out.parent.parents] if p.exists()), None)
    if parent is not None:
        free = float(shutil.disk_usage(parent).free)
        if need_disk > free:
            raise InputError(f"site layers would need about {need_disk / gib:,.1f} GiB on disk, {parent} has "
                             f"{free / gib:,.1f} GiB free ({hint})")


def _layer_provenance(path: Path, src, **extra) -> dict:
    crs = as_crs(src.crs)
    return {
        "source": str(path.resolve()),
        "sha256": sha256_file(path),
        "crs": crs.to_string(),
        "resolution": [float(abs(src.res[0])), float(abs(src.res[1]))],
        "resolution_unit": (crs.axis_info[0].unit_name if crs.axis_info else "unknown"),
        "size": [int(src.width), int(src.height)],
        "bands": int(src.count),
        "dtype": str(src.dtypes[0]),
        "nodata": None if src.nodata is None else float(src.nodata),
        **extra,
    }


def _vector_provenance(path: str | Path, loaded: Footprints) -> dict:
    """Where a vector layer (footprints, vegetation) came from, for site.yaml; the caller adds its own settings."""
    return {
        "source": str(Path(path).resolve()),
        "sha256": sha256_file(path),
        "format": footprint_kind(path),
        "crs": loaded.source_crs,
        "counts": loaded.counts,
    }


def _reproject(src, bands: list[int], grid: MapGrid, frame: SiteFrame, src_nodata: float | None) -> np.ndarray:
    """Bilinear reprojection of bands onto the site grid as float32 with NaN where there is no data.

    GDAL reads the source band by band and window by window (no full-resolution copy in
    memory) and honours its nodata value and mask band.
    """
    import rasterio
    from rasterio.warp import Resampling, reproject

    dest = np.full((len(bands), grid.height, grid.width), np.nan, dtype=np.float32)
    reproject(
        source=rasterio.band(src, bands),
        destination=dest,
        src_nodata=src_nodata,
        dst_transform=grid.transform,
        dst_crs=rasterio.crs.CRS.from_wkt(frame.crs.to_wkt()),
        dst_nodata=np.nan,
        resampling=Resampling.bilinear,
    )
    return dest


def _satellite_bands(src) -> tuple[list[int], str]:
    """Which bands to read and what they are: grey, RGB, RGB (+ alpha) or RGBN."""
    from rasterio.enums import ColorInterp

    if src.count == 1:
        return [1], "grey"
    if src.count == 3:
        return [1, 2, 3], "rgb"
    if src.count == 4:
        if src.colorinterp[3] == ColorInterp.alpha:
            return [1, 2, 3], "rgb+alpha"
        return [1, 2, 3, 4], "rgbn"
    raise InputError(
        f"satellite {src.name} has {src.count} bands; give a grey (1), RGB (3) or RGBN (4) image "
        "(select bands first, e.g. gdal_translate -b 1 -b 2 -b 3)"
    )


def _to_uint8(img: np.ndarray, dtype: str) -> tuple[np.ndarray, dict]:
    """Reprojected float bands (b, H, W, NaN outside) to uint8 (H, W, b); non-uint8 is stretched."""
    valid = np.all(np.isfinite(img), axis=0)
    if dtype == "uint8":
        out = np.clip(np.rint(np.nan_to_num(img, nan=0.0)), 0, 255).astype(np.uint8)
        info = {"stretch": None}
    else:
        vals = img[:, valid]
        if vals.size == 0:
            raise InputError("satellite image has no valid pixel inside the site")
        lo, hi = (float(x) for x in np.percentile(vals, [0.2, 99.8]))
        hi = hi if hi > lo else lo + 1.0
        # one stretch for all bands keeps the colour balance
        out = np.clip(np.rint((np.nan_to_num(img, nan=lo) - lo) / (hi - lo) * 255.0), 0, 255).astype(np.uint8)
        info = {"stretch": [lo, hi]}
    out[:, ~valid] = 0
    return np.ascontiguousarray(np.moveaxis(out, 0, 2)), info


def geoid_separation_on_grid(vertical: VerticalDatum, grid: MapGrid, frame: SiteFrame, spacing_m: float = 50.0):
    """Geoid separation N at every pixel centre (a scalar for a constant N).

    A geoid raster is sampled every ``spacing_m`` and interpolated bilinearly in between:
    geoid models vary over kilometres, so this is exact to well under a millimetre and keeps
    large sites from transforming every pixel.
    """
    from scipy.interpolate import RegularGridInterpolator

    if vertical.geoid_raster is None:
        return float(vertical.separation(0.0, 0.0))
    step = max(1, int(round(spacing_m / grid.gsd_m)))
    rows = np.unique(np.r_[np.arange(0, grid.height, step), grid.height - 1]).astype(float)
    cols = np.unique(np.r_[np.arange(0, grid.width, step), grid.width - 1]).astype(float)
    cc, rr = np.meshgrid(cols, rows)
    lat, lon, _ = frame.enu_to_wgs84(*grid.pixel_to_enu(cc, rr))
    coarse = vertical.separation(lat, lon)
    if len(rows) == 1 or len(cols) == 1:
        return np.broadcast_to(coarse.mean(), grid.shape)
    interp = RegularGridInterpolator((rows, cols), coarse, method="linear")
    out = np.empty(grid.shape, dtype=np.float64)
    all_cols = np.arange(grid.width, dtype=float)
    for r0 in range(0, grid.height, 1024):  # row blocks bound the memory of the query points
        r = np.arange(r0, min(r0 + 1024, grid.height), dtype=float)
        qr, qc = np.meshgrid(r, all_cols, indexing="ij")
        out[r0 : r0 + len(r)] = interp(np.stack([qr.ravel(), qc.ravel()], axis=1)).reshape(qr.shape)
    return out


def build_site(
    satellite: str | Path,
    dem: str | Path,
    out: str | Path,
    *,
    buildings: str | Path | None = None,
    dem_vertical: str = "ellipsoidal",
    geoid_separation: float | None = None,
    geoid_raster: str | Path | None = None,
    gsd: float | None = None,
    building_margin: float = 0.0,
    origin: tuple[float, float] | None = None,
    name: str | None = None,
    satellite_view: tuple[float, float] | None = None,
    progress: bool = True,
    vegetation: str | Path | None = None,
    tree_row_width: float = 6.0,
    tree_radius: float | None = None,
    force: bool = True,
    dsm: str | Path | None = None,
) -> Path:
    """Resample real map priors onto one site grid and write the site directory; returns its path.

    ``vegetation``: OSM or GeoJSON (may be the ``buildings`` file) whose woods, scrub,
    forests, orchards and tree rows (buffered to ``tree_row_width`` m; single trees to
    ``tree_radius`` m when given) become the optional ``vegetation`` layer.
    ``dsm``: an optional surface model raster (e.g. a lidar DSM) in the DEM's vertical
    datum (``dem_vertical``), resampled like the DEM into the optional ``dsm`` layer.
    The site directory is written atomically (a failed build leaves a previous site
    intact); ``force=False`` refuses an existing non-empty ``out`` (``site build`` without
    ``--force``).
    """
    satellite, dem, out = Path(satellite), Path(dem), Path(out)
    check_satellite_view(satellite_view, "--satellite-view")  # before any heavy work
    check_output_dir(out, force=force, what="site directory")
    vertical = VerticalDatum(
        dem_vertical,
        geoid_separation_m=None if geoid_separation is None else float(geoid_separation),
        geoid_raster=None if geoid_raster is None else str(Path(geoid_raster).resolve()),
    )
    if buildings is not None:
        footprint_kind(buildings)  # fail on an unsupported extension before any heavy work
        if not Path(buildings).is_file():
            raise InputError(f"building footprint file not found: {buildings}")
    if vegetation is not None:
        footprint_kind(vegetation)
        if not Path(vegetation).is_file():
            raise InputError(f"vegetation file not found: {vegetation}")
    if gsd is not None and not (np.isfinite(gsd) and gsd > 0):
        raise InputError(f"--gsd must be a positive number of metres, got {gsd}")
    if building_margin < 0 or not np.isfinite(building_margin):
        raise InputError(f"--building-margin must be a non-negative number of metres, got {building_margin}")
    if geoid_raster is not None:
        with open_raster(geoid_raster, "geoid raster"):
            pass
    if dsm is not None and not Path(dsm).is_file():
        raise InputError(f"DSM file not found: {dsm}")

    # disable=None: tqdm draws only on a terminal, so a piped stderr carries just the error line
    with tqdm(total=4, desc="site build", unit="layer", disable=None if progress else True, leave=False) as steps:
        with open_raster(satellite, "satellite image") as sat_src, open_raster(dem, "DEM") as dem_src:
            bands, band_kind = _satellite_bands(sat_src)
            lat0, lon0 = origin if origin is not None else extent_centre_wgs84(sat_src)
            frame = SiteFrame(float(lat0), float(lon0), 0.0)
            gsd_m = float(gsd) if gsd is not None else native_gsd_m(sat_src, frame)

            # The site is where satellite and DEM both exist.
            sat_poly = raster_footprint(sat_src, frame)
            dem_poly = raster_footprint(dem_src, frame)
            common = sat_poly.intersection(dem_poly)
            if common.is_empty or common.area <= 0.0:
                raise InputError(
                    f"satellite {satellite.name} and DEM {dem.name} do not overlap "
                    f"(check that both are of the same place and their CRS are right)"
                )
            if origin is not None:
                away = float(common.distance(shapely.Point(0.0, 0.0)))
                if not away <= MAX_ORIGIN_DISTANCE_M:  # NaN-safe
                    raise InputError(
                        f"--origin {lat0:g} {lon0:g} is {away / 1000:.1f} km from the nearest point of the map "
                        f"(satellite and DEM), more than {MAX_ORIGIN_DISTANCE_M / 1000:g} km: check LAT LON (order, sign)")
            e0, n0, e1, n1 = common.bounds
            # snap inwards so no grid pixel sticks out of the common extent
            e_min = np.ceil(e0 / gsd_m - 1e-6) * gsd_m
            n_max = np.floor(n1 / gsd_m + 1e-6) * gsd_m
            width = int(np.floor((e1 - e_min) / gsd_m + 1e-6))
            height = int(np.floor((n_max - n0) / gsd_m + 1e-6))
            if width < 2 or height < 2:
                raise InputError(f"satellite and DEM overlap on {e1 - e0:.1f} x {n1 - n0:.1f} m, less than "
                                 f"2 x 2 pixels of {gsd_m:g} m (choose a smaller --gsd)")
            check_grid_size(width, height, len(bands), gsd_m, out)  # before any layer is allocated
            grid = MapGrid(width, height, gsd_m, float(e_min), float(n_max))
            log.debug("site grid %d x %d px at %.3f m, origin %.7f, %.7f", width, height, gsd_m, lat0, lon0)

            # satellite
            steps.set_postfix_str("satellite")
            sat_f = _reproject(sat_src, bands, grid, frame, sat_src.nodata)
            if band_kind == "rgb+alpha":
                alpha = _reproject(sat_src, [4], grid, frame, None)[0]
                sat_f[:, ~(alpha > 0)] = np.nan
            sat8, stretch = _to_uint8(sat_f, sat_src.dtypes[0])
            if sat8.shape[2] == 1:
                sat8 = np.repeat(sat8, 3, axis=2)
            sat_prov = _layer_provenance(satellite, sat_src, bands_used=band_kind, resampling="bilinear", **stretch)
            steps.update()

            # DEM
            steps.set_postfix_str("DEM")
            dem_all = dem_src.read(1, masked=True)
            nodata_src = dem_all.mask | ~np.isfinite(dem_all.data)
            if dem_src.nodata is not None and np.isfinite(dem_src.nodata):
                nodata_src |= dem_all.data == dem_src.nodata
            if nodata_src.all():
                raise InputError(f"DEM {dem} is all nodata")
            dem_f = _reproject(dem_src, [1], grid, frame, dem_src.nodata)[0]
            if not np.isfinite(dem_f).any():
                raise InputError(f"DEM {dem} has no valid height inside the satellite extent")
            dem_prov = _layer_provenance(dem, dem_src, resampling="bilinear", vertical=vertical.to_dict())
        dsm_f, dsm_prov = None, {"source": None}
        if dsm is not None:
            with open_raster(dsm, "DSM") as dsm_src:
                dsm_f = _reproject(dsm_src, [1], grid, frame, dsm_src.nodata)[0]
                if not np.isfinite(dsm_f).any():
                    raise InputError(f"DSM {dsm} has no valid height inside the site")
                dsm_prov = _layer_provenance(Path(dsm), dsm_src, resampling="bilinear", vertical=vertical.to_dict())
        if vertical.input == "orthometric":
            separation = geoid_separation_on_grid(vertical, grid, frame)
            dem_f = (dem_f + separation).astype(np.float32)
            if dsm_f is not None:
                dsm_f = (dsm_f + separation).astype(np.float32)
        steps.update()

        # the origin's height: DEM at the origin when it is on the map, else the DEM median
        h0 = float(np.nanmedian(dem_f))
        u0, v0 = grid.enu_to_pixel(0.0, 0.0)
        i0, j0 = int(np.floor(v0 + 0.5)), int(np.floor(u0 + 0.5))
        if 0 <= i0 < grid.height and 0 <= j0 < grid.width and np.isfinite(dem_f[i0, j0]):
            h0 = float(dem_f[i0, j0])
        frame = SiteFrame(frame.origin_lat, frame.origin_lon, h0)

        # buildings
        steps.set_postfix_str("buildings")
        footprints = None
        if buildings is not None:
            fp = load_footprints(buildings, frame, grid)
            mask = rasterize_footprints(fp.geometries, grid, building_margin)
            footprints = fp.geometries
            bld_prov = {
                **_vector_provenance(buildings, fp),
                "margin_m": float(building_margin),
                "rasterisation": "pixel centre inside footprint (grown by margin_m)",
            }
        else:
            mask = np.zeros(grid.shape, dtype=bool)
            bld_prov = {"source": None}
        steps.update()

        veg_mask = None
        veg_prov = {"source": None}
        if vegetation is not None:
            vg = load_vegetation(vegetation, frame, grid, tree_row_width_m=tree_row_width, tree_radius_m=tree_radius)
            veg_mask = rasterize_footprints(vg.geometries, grid)
            veg_prov = {
                **_vector_provenance(vegetation, vg),
                "tree_row_width_m": float(tree_row_width),
                "tree_radius_m": None if tree_radius is None else float(tree_radius),
                "rasterisation": "pixel centre inside a vegetation polygon (tree rows and trees buffered)",
            }

        steps.set_postfix_str("writing")
        with atomic_output_dir(out, force=force, what="site directory") as tmp:
            write_site(
                tmp,
                name=name or out.name,
                frame=frame,
                grid=grid,
                satellite=sat8,
                dem=dem_f,
                buildings=mask,
                provenance={"satellite": sat_prov, "dem": dem_prov, "buildings": bld_prov,
                            **({"vegetation": veg_prov} if vegetation is not None else {}),
                            **({"dsm": dsm_prov} if dsm is not None else {})},
                vegetation=veg_mask,
                dsm=dsm_f,
                satellite_view=satellite_view,
                vertical=vertical,
                footprints=footprints,
            )
        steps.update()
    return out
