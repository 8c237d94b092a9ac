"""The map features cached per site (frontend.map_features) and the matcher features API they use."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.errors import PluginError
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.frontend.map_features import MapFeatureCache, snap_gsd
from aeromap_fg.frontend.matchers import make_matcher
from aeromap_fg.frontend.matchers.base import Features, Matcher
from tests.frontend.test_localizer import make_frames


def test_a_tile_gsd_snaps_to_the_nearest_level():
    for gsd in (0.11, 0.13, 0.149, 0.1487, 0.19, 0.25, 0.5, 0.7):
        level = snap_gsd(gsd, 0.5, 4)
        k = 4 * np.log2(0.5 / level)
        assert abs(k - round(k)) < 1e-9 and 2 ** -0.125 - 1e-9 <= level / gsd <= 2 ** 0.125 + 1e-9
    assert snap_gsd(0.25, 0.5, 4) == pytest.approx(0.25)


def test_cached_features_are_those_a_tile_of_the_same_ground_finds(relief_world):
    site = relief_world[0]
    sift = make_matcher("sift")
    cache = MapFeatureCache(site, sift, chunk_px=256)  # smaller than the tile: it spans several
    gsd = cache.level(5.0)
    centre, px = (0.0, 0.0), 400
    cached = cache.features_in(centre, px * gsd, px, 0.0)
    direct = sift.features(site.tile(centre, px * gsd, px).image)
    assert cache.chunks_computed >= 4  # the tile spans several chunks
    inner = np.all((direct.points > 40) & (direct.points < px - 40), axis=1)  # away from the tile's own border
    d = np.linalg.norm(direct.points[inner][:, None] - cached.points[None], axis=2).min(axis=1)
    assert inner.sum() > 200 and np.mean(d < 1.0) > 0.8
    # turned by a quarter turn the tile holds the same ground: the same features, in its own pixels
    turned = cache.features_in(centre, px * gsd, px, np.pi / 2)
    assert abs(len(turned) - len(cached)) <= 0.05 * len(cached)
    n = cache.chunks_computed
    cache.features_in((100.0, -50.0), px * gsd, px, 0.3)
    assert cache.chunks_computed - n <= 4  # a nearby tile reuses most chunks
    assert len(cache.features_in(centre, px * gsd, px, 0.0, max_features=50)) == 50


def test_the_localizer_with_cached_map_features_finds_the_poses_a_tile_per_frame_does(relief_world, camera):
    frames = make_frames(relief_world, camera)
    out = {}
    for cached in (True, False):
        loc = Localizer(relief_world[0], camera, {"matcher": "sift", "map_feature_cache": "memory" if cached else "off"})
        assert (loc.map_features is not None) is cached
        out[cached] = [loc.localize(img, float(k), g, prior) for k, (T, g, prior, img) in enumerate(frames)]
    gsd = relief_world[0].grid.gsd_m
    for a, b, (T, *_rest) in zip(out[True], out[False], frames):
        assert a.status == b.status == "ok"
        # within about half a map pixel, both (the cache matches at a level up to 9 % off)
        assert np.linalg.norm(a.T_world_body[:3, 3] - T[:3, 3]) < 0.6 * gsd
        assert np.linalg.norm(b.T_world_body[:3, 3] - T[:3, 3]) < 0.6 * gsd
    # a normalisation depends on each tile: no cache then
    assert Localizer(relief_world[0], camera, {"matcher": "sift", "normalise": "clahe", "map_feature_cache": "memory"}).map_features is None
    assert Localizer(relief_world[0], camera, {"matcher": "sift"}).map_features is None  # off by default


def test_a_matcher_without_the_features_api_says_so():
    class Plain(Matcher):
        def match(self, uav_rgb, tile_rgb):
            raise NotImplementedError

    m = Plain()
    assert not m.supports_features
    with pytest.raises(PluginError):
        m.features(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(PluginError):
        m.match_features(Features.empty(4), Features.empty(4))


def test_chunks_on_disk_are_reused_by_a_later_cache_and_named_by_the_matcher_settings(relief_world, tmp_path):
    site = relief_world[0]
    args = ((0.0, 0.0), 2000.0, 400, 0.4)
    first = MapFeatureCache(site, make_matcher("sift"), chunk_px=256, cache_dir=tmp_path)
    a = first.features_in(*args)
    again = MapFeatureCache(site, make_matcher("sift"), chunk_px=256, cache_dir=tmp_path)
    b = again.features_in(*args)
    assert first.chunks_computed > 0 and again.chunks_computed == 0 and again.chunks_loaded == first.chunks_computed
    assert np.array_equal(a.points, b.points) and np.array_equal(a.descriptors, b.descriptors)
    other = MapFeatureCache(site, make_matcher("sift", contrast_threshold=0.005), chunk_px=256, cache_dir=tmp_path)
    other.features_in(*args)
    assert other.chunks_loaded == 0 and other.chunks_computed == first.chunks_computed  # other settings, other files


def test_the_presets_and_an_unquoted_yaml_off():
    from aeromap_fg.frontend.config import LocalizerConfig
    from aeromap_fg.stages.localize import frontend_config

    assert frontend_config("default").map_feature_cache == "off" and frontend_config("lowalt").map_feature_cache == "memory"
    assert LocalizerConfig.from_mapping({"map_feature_cache": False}).map_feature_cache == "off"  # YAML's off
    with pytest.raises(Exception):
        LocalizerConfig.from_mapping({"map_feature_cache": "sometimes"})


def test_sift_threads_are_set_for_the_detection_only():
    """``num_threads`` applies around SIFT's detection; the process keeps its own OpenCV setting."""
    import cv2

    from aeromap_fg.frontend.matchers import make_matcher

    before = cv2.getNumThreads()
    m = make_matcher("sift", num_threads=1)
    img = (np.random.default_rng(0).random((200, 200, 3)) * 255).astype(np.uint8)
    f = m.features(img)
    assert cv2.getNumThreads() == before
    assert len(f) == len(make_matcher("sift", num_threads=None).features(img)) > 0
