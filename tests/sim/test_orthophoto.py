"""The off-nadir orthophoto: buildings lean away from the sensor by height x tan(off-nadir)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromap_fg.errors import ConfigError
from aeromap_fg.sim.orthophoto import render_orthophoto
from aeromap_fg.sim.render import SurfaceShader

GSD, H_BOX = 0.5, 20.0
ROOF, GROUND = (250, 0, 0), (60, 60, 60)


def box_world(size: int = 200):
    """Flat ground at 100 m with one 20 m tall, 20 m wide box (rows, cols 80..119)."""
    dem = np.full((size, size), 100.0, np.float32)
    dsm = dem.copy()
    dsm[80:120, 80:120] += H_BOX
    tex = np.full((size, size, 3), GROUND, np.uint8)
    tex[80:120, 80:120] = ROOF
    bid = np.full((size, size), -1, np.int32)
    bid[80:120, 80:120] = 0
    shader = SurfaceShader(tex, (GSD, 0.0, size * GSD), dem, bid, np.array([0]), 180.0, 40.0)
    return dsm, dem, shader


def roof_pixels(img):
    """Pixels more roof than ground (the texture is sampled bilinearly at the roof edge)."""
    return (img[..., 0] > (ROOF[0] + GROUND[0]) / 2) & (img[..., 1] < (ROOF[1] + GROUND[1]) / 2)


@pytest.mark.parametrize("azimuth, axis, sign", [(90.0, 1, -1), (270.0, 1, +1), (0.0, 0, +1), (180.0, 0, -1)])
def test_roof_leans_away_from_the_sensor_by_height_times_tan(azimuth, axis, sign):
    dsm, dem, shader = box_world()
    img = render_orthophoto(dsm, dem, shader, 20.0, azimuth)
    rows, cols = np.nonzero(roof_pixels(img))
    shift_px = H_BOX * math.tan(math.radians(20.0)) / GSD  # 14.56 cells
    moved, still = (cols, rows) if axis == 1 else (rows, cols)
    # the roof keeps its size and moves by the lean (edges to the half-cell scan step)
    assert (still.min(), still.max()) == (80, 119)
    expect_lo, expect_hi = 80 + sign * shift_px, 120 + sign * shift_px
    assert abs(moved.min() - math.ceil(expect_lo - 0.5)) <= 1
    assert abs(moved.max() - (math.ceil(expect_hi - 0.5) - 1)) <= 1
    assert abs((moved.max() - moved.min() + 1) - 40) <= 1
    # the facade facing the sensor fills the gap between the leaned roof and the footprint
    facade = ~roof_pixels(img) & (img != GROUND).any(-1)
    line = facade[100] if axis == 1 else facade[:, 100]
    if sign < 0:
        gap = np.arange(math.ceil(expect_hi - 0.5), 120)
    else:
        gap = np.arange(80, math.ceil(expect_lo - 0.5))
    assert line[gap].all()


def test_ground_far_from_buildings_and_true_orthophoto_unchanged():
    dsm, dem, shader = box_world()
    img = render_orthophoto(dsm, dem, shader, 15.0, 45.0)
    assert (img[:40, :40] == GROUND).all() and (img[-40:, -40:] == GROUND).all()
    assert np.array_equal(render_orthophoto(dsm, dem, shader, 0.0, 45.0), shader.texture)


def test_off_nadir_out_of_range_is_a_config_error():
    dsm, dem, shader = box_world(40)
    with pytest.raises(ConfigError, match="off_nadir"):
        render_orthophoto(dsm, dem, shader, 50.0, 0.0)
    from aeromap_fg.sim.config import sim_config_from_dict

    with pytest.raises(ConfigError, match="map_view.off_nadir_deg"):
        sim_config_from_dict({"sites": [{"name": "s", "map_view": {"off_nadir_deg": 60}}]})


def test_simulated_map_leans_only_where_things_stand(tmp_path):
    """A site with map_view: ground pixels match the true orthophoto, tall roofs have moved."""
    from aeromap_fg.sim.config import load_sim_config
    from aeromap_fg.sim.simulate import build_world, write_world_site
    from aeromap_fg.site import load_site

    cfg = load_sim_config("tiny")
    site_cfg = cfg.sites[0]
    site_cfg.size_m = (300.0, 300.0)
    world = build_world(site_cfg, cfg.seed)
    true_path, _ = write_world_site(tmp_path / "true", world, site_cfg, cfg.seed)
    site_cfg.map_view.off_nadir_deg, site_cfg.map_view.azimuth_deg = 20.0, 90.0
    lean_path, _ = write_world_site(tmp_path / "lean", world, site_cfg, cfg.seed)
    true_map, lean_map = load_site(true_path).satellite, load_site(lean_path).satellite
    above = world.dsm - world.dem
    # near nothing tall (no object within 3x the lean of the tallest one): the same image
    from scipy.ndimage import maximum_filter

    reach = int(math.ceil(3 * above.max() * math.tan(math.radians(20.0)) / world.gsd))
    open_ground = maximum_filter(above, size=2 * reach + 1) < 0.1
    assert open_ground.mean() > 0.02
    assert np.array_equal(true_map[open_ground], lean_map[open_ground])
    # on roofs of tall buildings the image changed
    tall_roof = world.building_height > 8.0
    assert tall_roof.any()
    changed = np.abs(true_map.astype(int) - lean_map.astype(int)).sum(-1) > 30
    assert changed[tall_roof].mean() > 0.2
    assert "off nadir" in load_site(lean_path).metadata["provenance"]["satellite"]


def test_dem_nodata_keeps_the_top_down_texture_there():
    dsm, dem, shader = box_world()
    dem[:30, :30] = np.nan
    shader.dem = dem
    img = render_orthophoto(dsm, dem, shader, 20.0, 90.0)
    assert (img[:30, :30] == GROUND).all()
    assert roof_pixels(img).sum() == roof_pixels(render_orthophoto(*box_world(), 20.0, 90.0)).sum()
