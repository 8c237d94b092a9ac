"""Run a simulation: procedural sites written as site directories, flights rendered over them.

Output layout: ``OUT/sites/NAME/`` (site directory, with simulator truth in ``truth/``)
and ``OUT/flights/NAME/`` (flight directory naming its site by relative path).
"""

from __future__ import annotations

import json
import logging
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.flight import Camera, R_GIMBAL_CAMERA_NADIR, write_frames_csv, write_gnss_csv
from aeromap_fg.io.trajectory import write_tum
from aeromap_fg.sim.appearance import render_appearance
from aeromap_fg.sim.config import CameraConfig, FlightConfig, SimConfig, SiteConfig, load_sim_config, sim_config_from_dict
from aeromap_fg.sim.orthophoto import render_orthophoto
from aeromap_fg.sim.render import FrameRenderer, SurfaceShader
from aeromap_fg.sim.surface import DSM_CELL_M, DSM_NOISE_M, degraded_dsm
from aeromap_fg.sim.trajectory import FlightPath, fly
from aeromap_fg.sim.world import World, generate_world, vegetation_layer

log = logging.getLogger(__name__)

DEPTH_UNIT_M = 0.01


@dataclass
class SimulationResult:
    """Where everything went: site and flight directories by name, and per-flight statistics."""

    out_dir: Path
    sites: dict[str, Path] = field(default_factory=dict)
    flights: dict[str, Path] = field(default_factory=dict)
    stats: dict[str, dict] = field(default_factory=dict)


def make_camera(cfg: CameraConfig) -> Camera:
    """Camera model of a camera config: fx = fy from the horizontal field of view."""
    fx = 0.5 * cfg.width / np.tan(np.radians(cfg.hfov_deg) / 2)
    K = np.array([[fx, 0.0, (cfg.width - 1) / 2.0], [0.0, fx, (cfg.height - 1) / 2.0], [0.0, 0.0, 1.0]])
    T_bg = np.eye(4)
    T_bg[:3, 3] = cfg.gimbal_offset_m
    T_gc = np.eye(4)
    T_gc[:3, :3] = R_GIMBAL_CAMERA_NADIR
    return Camera(cfg.width, cfg.height, K, np.asarray(cfg.distortion, dtype=float), T_bg, T_gc)


def stream_seed(*parts) -> np.random.SeedSequence:
    """The seed of one named random stream (ints and strings, hashed): one stream per purpose
    and name, so adding a stream never shifts the draws of another."""
    ints = [p if isinstance(p, int) else zlib.crc32(str(p).encode()) for p in parts]
    return np.random.SeedSequence(ints)


def _grid_lookup(world: World, grid: np.ndarray, e, n) -> np.ndarray:
    """Bilinear sample of a (H, W) layer at site (E, N)."""
    u = (np.asarray(e) - world.e_min) / world.gsd - 0.5
    v = (world.n_max - np.asarray(n)) / world.gsd - 0.5
    out = cv2.remap(grid.astype(np.float32), u.astype(np.float32).reshape(-1, 1), v.astype(np.float32).reshape(-1, 1),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(np.shape(e))


def _surface_max_lookup(world: World, radius_m: float = 40.0):
    """Conservative surface top around each point (max filter of the DSM over ~radius_m)."""
    k = max(1, int(radius_m / world.gsd))
    dsm = world.dsm
    hb, wb = world.height // k, world.width // k
    if hb >= 1 and wb >= 1:
        small = dsm[: hb * k, : wb * k].reshape(hb, k, wb, k).max(axis=(1, 3))
        small = cv2.dilate(small, np.ones((3, 3), np.uint8))
    else:
        small = np.full((1, 1), dsm.max(), dtype=np.float32)

    def lookup(e, n):
        c = np.clip(((np.asarray(e) - world.e_min) / (world.gsd * k)).astype(int), 0, small.shape[1] - 1)
        r = np.clip(((world.n_max - np.asarray(n)) / (world.gsd * k)).astype(int), 0, small.shape[0] - 1)
        return small[r, c].astype(float)

    return lookup


def footprint_radius(camera: Camera, agl_max: float, off_nadir_deg: float, roll_pitch_deg: float = 12.0) -> float:
    """Horizontal reach of the image corners from the nadir point at ``agl_max`` (m)."""
    half_diag = np.arctan(np.hypot(camera.width / 2, camera.height / 2) / camera.fx)
    ang = min(np.radians(80.0), half_diag + np.radians(off_nadir_deg + roll_pitch_deg))
    return float(agl_max * np.tan(ang))


def check_inside_site(world: World, camera: Camera, path: FlightPath, indices: np.ndarray, name: str) -> None:
    """InputError when a camera footprint (rays down to the lowest ground) leaves the site extent."""
    w, h = camera.width, camera.height
    border = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1], [w / 2, 0], [w - 1, h / 2], [w / 2, h - 1], [0, h / 2]])
    xy = cv2.undistortPoints(border.reshape(-1, 1, 2).astype(np.float64), camera.K, np.asarray(camera.dist, float)).reshape(-1, 2)
    rays_c = np.column_stack([xy, np.ones(len(xy))])
    z_low = float(np.nanmin(world.dem))
    e0, e1 = world.e_min, world.e_min + world.width * world.gsd
    n0, n1 = world.n_max - world.height * world.gsd, world.n_max
    for i in indices:
        T_wc = path.T_world_body[i] @ camera.T_body_camera(path.gimbal_rpy_deg[i])
        o = T_wc[:3, 3]
        if not (e0 <= o[0] <= e1 and n0 <= o[1] <= n1):
            raise InputError(f"flight {name} leaves the site extent at t={path.t[i]:.2f} s (position E={o[0]:.1f}, N={o[1]:.1f})")
        d = rays_c @ T_wc[:3, :3].T
        if np.any(d[:, 2] >= -1e-6):
            raise InputError(f"flight {name}: camera sees the horizon at t={path.t[i]:.2f} s (too far off nadir)")
        s = (z_low - o[2]) / d[:, 2]
        p = o[None, :2] + s[:, None] * d[:, :2]
        if p[:, 0].min() < e0 or p[:, 0].max() > e1 or p[:, 1].min() < n0 or p[:, 1].max() > n1:
            raise InputError(
                f"flight {name}: camera footprint leaves the site extent at t={path.t[i]:.2f} s "
                f"(site E [{e0:.0f}, {e1:.0f}], N [{n0:.0f}, {n1:.0f}]; footprint E [{p[:, 0].min():.0f}, {p[:, 0].max():.0f}], "
                f"N [{p[:, 1].min():.0f}, {p[:, 1].max():.0f}])"
            )


# ------------------------------------------------------------------------------ sites
def build_world(site: SiteConfig, seed: int) -> World:
    world = generate_world(site, np.random.default_rng(stream_seed(seed, "site", site.name, site.seed_offset)))
    if site.terrain.dem_geotiff:
        _apply_real_dem(world, site)
    return world


def resolve_data_path(path: str) -> Path:
    """A data path from a config: as given (absolute or relative to the working directory),
    else relative to the source checkout's root (where ``../shared/data`` lives)."""
    p = Path(path).expanduser()
    if p.is_file() or p.is_absolute():
        return p
    alt = Path(__file__).resolve().parents[2] / p
    return alt if alt.is_file() else p


def _reproject_to_world(path: str, world: World, frame, bands) -> np.ndarray:
    import rasterio
    from rasterio.warp import Resampling, reproject

    path = resolve_data_path(path)
    if not path.is_file():
        raise InputError(f"GeoTIFF not found: {path}")
    with rasterio.open(path) as src:
        if src.crs is None:
            raise InputError(f"{path}: GeoTIFF has no CRS")
        dest = np.full((len(bands), world.height, world.width), np.nan, dtype=np.float32)
        reproject(source=rasterio.band(src, list(bands)), destination=dest, src_nodata=src.nodata,
                  dst_transform=world.transform(), dst_crs=rasterio.crs.CRS.from_wkt(frame.crs.to_wkt()),
                  dst_nodata=np.nan, resampling=Resampling.bilinear)  # fmt: skip
    missing = np.isnan(dest).any(axis=0)
    if missing.mean() > 0.02:
        raise InputError(f"{path} does not cover the site extent ({100 * missing.mean():.1f}% of the site without data)")
    if missing.any():  # small gaps (edges, nodata specks): nearest valid value
        from scipy import ndimage

        log.info("%s: filling %.2f%% of the site without data from the nearest valid pixel", path, 100 * missing.mean())
        near = ndimage.distance_transform_edt(missing, return_distances=False, return_indices=True)
        dest = dest[:, near[0], near[1]]
    return dest


def _apply_real_dem(world: World, site: SiteConfig) -> None:
    """Replace the synthetic DEM by a real one (buildings keep their height above the ground)."""
    frame = site_frame(site, world)
    dem = _reproject_to_world(site.terrain.dem_geotiff, world, frame, [1])[0]
    if not site.terrain.dem_is_ellipsoidal:
        dem = dem - float(np.mean(dem)) + site.terrain.base_height_m
    old = world.dem
    for b in world.buildings:
        b.base_m = float(b.base_m - _grid_lookup(world, old, b.polygon.centroid.x, b.polygon.centroid.y)
                         + _grid_lookup(world, dem, b.polygon.centroid.x, b.polygon.centroid.y))  # fmt: skip
    world.dem = dem.astype(np.float32)


def _roof_colours(world: World) -> np.ndarray:
    return np.array([b.colour for b in world.buildings] or [0], dtype=np.int32)


def site_frame(site: SiteConfig, world: World):
    from aeromap_fg.geo.frame import SiteFrame

    return SiteFrame(site.origin_lat, site.origin_lon, float(world.dem[world.height // 2, world.width // 2]))


def _write_truth(out: Path, world: World, frame, grid, frame_rgb: np.ndarray, info: dict) -> None:
    """Simulator-only truth: true DSM, frame appearance, buildings with heights, OSM links."""
    import rasterio
    from shapely.geometry import mapping

    from aeromap_fg.geo.frame import WGS84_CRS, reproject_geometry

    truth = out / "truth"
    truth.mkdir(parents=True, exist_ok=True)
    crs = rasterio.crs.CRS.from_wkt(frame.crs.to_wkt())
    prof = dict(driver="GTiff", width=grid.width, height=grid.height, crs=crs, transform=grid.transform, compress="deflate")
    with rasterio.open(truth / "dsm.tif", "w", count=1, dtype="float32", predictor=3, **prof) as dst:
        dst.write(world.dsm.astype(np.float32), 1)
        dst.set_band_description(1, "true surface: ellipsoidal height of ground, roofs and tree crowns (m)")
    with rasterio.open(truth / "building_height.tif", "w", count=1, dtype="float32", predictor=3, **prof) as dst:
        dst.write(world.building_height.astype(np.float32), 1)
        dst.set_band_description(1, "roof height above the DEM (m), 0 outside buildings")
    with rasterio.open(truth / "frame_appearance.tif", "w", count=3, dtype="uint8", photometric="RGB", **prof) as dst:
        dst.write(np.moveaxis(frame_rgb, 2, 0))
    cv2.imwrite(str(truth / "building_id.png"), (world.building_id + 1).astype(np.uint16))
    in_osm = {k: i for i, k in enumerate(world.osm_source)}
    feats = []
    for k, b in enumerate(world.buildings):
        g = reproject_geometry(b.polygon, frame.crs, WGS84_CRS)
        feats.append({
            "type": "Feature",
            "properties": {"id": k, "height_m": round(b.height_m, 3), "eave_height_m": round(b.eave_height_m, 3),
                           "roof": b.roof, "base_m": round(b.base_m, 3), "roof_top_m": round(b.base_m + b.height_m, 3),
                           "osm_index": in_osm.get(k)},
            "geometry": mapping(g),
        })  # fmt: skip
    (truth / "buildings.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    (truth / "truth.yaml").write_text(yaml.safe_dump(info, sort_keys=False))


def write_world_site(out: Path, world: World, site: SiteConfig, seed: int) -> tuple[Path, np.ndarray]:
    """Write the site directory (map appearance, DEM, incomplete OSM) + truth; returns the frame texture."""
    from aeromap_fg.site import MapGrid, write_site
    from aeromap_fg.site.footprints import rasterize_footprints

    frame = site_frame(site, world)
    grid = MapGrid(world.width, world.height, world.gsd, world.e_min, world.n_max)
    real_map = real_frame = None
    if site.map_appearance.texture_geotiff:
        real_map = _real_texture(site.map_appearance.texture_geotiff, site.map_appearance.texture_bands, world, frame)
    if site.frame_appearance.texture_geotiff:
        real_frame = _real_texture(site.frame_appearance.texture_geotiff, site.frame_appearance.texture_bands, world, frame)
    elif real_map is not None:
        real_frame = real_map
    map_rgb = render_appearance(world, site.map_appearance, np.random.default_rng(stream_seed(seed, "map", site.name)), real_map)
    if site.fine_detail.enabled:  # the map is the fine ground seen by a satellite: averaged, blurred, noisy
        from aeromap_fg.sim.detail import GroundDetail, composite_map

        detail = GroundDetail(world, site.fine_detail, detail_seed(seed, site), map_rgb)
        map_rgb = composite_map(world, map_rgb, detail, site.fine_detail, int(stream_seed(seed, "map-sensor", site.name).generate_state(1)[0]))
    if site.map_view.off_nadir_deg > 0:
        app = site.map_appearance
        shader = SurfaceShader(map_rgb, (world.gsd, world.e_min, world.n_max), world.dem, world.building_id, _roof_colours(world),
                               app.sun_azimuth_deg, app.sun_elevation_deg)  # fmt: skip
        map_rgb = render_orthophoto(world.dsm, world.dem, shader, site.map_view.off_nadir_deg, site.map_view.azimuth_deg)
    frame_rgb = render_appearance(world, site.frame_appearance, np.random.default_rng(stream_seed(seed, "frm", site.name)), real_frame)
    osm_mask = rasterize_footprints(world.osm_footprints, grid)
    # its own random stream: the layers above do not depend on it
    veg_mask = vegetation_layer(world, site.osm.vegetation_completeness, np.random.default_rng(stream_seed(seed, "vegetation", site.name)))
    dsm = degraded_dsm(world.dsm, world.gsd, np.random.default_rng(stream_seed(seed, "dsm", site.name)))
    n_b = len(world.buildings)
    provenance = {
        "generator": "aeromap_fg.sim (procedural)",
        "seed": int(seed),
        "config": _plain_cfg(site),
        "satellite": ("synthetic orthophoto (map appearance)" if real_map is None else f"{site.map_appearance.texture_geotiff} + synthetic buildings")
        + (f", seen {site.map_view.off_nadir_deg:g} deg off nadir from azimuth {site.map_view.azimuth_deg:g} deg (buildings lean)"
           if site.map_view.off_nadir_deg > 0 else ", true orthophoto"),
        "dem": "synthetic bare earth" if not site.terrain.dem_geotiff else str(site.terrain.dem_geotiff),
        "buildings": f"synthetic OSM layer: {len(world.osm_footprints)} of {n_b} buildings, footprints perturbed",
        "vegetation": f"synthetic OSM layer: tree groups (connected crowns grown by one cell), each kept with "
                      f"probability {site.osm.vegetation_completeness:g}",
        "dsm": f"synthetic surface model: the true DSM averaged over {DSM_CELL_M:g} m cells, N(0, {DSM_NOISE_M:g} m) "
               f"per cell, resampled bilinearly onto the grid",
    }
    if site.fine_detail.enabled:
        fd = site.fine_detail
        provenance["satellite"] += (f"; made from the fine ground (sim.detail) averaged over {fd.map_supersample}x"
                                    f"{fd.map_supersample} samples per pixel, PSF sigma {fd.map_psf_sigma_px:g} px, "
                                    f"noise {fd.map_noise_sigma:g}")
    path = write_site(
        out, name=site.name, frame=frame, grid=grid, satellite=map_rgb, dem=world.dem, buildings=osm_mask,
        provenance=provenance, footprints=world.osm_footprints, vegetation=veg_mask, dsm=dsm,
        satellite_view=(site.map_view.off_nadir_deg, site.map_view.azimuth_deg) if site.map_view.off_nadir_deg > 0 else None,
        extra_metadata={"simulated": {"truth": "truth/", "n_buildings": n_b, "n_osm": len(world.osm_footprints),
                                      "osm_completeness": len(world.osm_footprints) / max(n_b, 1),
                                      "vegetation_completeness": site.osm.vegetation_completeness,
                                      "fine_detail": site.fine_detail.enabled}},
    )  # fmt: skip
    hb = world.building_height[world.building_id >= 0]
    info = {
        "n_buildings": n_b, "n_osm_footprints": len(world.osm_footprints),
        "osm_completeness_config": site.osm.completeness,
        "building_height_m": {"min": float(hb.min()) if hb.size else 0.0, "median": float(np.median(hb)) if hb.size else 0.0,
                              "max": float(hb.max()) if hb.size else 0.0},
        "building_cover": float((world.building_id >= 0).mean()), "tree_cover": float((world.tree_height > 0).mean()),
        "frame_appearance": _plain_cfg(site.frame_appearance),
        "files": {"dsm": "dsm.tif", "building_height": "building_height.tif", "frame_appearance": "frame_appearance.tif",
                  "building_id": "building_id.png (uint16, building index + 1, 0 = none)", "buildings": "buildings.geojson"},
    }  # fmt: skip
    _write_truth(path, world, frame, grid, frame_rgb, info)
    return path, frame_rgb


def detail_seed(seed: int, site: SiteConfig) -> int:
    """Seed of a site's fine ground detail (the same ground for the map and every flight)."""
    return int(stream_seed(seed, "detail", site.name, site.seed_offset).generate_state(1)[0])


def metadata_headings(path: FlightPath, indices: np.ndarray, fcfg: FlightConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(recorded heading deg in [0, 360), flipped bool) per frame: the true body heading (clockwise
    from north) + N(0, sigma), turned by 180 deg on round(heading_flip_fraction x n) frames."""
    rng = np.random.default_rng(stream_seed(seed, "heading", fcfg.name, fcfg.seed_offset))
    fwd = path.T_world_body[indices][:, :3, 0]
    true = np.degrees(np.pi / 2 - np.arctan2(fwd[:, 1], fwd[:, 0]))
    noisy = true + fcfg.metadata_heading_sigma_deg * rng.standard_normal(len(indices))
    flipped = np.zeros(len(indices), dtype=bool)
    k = int(round(fcfg.heading_flip_fraction * len(indices)))
    if k:
        flipped[rng.choice(len(indices), size=k, replace=False)] = True
    return np.mod(noisy + 180.0 * flipped, 360.0), flipped


def _real_texture(path: str, bands, world: World, frame) -> np.ndarray:
    img = _reproject_to_world(path, world, frame, list(bands))
    img = np.moveaxis(img, 0, 2)
    return np.clip(np.nan_to_num(img), 0, 255).astype(np.uint8)


def _plain_cfg(obj):
    from aeromap_fg.config import to_dict

    d = to_dict(obj)

    def fix(v):
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [fix(x) for x in v]
        return v

    return fix(d)


# ------------------------------------------------------------------------------ flights
def plan_flight(world: World, camera: Camera, fcfg: FlightConfig, seed: int, pose_rate_hz: float) -> FlightPath:
    """Ground truth of one flight; InputError if it leaves the site."""
    margin = fcfg.margin_m if fcfg.margin_m is not None else footprint_radius(camera, fcfg.altitude_agl_m[1], fcfg.off_nadir_deg) + 25.0
    e0, e1 = world.e_min + margin, world.e_min + world.width * world.gsd - margin
    n0, n1 = world.n_max - world.height * world.gsd + margin, world.n_max - margin
    if fcfg.pattern != "waypoints" and (e1 - e0 < 50 or n1 - n0 < 50):
        raise ConfigError(
            f"flight {fcfg.name}: site {fcfg.site} ({world.width * world.gsd:.0f} x {world.height * world.gsd:.0f} m) is too "
            f"small for images at {fcfg.altitude_agl_m[1]:.0f} m AGL (needs a {margin:.0f} m margin); enlarge size_m"
        )
    rng = np.random.default_rng(stream_seed(seed, "flight", fcfg.name, fcfg.seed_offset))
    path = fly(
        fcfg, (e0, n0, e1, n1), lambda e, n: _grid_lookup(world, world.dem, e, n), _surface_max_lookup(world), rng, pose_rate_hz
    )
    path.t = path.t + fcfg.start_time_s
    return path


def stream_indices(n: int, pose_rate: float, rate: float) -> np.ndarray:
    """Indices of the poses (at ``pose_rate``) that a stream at ``rate`` Hz renders."""
    if rate <= 0:
        return np.zeros(0, dtype=int)
    step = max(1, int(round(pose_rate / rate)))
    return np.arange(0, n, step)


def render_flight(
    out: Path, world: World, frame_rgb: np.ndarray, site_dir: Path, site: SiteConfig, camera: Camera, fcfg: FlightConfig,
    path: FlightPath, seed: int, pose_rate_hz: float, progress: bool = True,
) -> dict:
    """Write one flight directory; returns its statistics."""
    import time

    from tqdm import tqdm

    from aeromap_fg import __version__

    idx_frames = stream_indices(len(path.t), pose_rate_hz, fcfg.frame_rate_hz)
    idx_vo = stream_indices(len(path.t), pose_rate_hz, fcfg.vo_rate_hz)
    check_inside_site(world, camera, path, np.unique(np.concatenate([idx_frames, idx_vo])), fcfg.name)
    app = site.frame_appearance
    renderer = FrameRenderer(
        camera, world.dsm, frame_rgb, (world.gsd, world.e_min, world.n_max), dem=world.dem, building_id=world.building_id,
        roof_colour=_roof_colours(world),
        sun_azimuth_deg=app.sun_azimuth_deg, sun_elevation_deg=app.sun_elevation_deg,
        blur_sigma_px=max(0.4, app.blur_sigma_px + 0.5), noise_sigma=fcfg.sensor_noise,
        detail=_frame_detail(world, site, seed, frame_rgb),
    )  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(stream_seed(seed, "render", fcfg.name))
    render_ms = []
    headings = metadata_headings(path, idx_frames, fcfg, seed) if fcfg.metadata_heading else None
    for stream, indices, with_depth in (("frames", idx_frames, fcfg.write_depth), ("vo", idx_vo, False)):
        if not len(indices):
            continue
        rec_heading = dict(zip(indices.tolist(), headings[0].tolist())) if headings is not None and stream == "frames" else {}
        folder = out / stream
        folder.mkdir(exist_ok=True)
        rows = []
        bar = tqdm(indices, desc=f"{fcfg.name}/{stream}", unit="frame", disable=not progress, leave=False)
        for i in bar:
            T_wc = path.T_world_body[i] @ camera.T_body_camera(path.gimbal_rpy_deg[i])
            t0 = time.perf_counter()
            fr = renderer.render(T_wc, rng)
            render_ms.append(1000 * (time.perf_counter() - t0))
            name = f"{int(i):06d}.jpg"
            cv2.imwrite(str(folder / name), cv2.cvtColor(fr.rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(fcfg.jpeg_quality)])
            depth_name = None
            if with_depth:
                depth_name = f"{int(i):06d}_depth.png"
                d = np.nan_to_num(fr.depth_m / DEPTH_UNIT_M, nan=0.0)
                cv2.imwrite(str(folder / depth_name), np.clip(np.rint(d), 0, 65535).astype(np.uint16))
            rows.append((float(path.t[i]), name, path.gimbal_rpy_deg[i], depth_name, rec_heading.get(int(i))))
        write_frames_csv(folder / "frames.csv", rows)

    write_tum(out / "gt.tum", path.t, path.T_world_body, header="T_world_body in the site ENU frame (aeromap_fg.sim ground truth)")
    # GNSS: antenna at the body origin, white noise; WGS84 ellipsoidal heights
    frame = site_frame(site, world)
    g_idx = stream_indices(len(path.t), pose_rate_hz, fcfg.gnss.rate_hz)
    if len(g_idx):
        p = path.T_world_body[g_idx, :3, 3]
        noise = rng.standard_normal((len(g_idx), 3)) * [fcfg.gnss.sigma_horizontal_m, fcfg.gnss.sigma_horizontal_m, fcfg.gnss.sigma_vertical_m]
        lat, lon, h = frame.enu_to_wgs84(p[:, 0] + noise[:, 0], p[:, 1] + noise[:, 1], p[:, 2] + noise[:, 2])
        write_gnss_csv(out / "gnss.csv", path.t[g_idx], lat, lon, h)
    (out / "camera.yaml").write_text(yaml.safe_dump(camera.to_dict(), sort_keys=False))
    import os

    stats = {
        "length_m": round(float(path.length_m), 1),
        "duration_s": round(float(path.t[-1] - path.t[0]), 2),
        "n_frames": int(len(idx_frames)),
        "n_vo_frames": int(len(idx_vo)),
        "altitude_agl_m": list(fcfg.altitude_agl_m),
        "render_ms_mean": round(float(np.mean(render_ms)), 1) if render_ms else None,
    }
    meta = {
        "name": fcfg.name,
        "site": os.path.relpath(site_dir, out),
        "pose_rate_hz": pose_rate_hz,
        "frame_rate_hz": fcfg.frame_rate_hz,
        "vo_rate_hz": fcfg.vo_rate_hz,
        "depth": {"format": "png uint16", "unit_m": DEPTH_UNIT_M, "kind": "camera z-depth", "invalid": 0} if fcfg.write_depth else None,
        "provenance": {"generator": f"aeromap_fg.sim {__version__}", "seed": int(seed), "config": _plain_cfg(fcfg),
                       "gnss": _plain_cfg(fcfg.gnss)},
        "stats": stats,
    }  # fmt: skip
    if headings is not None:
        meta["metadata_heading"] = {
            "column": "frames/frames.csv heading_deg", "sigma_deg": fcfg.metadata_heading_sigma_deg,
            "flip_fraction": fcfg.heading_flip_fraction, "n_flipped": int(headings[1].sum()),
            "flipped_files": [f"{int(i):06d}.jpg" for i in idx_frames[headings[1]]],
        }  # fmt: skip
    (out / "flight.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return stats


def _frame_detail(world: World, site: SiteConfig, seed: int, frame_rgb: np.ndarray):
    if not site.fine_detail.enabled:
        return None
    from aeromap_fg.sim.detail import GroundDetail

    return GroundDetail(world, site.fine_detail, detail_seed(seed, site), frame_rgb)


# ------------------------------------------------------------------------------ driver
def simulate(config: SimConfig | dict | str | Path, out_dir: str | Path, seed: int | None = None, progress: bool = True) -> SimulationResult:
    """Simulate every site and flight of ``config`` (a SimConfig, a dict, a preset name or YAML path).

    ``seed`` overrides the config's seed. Returns where the site and flight directories went.
    """
    if isinstance(config, dict):
        config = sim_config_from_dict(config)
    elif not isinstance(config, SimConfig):
        config = load_sim_config(config)
    seed = int(config.seed if seed is None else seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    camera = make_camera(config.camera)
    result = SimulationResult(out_dir=out)
    from tqdm import tqdm

    import time

    timing: dict[str, float] = {}
    for site in tqdm(config.sites, desc="sites", unit="site", disable=not progress):
        flights = [f for f in config.flights if f.site == site.name]
        t0 = time.perf_counter()
        world = build_world(site, seed)
        timing[f"{site.name}/world"] = time.perf_counter() - t0
        # plan first: a flight leaving its site fails before anything is written
        paths = {f.name: plan_flight(world, camera, f, seed, config.pose_rate_hz) for f in flights}
        for f in flights:
            idx = np.unique(np.concatenate([
                stream_indices(len(paths[f.name].t), config.pose_rate_hz, f.frame_rate_hz),
                stream_indices(len(paths[f.name].t), config.pose_rate_hz, f.vo_rate_hz)]))  # fmt: skip
            check_inside_site(world, camera, paths[f.name], idx, f.name)
        t0 = time.perf_counter()
        site_dir, frame_rgb = write_world_site(out / "sites" / site.name, world, site, seed)
        timing[f"{site.name}/appearances+write"] = time.perf_counter() - t0
        result.sites[site.name] = site_dir
        for f in flights:
            fdir = out / "flights" / f.name
            t0 = time.perf_counter()
            result.stats[f.name] = render_flight(fdir, world, frame_rgb, site_dir, site, camera, f, paths[f.name], seed,
                                                 config.pose_rate_hz, progress)  # fmt: skip
            timing[f"{f.name}/frames"] = time.perf_counter() - t0
            result.flights[f.name] = fdir
        log.info("site %s: %s", site.name, ", ".join(f"{k.split('/')[-1]} {v:.1f} s" for k, v in timing.items()
                                                        if k.startswith(site.name + "/")))  # fmt: skip
        del world, frame_rgb
    (out / "simulation.yaml").write_text(yaml.safe_dump({
        "name": config.name, "seed": seed,
        "sites": {k: str(v.relative_to(out)) for k, v in result.sites.items()},
        "flights": {k: str(v.relative_to(out)) for k, v in result.flights.items()},
        "stats": result.stats, "timing_s": {k: round(v, 2) for k, v in timing.items()},
        "config": _plain_cfg(config)}, sort_keys=False))  # fmt: skip
    return result
