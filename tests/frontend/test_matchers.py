"""Matchers: registry, RootSIFT on real NAIP imagery with a known warp, learned matchers, roma loading."""

from __future__ import annotations

import logging

import cv2
import numpy as np
import pytest

from aeromap_fg.errors import PluginError
from aeromap_fg.frontend.matchers import Matcher, Matches, available_matchers, make_matcher
from aeromap_fg.frontend.matchers import auto as auto_module
from aeromap_fg.frontend.matchers.roma import find_roma_weights
from tests.frontend.helpers import learned_or_skip


def warped_pair(image: np.ndarray, angle_deg: float = 35.0, scale: float = 1.1, size: int = 240):
    """(view, tile, M): a rotated/scaled view of the tile's centre crop; view = M @ tile."""
    h, w = image.shape[:2]
    tile = np.ascontiguousarray(image[(h - size) // 2:(h + size) // 2, (w - size) // 2:(w + size) // 2])
    M = cv2.getRotationMatrix2D(((size - 1) / 2, (size - 1) / 2), angle_deg, scale)
    view = cv2.warpAffine(tile, M, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return view, tile, M


def correct_fraction(matches: Matches, M: np.ndarray, tol_px: float = 3.0) -> float:
    Mi = cv2.invertAffineTransform(M)
    predicted = matches.kpts_uav @ Mi[:, :2].T + Mi[:, 2]
    return float(np.mean(np.linalg.norm(predicted - matches.kpts_tile, axis=1) < tol_px))


def test_registry_lists_builtins_and_rejects_unknown():
    names = available_matchers()
    for name in ("sift", "aliked-lightglue", "xfeat-lighterglue", "roma", "auto"):
        assert name in names
    with pytest.raises(PluginError, match="unknown matcher"):
        make_matcher("no-such-matcher")
    with pytest.raises(PluginError, match=r"matcher 'sift': unknown options \['no_such_option'\] \(allowed: "):
        make_matcher("sift", no_such_option=1)


def test_entry_point_matcher_is_loaded(monkeypatch):
    from aeromap_fg.plugins import MATCHERS

    class EP:
        name, value = "dummy", "tests.frontend.test_matchers:DummyMatcher"

        def load(self):
            return DummyMatcher

    monkeypatch.setattr(MATCHERS, "entry_points", lambda: {"dummy": EP()})
    assert "dummy" in available_matchers()
    m = make_matcher("dummy")
    assert isinstance(m, DummyMatcher) and len(m.match(np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8, 3), np.uint8))) == 0


class DummyMatcher(Matcher):
    name = "dummy"

    def match(self, uav_rgb, tile_rgb):
        return Matches.empty()


def test_sift_matches_a_rotated_scaled_view(naip_2015):
    view, tile, M = warped_pair(naip_2015, 35.0, 1.1)
    matches = make_matcher("sift").match(view, tile)
    assert matches.kpts_uav.shape == matches.kpts_tile.shape == (len(matches), 2)
    assert matches.confidence.shape == (len(matches),)
    assert np.all((matches.confidence >= 0) & (matches.confidence <= 1))
    assert len(matches) >= 40
    assert correct_fraction(matches, M) > 0.8


def test_sift_mutual_check_gives_one_to_one_matches(naip_2015):
    view, tile, _ = warped_pair(naip_2015, 10.0, 1.0)
    m = make_matcher("sift").match(view, tile)
    assert len(m) > 20
    assert len(np.unique(np.round(m.kpts_tile, 3), axis=0)) == len(m)
    assert len(np.unique(np.round(m.kpts_uav, 3), axis=0)) == len(m)


def test_sift_on_blank_images_returns_no_matches():
    blank = np.full((64, 64, 3), 127, np.uint8)
    assert len(make_matcher("sift").match(blank, blank)) == 0


def test_auto_falls_back_to_sift_with_a_warning(monkeypatch, caplog):
    monkeypatch.setattr(auto_module, "learned_available", lambda: False)
    with caplog.at_level(logging.WARNING):
        m = make_matcher("auto")
    assert m.name == "sift"
    assert sum("using sift" in r.message for r in caplog.records) == 1


def test_roma_without_weights_is_a_clear_plugin_error(monkeypatch, tmp_path):
    monkeypatch.delenv("AEROMAP_ROMA_WEIGHTS", raising=False)
    with pytest.raises(PluginError, match="AEROMAP_ROMA_WEIGHTS"):
        make_matcher("roma")
    with pytest.raises(PluginError, match="checkpoint not found"):
        find_roma_weights(tmp_path)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "romav2.0.1.pt").write_bytes(b"")
    with pytest.raises(PluginError, match="DINOv3"):
        find_roma_weights(tmp_path)
    hub = tmp_path / "facebookresearch_dinov3_abc"
    hub.mkdir()
    (hub / "hubconf.py").write_text("")
    assert find_roma_weights(tmp_path) == tmp_path


def test_roma_matches_when_weights_are_available(naip_2015):
    import os

    if not os.environ.get("AEROMAP_ROMA_WEIGHTS"):
        pytest.skip("RoMa v2 weights cannot be downloaded here: set AEROMAP_ROMA_WEIGHTS to a local torch-hub copy to run")
    pytest.importorskip("romav2", reason="the [roma] extra is not installed")
    view, tile, M = warped_pair(naip_2015, 0.0, 1.0)
    matches = make_matcher("roma", setting="turbo", num_matches=500).match(view, tile)
    assert correct_fraction(matches, M, 4.0) > 0.6


@pytest.mark.learned
@pytest.mark.parametrize("name", ["aliked-lightglue", "xfeat-lighterglue"])
def test_learned_matchers_match_a_rotated_view(name, naip_2015):
    learned_or_skip()
    view, tile, M = warped_pair(naip_2015, 20.0, 1.0, size=224)
    matches = make_matcher(name, max_keypoints=512) if name == "aliked-lightglue" else make_matcher(name, top_k=512)
    m = matches.match(view, tile)
    assert len(m) >= 30
    assert correct_fraction(m, M) > 0.6
    assert np.all((m.confidence >= 0) & (m.confidence <= 1))


@pytest.mark.learned
def test_auto_prefers_aliked_when_learned_is_installed():
    learned_or_skip()
    assert make_matcher("auto", max_keypoints=256).name == "aliked-lightglue"


def test_a_matcher_may_still_assign_its_own_uav_cache():
    """Plug-ins written when each matcher kept its own ``uav_cache`` attribute keep working."""
    from aeromap_fg.frontend.matchers._cache import LastImageCache
    from aeromap_fg.frontend.matchers.sift import SiftMatcher

    class OldStyle(SiftMatcher):
        def __init__(self):
            super().__init__()
            self.uav_cache = LastImageCache()

    m = OldStyle()
    image = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    first = m.uav_features(image)
    assert m.uav_features(image) is first and m.uav_cache.hits == 1 and m.uav_cache.capacity == 1


def test_base_budgeted_uav_features_detect_once():
    """Without its own ``strongest_features``, the budgeted UAV features are the full ones cut,
    detected once for both (as at ``screen_gsd_factor`` 1, where both read the same image)."""
    from aeromap_fg.frontend.matchers.sift import SiftMatcher

    class Counting(SiftMatcher):
        calls = 0

        def features(self, rgb):
            Counting.calls += 1
            return super().features(rgb)

    m = Counting()
    image = np.random.default_rng(0).integers(0, 255, (96, 96, 3), dtype=np.uint8)
    cut, full = m.uav_features(image, 20), m.uav_features(image)
    assert Counting.calls == 1 and len(full) > 20 and len(cut) == 20
    assert np.array_equal(cut.points, full.strongest(20).points)
