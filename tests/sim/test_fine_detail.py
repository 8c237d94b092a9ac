"""Fine ground detail (sim.detail), the satellite map made from it, the lowalt preset, the recorded
heading and the simulated vegetation layer; and the older presets' output left as it was."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

from aeromap_fg.sim.config import FineDetailConfig, LayoutConfig, SiteConfig, TerrainConfig


def _grey_hf_energy(rgb: np.ndarray, sigma: float = 1.0, block: int = 16) -> float:
    """Texture energy: the median over 16 x 16 px blocks of the mean squared high-pass (grey image
    minus its Gaussian blur, 8-bit units). The median leaves out the few blocks on edges and walls."""
    g = rgb.astype(np.float32).mean(axis=2)
    h = (g - cv2.GaussianBlur(g, (0, 0), sigma)) ** 2
    H, W = (s // block * block for s in h.shape)
    return float(np.median(h[:H, :W].reshape(H // block, block, W // block, block).mean(axis=(1, 3))))


@pytest.fixture(scope="module")
def small_world():
    from aeromap_fg.sim.simulate import build_world

    site = SiteConfig(name="fine", size_m=(200.0, 200.0), gsd_m=0.5, terrain=TerrainConfig(relief_m=2.0),
                      layout=LayoutConfig(urban_fraction=0.4, suburban_fraction=0.4, water_fraction=0.0,
                                          block_size_m=(50.0, 80.0)),
                      fine_detail=FineDetailConfig(enabled=True, map_noise_sigma=0.0))  # fmt: skip
    return site, build_world(site, 5)


def _nadir_pose(world, agl_m: float) -> np.ndarray:
    """T_world_camera of a nadir camera at the site centre, image top to the north."""
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # x east, y south, z down
    T[:3, 3] = [0.0, 0.0, float(world.dem[world.height // 2, world.width // 2]) + agl_m]
    return T


def _render(world, texture, detail, camera, T):
    from aeromap_fg.sim.render import FrameRenderer

    r = FrameRenderer(camera, world.dsm, texture, (world.gsd, world.e_min, world.n_max), dem=world.dem,
                      building_id=world.building_id, noise_sigma=0.0, vignetting=0.0, detail=detail)  # fmt: skip
    return r.render(T).rgb


def test_frame_holds_detail_the_map_lacks(small_world):
    """At 40 m (6.6 cm/px) the frame has many times the high-frequency energy of the map seen
    from the same pose; without the fine detail the two are alike (the old world's gap)."""
    from aeromap_fg.sim.appearance import render_appearance
    from aeromap_fg.sim.config import CameraConfig
    from aeromap_fg.sim.detail import GroundDetail, composite_map
    from aeromap_fg.sim.simulate import make_camera

    site, world = small_world
    camera = make_camera(CameraConfig(width=480, height=360, hfov_deg=70.0))
    T = _nadir_pose(world, 40.0)
    base_map = render_appearance(world, site.map_appearance, np.random.default_rng(1))
    base_frame = render_appearance(world, site.frame_appearance, np.random.default_rng(2))
    map_rgb = composite_map(world, base_map, GroundDetail(world, site.fine_detail, 9, base_map), site.fine_detail, 3)
    frame = _render(world, base_frame, GroundDetail(world, site.fine_detail, 9, base_frame), camera, T)
    map_view = _render(world, map_rgb, None, camera, T)
    e_frame, e_map = _grey_hf_energy(frame), _grey_hf_energy(map_view)
    assert e_frame > 4.0 * e_map, (e_frame, e_map)  # measured 1.70 vs 0.17
    # control: the same pose without fine detail (frames resampled from the 0.5 m texture)
    plain = _render(world, base_frame, None, camera, T)
    plain_map = _render(world, base_map, None, camera, T)
    assert _grey_hf_energy(plain) < 1.5 * _grey_hf_energy(plain_map)  # 0.46 vs 0.80
    assert e_frame > 2.0 * _grey_hf_energy(plain)
    # the map of the fine ground keeps the coarse appearance: its low-pass is the plain map's
    lo = lambda a: cv2.GaussianBlur(a.astype(np.float32), (0, 0), 4.0)  # noqa: E731
    assert np.median(np.abs(lo(map_rgb) - lo(base_map))) < 12.0


def test_map_pixel_is_the_mean_of_the_fine_ground(small_world):
    """composite_map without PSF and noise equals a brute-force 8 x 8 average of the detail."""
    from dataclasses import replace

    from aeromap_fg.sim.appearance import render_appearance
    from aeromap_fg.sim.detail import GroundDetail, composite_map

    site, world = small_world
    base = render_appearance(world, site.map_appearance, np.random.default_rng(1))
    cfg = replace(site.fine_detail, map_psf_sigma_px=0.0, map_noise_sigma=0.0, map_supersample=4)
    detail = GroundDetail(world, cfg, 9, base)
    fast = composite_map(world, base, detail, cfg, 0).astype(np.float32)
    fine = composite_map(world, base, detail, replace(cfg, map_supersample=8), 0).astype(np.float32)
    assert np.mean(np.abs(fast - fine)) < 2.5  # 4 x 4 samples already give the mean
    # the detail is not zero-mean everywhere: joints darken paving, vehicles change roads
    assert np.mean(np.abs(fine - base)) > 1.0


def test_detail_is_deterministic_per_seed(small_world):
    from aeromap_fg.sim.detail import GroundDetail

    site, world = small_world
    rng = np.random.default_rng(0)
    e = rng.uniform(-100, 100, 20000)
    n = rng.uniform(-100, 100, 20000)
    rgb = np.full((e.size, 3), 0.5, np.float32)
    a = GroundDetail(world, site.fine_detail, 9).shade(rgb, e, n, 0.05)
    b = GroundDetail(world, site.fine_detail, 9).shade(rgb, e, n, 0.05)
    c = GroundDetail(world, site.fine_detail, 10).shade(rgb, e, n, 0.05)
    assert np.array_equal(a, b)
    assert np.mean(np.abs(a - c)) > 0.01
    # band limit: a coarse footprint averages the fine octaves away (less variance, same mean)
    coarse = GroundDetail(world, site.fine_detail, 9).shade(rgb, e, n, 1.0)
    grass = GroundDetail(world, site.fine_detail, 9).classes(e, n)[0] == 0
    assert coarse[grass].std() < 0.5 * a[grass].std()
    assert abs(coarse[grass].mean() - a[grass].mean()) < 0.02


# --------------------------------------------------------------------------- the lowalt preset
@pytest.fixture(scope="module")
def lowalt_sim(tmp_path_factory):
    """The lowalt preset with its flight cut to a few frames (the site as in the preset)."""
    from aeromap_fg.config import load_yaml, resolve_preset
    from aeromap_fg.sim import simulate

    data = load_yaml(resolve_preset("lowalt", "sim"))
    data["flights"][0].update(length_m=60.0, write_depth=False)
    out = tmp_path_factory.mktemp("lowalt")
    return data, simulate(data, out, progress=False)


def test_lowalt_map_and_frame_gsd(lowalt_sim):
    from aeromap_fg.flight import load_flight
    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.site import load_site

    data, res = lowalt_sim
    site = load_site(res.sites["lowalt_site"])
    assert site.grid.gsd_m == data["sites"][0]["gsd_m"] == 0.5
    assert site.metadata["simulated"]["fine_detail"] is True
    flight = load_flight(res.flights["lowalt_flight"])
    assert len(flight.frames) >= 8
    T, _ = interpolate_poses(flight.gt.timestamps, flight.gt.poses, np.array([f.t for f in flight.frames]))
    agl = T[:, 2, 3] - site.height(T[:, 0, 3], T[:, 1, 3])
    gsd = agl / flight.camera.fx
    assert np.all((agl > 28.0) & (agl < 62.0)), agl
    assert np.all((gsd > 0.03) & (gsd < 0.10)), gsd
    assert (flight.camera.width, flight.camera.height) == (1000, 562)
    assert 0.02 < site.vegetation.mean() < 0.5  # trees, in the site's vegetation layer


def test_lowalt_recorded_heading_is_a_half_turn_off_on_a_documented_share(lowalt_sim):
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.localizer import heading_of
    from aeromap_fg.lie import interpolate_poses

    data, res = lowalt_sim
    flight = load_flight(res.flights["lowalt_flight"])
    meta = flight.metadata["metadata_heading"]
    n = len(flight.frames)
    assert meta["n_flipped"] == round(data["flights"][0]["heading_flip_fraction"] * n) >= 1
    T, _ = interpolate_poses(flight.gt.timestamps, flight.gt.poses, np.array([f.t for f in flight.frames]))
    true = np.array([np.degrees(heading_of(t[:3, :3])) for t in T])
    rec = np.array([f.heading_deg for f in flight.frames])
    err = (rec - true + 180.0) % 360.0 - 180.0
    flipped = np.array([f.image_path.name in meta["flipped_files"] for f in flight.frames])
    assert flipped.sum() == meta["n_flipped"]
    assert np.all(np.abs(err[~flipped]) < 10.0)  # 2 deg sigma
    assert np.all(np.abs(err[flipped]) > 170.0)


def test_lowalt_is_deterministic_per_seed(lowalt_sim, tmp_path):
    """The detail and the map are functions of the seed: a second run gives the same map."""
    from aeromap_fg.sim.simulate import build_world, write_world_site
    from aeromap_fg.sim.config import sim_config_from_dict
    from aeromap_fg.site import load_site

    data, res = lowalt_sim
    cfg = sim_config_from_dict(data)
    site_cfg = cfg.sites[0]
    world = build_world(site_cfg, cfg.seed)
    # the low-texture ground the preset asks for: sand and water, besides grass
    from aeromap_fg.sim.world import BARE, WATER

    assert (world.landcover == BARE).mean() > 0.05 and (world.landcover == WATER).mean() > 0.02
    path, _ = write_world_site(tmp_path / "again", world, site_cfg, cfg.seed)
    assert np.array_equal(load_site(path).satellite, load_site(res.sites["lowalt_site"]).satellite)
    # same world, other detail seed: on a 120 m cut of the preset's site (whether the seed
    # reaches the map does not depend on the size; a full-size map costs ~13 s of CPU)
    from dataclasses import replace

    small_cfg = replace(site_cfg, size_m=(120.0, 120.0))
    small = build_world(small_cfg, cfg.seed)
    one, _ = write_world_site(tmp_path / "one", small, small_cfg, cfg.seed)
    other, _ = write_world_site(tmp_path / "other", small, small_cfg, cfg.seed + 1)
    assert not np.array_equal(load_site(other).satellite, load_site(one).satellite)


# --------------------------------------------------------------------------- vegetation of simulated sites
def test_simulated_vegetation_layer_covers_the_trees(tiny_sim):
    from aeromap_fg.sim.config import load_sim_config
    from aeromap_fg.sim.simulate import build_world
    from aeromap_fg.sim.world import vegetation_layer
    from aeromap_fg.site import load_site

    cfg = load_sim_config("tiny")
    world = build_world(cfg.sites[0], cfg.seed)
    site = load_site(tiny_sim.sites["tiny_site"])
    canopy = world.tree_height > 0
    assert site.has_vegetation and canopy.any()
    assert site.vegetation[canopy].all()  # completeness 1: every crown
    assert site.vegetation.sum() < 2.0 * canopy.sum() + 10  # grown by one cell, not more
    half = vegetation_layer(world, 0.5, np.random.default_rng(0))
    assert 0.2 < half[canopy].mean() < 0.8
    assert not vegetation_layer(world, 0.0, np.random.default_rng(0)).any()


# --------------------------------------------------------------------------- older presets unchanged
def test_tiny_preset_output_is_unchanged(tiny_sim):
    """Pixels of tiny's layers and first frame, as recorded before fine detail existed (commit
    b5a72e9, this machine): new behaviour is opt-in, so these must not move."""
    import rasterio

    golden = {"satellite.tif": "698f9dd8787a0541", "dem.tif": "6c836e46b5e2319e", "buildings.tif": "c7c6af2422002d1f"}
    site_dir = tiny_sim.sites["tiny_site"]
    for name, digest in golden.items():
        with rasterio.open(site_dir / name) as src:
            assert hashlib.sha256(src.read().tobytes()).hexdigest()[:16] == digest, name
    frames = sorted((tiny_sim.flights["tiny_flight"] / "frames").glob("0*.jpg"))
    first = cv2.imread(str(frames[0]), cv2.IMREAD_UNCHANGED)
    assert hashlib.sha256(first.tobytes()).hexdigest()[:16] == GOLDEN_TINY_FRAME


GOLDEN_TINY_FRAME = "35a71b3746a27cbf"


def test_older_presets_do_not_opt_in():
    from aeromap_fg.sim.config import load_sim_config

    for name in ("tiny", "default", "terra3d", "naip_nd"):
        cfg = load_sim_config(name)
        for s in cfg.sites:
            assert not s.fine_detail.enabled and s.layout.sand_fraction == 0.0 and s.osm.vegetation_completeness == 1.0
            assert all(a.gamma == 1.0 and a.haze == 0.0 for a in (s.map_appearance, s.frame_appearance))
        assert not any(f.metadata_heading or f.heading_flip_fraction for f in cfg.flights)


def test_lowalt_frames_hold_more_texture_than_their_map(lowalt_sim):
    """The preset's frames against the map rendered from the same poses (sim.gap)."""
    from aeromap_fg.sim.gap import flight_gap

    data, res = lowalt_sim
    rows = flight_gap(res.flights["lowalt_flight"], every=3)
    ratios = np.array([r["ratio"] for r in rows])
    assert np.median(ratios) > 5.0 and ratios.min() > 2.0, ratios
    assert all(0.03 < r["gsd_m"] < 0.10 for r in rows)


@pytest.mark.parametrize("site_patch, flight_patch, match", [
    ({"fine_detail": {"map_supersample": 0}}, {}, "map_supersample"),
    ({"fine_detail": {"map_vehicle_keep": 1.5}}, {}, "map_vehicle_keep"),
    ({"layout": {"sand_fraction": -0.1}}, {}, "sand_fraction"),
    ({"osm": {"vegetation_completeness": 2.0}}, {}, "vegetation_completeness"),
    ({"map_appearance": {"gamma": 0.0}}, {}, "gamma"),
    ({}, {"heading_flip_fraction": 0.3}, "needs metadata_heading"),
    ({}, {"metadata_heading": True, "heading_flip_fraction": 1.5}, "heading_flip_fraction"),
])  # fmt: skip
def test_new_keys_are_checked(site_patch, flight_patch, match):
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.sim.config import sim_config_from_dict

    data = {"sites": [{"name": "s", **site_patch}], "flights": [{"name": "f", "site": "s", **flight_patch}]}
    with pytest.raises(ConfigError, match=match):
        sim_config_from_dict(data)
