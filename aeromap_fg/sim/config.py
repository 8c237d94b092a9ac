"""Typed configuration of the simulator (``configs/sim/*.yaml`` maps onto these dataclasses)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aeromap_fg.config import from_dict, load_yaml, merge, resolve_preset
from aeromap_fg.errors import ConfigError


@dataclass
class TerrainConfig:
    """Bare-earth DEM: ellipsoidal base height plus fractal relief of ``relief_m`` peak to peak."""

    base_height_m: float = 320.0
    relief_m: float = 30.0
    wavelength_m: float = 900.0
    dem_geotiff: str | None = None  # real DEM (any CRS), resampled onto the site grid and shifted to base_height_m
    dem_is_ellipsoidal: bool = False  # else the real DEM's mean is moved to base_height_m


@dataclass
class LayoutConfig:
    """Roads, blocks, land use and buildings. ``urban_fraction`` ~ share of dense blocks."""

    urban_fraction: float = 0.35
    suburban_fraction: float = 0.35
    water_fraction: float = 0.04
    forest_fraction: float = 0.3  # share of the rural blocks that are forest
    block_size_m: tuple[float, float] = (70.0, 150.0)
    road_width_m: tuple[float, float] = (7.0, 14.0)
    urban_height_m: tuple[float, float, float] = (6.0, 16.0, 60.0)  # min, median, max (log-normal)
    suburban_height_m: tuple[float, float] = (3.5, 10.0)
    building_coverage: float = 0.55  # share of an urban parcel covered by its building
    tree_density: float = 1.0  # multiplier of tree counts (gardens, streets, parks, forests)
    tree_height_m: tuple[float, float] = (5.0, 22.0)
    # roof furniture on flat roofs (HVAC units, skylights, vents, stair houses), items per
    # 100 m^2 of roof: the texture real matchers find on roofs (texture only, not in the DSM)
    roof_detail_per_100m2: float = 2.0
    # share of the rural field blocks that are bare sand (beaches, dunes: low texture); 0 draws nothing
    sand_fraction: float = 0.0


@dataclass
class OsmConfig:
    """The incomplete OSM building layer derived from the true buildings."""

    completeness: float = 0.85  # fraction of buildings present in OSM
    offset_sigma_m: float = 1.0  # per-building footprint shift (std dev per axis)
    rotation_sigma_deg: float = 1.0
    buffer_sigma_m: float = 0.3  # footprint grown/shrunk by a random amount
    # share of the tree groups (a forest, a row, a lone tree: connected crowns) in the site's
    # vegetation layer (vegetation.tif); drawn from its own random stream
    vegetation_completeness: float = 1.0


@dataclass
class AppearanceConfig:
    """One appearance of the site: season palette, sun, colour and sensor effects."""

    season: str = "summer"  # summer | autumn | spring | winter
    sun_azimuth_deg: float = 150.0  # clockwise from north
    sun_elevation_deg: float = 55.0
    brightness: float = 1.0
    saturation: float = 1.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    blur_sigma_px: float = 0.0
    # sensor tone curve out = in ** (1 / gamma) and atmospheric haze (blend toward a bluish grey):
    # a satellite's colour differs from a UAV camera's; 1.0 / 0.0 leave the image as it was
    gamma: float = 1.0
    haze: float = 0.0
    texture_geotiff: str | None = None  # real image (e.g. NAIP) resampled onto the grid instead of the synthetic ground
    texture_bands: tuple[int, int, int] = (1, 2, 3)


@dataclass
class FineDetailConfig:
    """Ground detail finer than the site grid (sim.detail): what a UAV at 30-60 m sees and a map does not.

    Procedural and deterministic from the seed, evaluated at the ray hit points (no raster):
    paving joints, asphalt grain and cracks, grass and leaves, sand ripples, roof gravel,
    vents and tiles, vehicles. With ``enabled`` the map is made from the same fine ground:
    each map pixel averages ``map_supersample`` x ``map_supersample`` samples, then the
    satellite's blur (Gaussian PSF) and noise. Off (the default), nothing changes.
    """

    enabled: bool = False
    strength: float = 1.0  # multiplier of every pattern's contrast
    vehicles_per_100m2: float = 0.4  # expected vehicles per 100 m^2 of road and paved ground
    map_vehicle_keep: float = 0.5  # share of the vehicles also there when the map was taken
    map_supersample: int = 4
    map_psf_sigma_px: float = 0.6  # satellite optics + detector + resampling, in map pixels
    map_noise_sigma: float = 1.0  # 8-bit units


@dataclass
class MapViewConfig:
    """How the map's orthophoto was taken: off-nadir angle and sensor azimuth (see sim.orthophoto).

    Real satellite orthophotos are rectified on the bare earth from an off-nadir view, so
    buildings lean away from the sensor by height x tan(off_nadir_deg); 0 = a true orthophoto.
    """

    off_nadir_deg: float = 0.0
    azimuth_deg: float = 0.0  # from the ground toward the sensor, clockwise from north


@dataclass
class SiteConfig:
    """One procedural site: location, size, grid and world content."""

    name: str = "site"
    origin_lat: float = 47.3769
    origin_lon: float = 8.5417
    size_m: tuple[float, float] = (1500.0, 1500.0)  # east-west, north-south extent
    gsd_m: float = 0.5
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    layout: LayoutConfig = field(default_factory=LayoutConfig)
    osm: OsmConfig = field(default_factory=OsmConfig)
    map_appearance: AppearanceConfig = field(default_factory=AppearanceConfig)
    map_view: MapViewConfig = field(default_factory=MapViewConfig)
    fine_detail: FineDetailConfig = field(default_factory=FineDetailConfig)
    frame_appearance: AppearanceConfig = field(
        default_factory=lambda: AppearanceConfig(
            season="autumn", sun_azimuth_deg=235.0, sun_elevation_deg=32.0, brightness=0.92, saturation=0.85,
            white_balance=(1.05, 1.0, 0.92),
        )
    )
    seed_offset: int = 0


@dataclass
class CameraConfig:
    """Pinhole camera (+ optional radial/tangential distortion) and its mount on the gimbal."""

    width: int = 640
    height: int = 480
    hfov_deg: float = 70.0  # sets fx = fy from the width
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)  # k1 k2 p1 p2 k3 (OpenCV)
    gimbal_offset_m: tuple[float, float, float] = (0.05, 0.0, -0.08)  # T_body_gimbal translation (FLU)


@dataclass
class GnssConfig:
    rate_hz: float = 5.0
    sigma_horizontal_m: float = 1.0
    sigma_vertical_m: float = 2.0


@dataclass
class FlightConfig:
    """One flight over a site. ``pattern``: spline | loop | lawnmower | waypoints."""

    name: str = "flight"
    site: str = "site"
    pattern: str = "spline"
    length_m: float = 2000.0
    waypoints: list[list[float]] | None = None  # [E, N] in site metres (pattern "waypoints")
    heading_deg: float | None = None  # main direction (lawnmower lines, loop axis); None = random
    altitude_agl_m: tuple[float, float] = (100.0, 160.0)  # min, max above the bare earth
    speed_mps: tuple[float, float] = (8.0, 12.0)
    frame_rate_hz: float = 1.0  # map-update frames (frames/)
    vo_rate_hz: float = 0.0  # denser stream for odometry (vo/); 0 = none
    off_nadir_deg: float = 0.0  # constant forward tilt of the camera (<= 30)
    gimbal_jitter_deg: float = 0.5  # small random pitch/roll/yaw errors of the gimbal
    write_depth: bool = True
    jpeg_quality: int = 90
    sensor_noise: float = 2.0  # std dev of additive noise in 8-bit units
    margin_m: float | None = None  # keep-out band along the site edge; None = from the footprint size
    start_time_s: float = 0.0
    gnss: GnssConfig = field(default_factory=GnssConfig)
    seed_offset: int = 0
    # the flight's recorded heading (frames.csv column heading_deg, body yaw clockwise from
    # north as a drone's metadata gives it): truth + N(0, sigma), turned by 180 deg on a share
    # of the frames (heading_flip_fraction; which frames: flight.yaml metadata_heading)
    metadata_heading: bool = False
    metadata_heading_sigma_deg: float = 2.0
    heading_flip_fraction: float = 0.0


@dataclass
class SimConfig:
    """A whole simulation: sites, the camera and the flights over them."""

    name: str = "sim"
    seed: int = 0
    pose_rate_hz: float = 30.0
    camera: CameraConfig = field(default_factory=CameraConfig)
    sites: list[SiteConfig] = field(default_factory=list)
    flights: list[FlightConfig] = field(default_factory=list)
    flight_defaults: dict[str, Any] = field(default_factory=dict)
    site_defaults: dict[str, Any] = field(default_factory=dict)


def _tuples(cls, obj):
    """YAML gives lists where the dataclasses want tuples; convert known tuple fields."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        value = getattr(obj, f.name)
        hint = hints[f.name]
        if dataclasses.is_dataclass(value):
            _tuples(type(value), value)
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            setattr(obj, f.name, tuple(value))
    return obj


def sim_config_from_dict(data: dict[str, Any], where: str = "sim config") -> SimConfig:
    """Build a :class:`SimConfig`; site and flight entries inherit ``site_defaults``/``flight_defaults``."""
    data = dict(data)
    site_defaults = data.get("site_defaults") or {}
    flight_defaults = data.get("flight_defaults") or {}
    sites = [
        _tuples(SiteConfig, from_dict(SiteConfig, merge(site_defaults, s), f"{where}.sites[{i}]"))
        for i, s in enumerate(data.pop("sites", []) or [])
    ]
    flights = [
        _tuples(FlightConfig, from_dict(FlightConfig, merge(flight_defaults, f), f"{where}.flights[{i}]"))
        for i, f in enumerate(data.pop("flights", []) or [])
    ]
    cfg = from_dict(SimConfig, data, where)
    _tuples(SimConfig, cfg)
    if isinstance(cfg.camera, dict):
        cfg.camera = from_dict(CameraConfig, cfg.camera, f"{where}.camera")
    cfg.sites, cfg.flights = sites, flights
    validate(cfg)
    return cfg


def load_sim_config(name_or_path: str | Path) -> SimConfig:
    """A preset name (``tiny``, ``default``, ``terra3d``) or a YAML path."""
    path = resolve_preset(name_or_path, "sim")
    return sim_config_from_dict(load_yaml(path), str(path))


def validate(cfg: SimConfig) -> None:
    """Reject configurations that cannot give a meaningful simulation."""
    if not cfg.sites:
        raise ConfigError("sim config: no sites")
    names = [s.name for s in cfg.sites]
    if len(set(names)) != len(names):
        raise ConfigError(f"sim config: duplicate site names {names}")
    fnames = [f.name for f in cfg.flights]
    if len(set(fnames)) != len(fnames):
        raise ConfigError(f"sim config: duplicate flight names {fnames}")
    for s in cfg.sites:
        if s.gsd_m <= 0 or min(s.size_m) <= 10 * s.gsd_m:
            raise ConfigError(f"site {s.name}: size_m {s.size_m} and gsd_m {s.gsd_m} give no usable grid")
        if not 0.0 <= s.osm.completeness <= 1.0:
            raise ConfigError(f"site {s.name}: osm.completeness must be in [0, 1]")
        if not 0.0 <= s.map_view.off_nadir_deg < 45.0:
            raise ConfigError(f"site {s.name}: map_view.off_nadir_deg must be in [0, 45)")
        if not 0.0 <= s.osm.vegetation_completeness <= 1.0:
            raise ConfigError(f"site {s.name}: osm.vegetation_completeness must be in [0, 1]")
        for which, app in (("map_appearance", s.map_appearance), ("frame_appearance", s.frame_appearance)):
            if not (app.gamma > 0 and 0.0 <= app.haze < 1.0):
                raise ConfigError(f"site {s.name}: {which}.gamma must be > 0 and haze in [0, 1)")
        fd = s.fine_detail
        if fd.map_supersample < 1 or fd.map_psf_sigma_px < 0 or fd.map_noise_sigma < 0 or fd.strength < 0:
            raise ConfigError(f"site {s.name}: fine_detail needs map_supersample >= 1 and non-negative strength, psf, noise")
        if not (0.0 <= fd.map_vehicle_keep <= 1.0 and 0.0 <= fd.vehicles_per_100m2 <= 1.5):
            raise ConfigError(f"site {s.name}: fine_detail.map_vehicle_keep must be in [0, 1], vehicles_per_100m2 in [0, 1.5]")
        lay = s.layout
        if not 0.0 <= lay.sand_fraction <= 1.0:
            raise ConfigError(f"site {s.name}: layout.sand_fraction must be in [0, 1]")
        if not (0 < lay.urban_height_m[0] <= lay.urban_height_m[1] <= lay.urban_height_m[2]):
            raise ConfigError(f"site {s.name}: urban_height_m must be min <= median <= max, positive")
    for f in cfg.flights:
        if f.site not in names:
            raise ConfigError(f"flight {f.name}: unknown site {f.site!r} (sites: {names})")
        if f.pattern not in ("spline", "loop", "lawnmower", "waypoints"):
            raise ConfigError(f"flight {f.name}: pattern must be spline, loop, lawnmower or waypoints")
        if f.pattern == "waypoints" and (not f.waypoints or len(f.waypoints) < 2):
            raise ConfigError(f"flight {f.name}: pattern 'waypoints' needs at least 2 waypoints")
        if not 0 <= f.off_nadir_deg <= 30:
            raise ConfigError(f"flight {f.name}: off_nadir_deg must be in [0, 30]")
        if not (0 < f.speed_mps[0] <= f.speed_mps[1]):
            raise ConfigError(f"flight {f.name}: speed_mps must be 0 < min <= max")
        if not (0 < f.altitude_agl_m[0] <= f.altitude_agl_m[1]):
            raise ConfigError(f"flight {f.name}: altitude_agl_m must be 0 < min <= max")
        if f.frame_rate_hz <= 0 or f.frame_rate_hz > cfg.pose_rate_hz:
            raise ConfigError(f"flight {f.name}: frame_rate_hz must be in (0, pose_rate_hz]")
        if not 0.0 <= f.heading_flip_fraction <= 1.0 or f.metadata_heading_sigma_deg < 0:
            raise ConfigError(f"flight {f.name}: heading_flip_fraction must be in [0, 1], metadata_heading_sigma_deg >= 0")
        if f.heading_flip_fraction > 0 and not f.metadata_heading:
            raise ConfigError(f"flight {f.name}: heading_flip_fraction needs metadata_heading: true")
        if f.vo_rate_hz < 0 or f.vo_rate_hz > cfg.pose_rate_hz:
            raise ConfigError(f"flight {f.name}: vo_rate_hz must be in [0, pose_rate_hz]")
    cam = cfg.camera
    if cam.width < 16 or cam.height < 16 or not 10 < cam.hfov_deg < 150:
        raise ConfigError("camera: width/height >= 16 and 10 < hfov_deg < 150 required")
