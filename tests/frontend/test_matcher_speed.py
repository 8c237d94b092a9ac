"""The fast paths of the matchers: sift's one-product ratio test, the UAV feature cache,
keypoint budgets, the XFeat ONNX detector against torch, the ``fast`` preset, the timing bench."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from aeromap_fg.errors import ConfigError, PluginError
from aeromap_fg.frontend.matchers import make_matcher
from aeromap_fg.frontend.matchers._cache import LastImageCache
from aeromap_fg.frontend.matchers.sift import mutual_ratio_matches
from tests.frontend.helpers import learned_or_skip
from tests.frontend.test_matchers import correct_fraction, warped_pair


def brute_force_mutual(d0: np.ndarray, d1: np.ndarray, ratio: float) -> set[tuple[int, int]]:
    """The reference: OpenCV's brute-force 2-NN both ways, mutual, ratio test both ways."""
    bf = cv2.BFMatcher(cv2.NORM_L2)

    def one_way(a, b):
        best, r = np.full(len(a), -1), np.ones(len(a))
        for i, pair in enumerate(bf.knnMatch(a, b, k=2)):
            best[i] = pair[0].trainIdx
            r[i] = pair[0].distance / max(pair[1].distance, 1e-9)
        return best, r

    fwd, rf = one_way(d0, d1)
    bwd, rb = one_way(d1, d0)
    return {(i, int(fwd[i])) for i in range(len(d0)) if bwd[fwd[i]] == i and rf[i] < ratio and rb[fwd[i]] < ratio}


def unit_rows(rng, n, dim=128):
    d = np.abs(rng.standard_normal((n, dim))).astype(np.float32)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_sift_ratio_test_from_one_product_equals_brute_force():
    rng = np.random.default_rng(0)
    d1 = unit_rows(rng, 400)
    # half the rows near a row of d1 (true matches), half unrelated
    near = d1[rng.choice(400, 150, replace=False)] + 0.02 * rng.standard_normal((150, 128)).astype(np.float32)
    d0 = np.vstack([near / np.linalg.norm(near, axis=1, keepdims=True), unit_rows(rng, 150)]).astype(np.float32)
    for ratio in (0.7, 0.85, 0.95):
        i0, i1, r = mutual_ratio_matches(d0, d1, ratio)
        expected = brute_force_mutual(d0, d1, ratio)
        assert set(zip(i0.tolist(), i1.tolist())) == expected
        assert len(expected) >= 100 and np.all(r < ratio)


def test_sift_keypoint_budget_is_a_hard_cap(naip_2015):
    view, tile, M = warped_pair(naip_2015, 30.0, 1.0)
    for budget in (50, 300):
        m = make_matcher("sift", max_keypoints=budget)
        f = m.features(tile)
        assert len(f.points) == len(f.descriptors) == budget  # the NAIP crop has far more than 300
        assert len(m.match(view, tile)) <= budget
    matches = make_matcher("sift", max_keypoints=1000).match(view, tile)
    assert len(matches) >= 40 and correct_fraction(matches, M) > 0.8
    with pytest.raises(PluginError):
        make_matcher("sift", ratio=0.0)


def test_uav_features_are_reused_only_for_the_same_image(naip_2015):
    cache, calls = LastImageCache(), []
    image = naip_2015[:64, :64].copy()
    compute = lambda im: calls.append(1) or float(im.sum())  # noqa: E731
    assert cache.get(image, compute) == cache.get(image.copy(), compute)
    assert len(calls) == 1 and cache.hits == 1
    image[3, 3, 0] ^= 1  # one bit changed: recomputed
    cache.get(image, compute)
    assert len(calls) == 2
    m = make_matcher("sift")
    view, tile, _ = warped_pair(naip_2015, 10.0, 1.0)
    first = m.match(view, tile)
    again = m.match(view, tile)
    assert m.uav_cache.hits == 1 and np.array_equal(first.kpts_uav, again.kpts_uav)


@pytest.mark.learned
def test_xfeat_onnx_detector_matches_torch(naip_2015, tmp_path, monkeypatch):
    learned_or_skip()
    monkeypatch.setenv("AEROMAP_FG_CACHE", str(tmp_path))
    from aeromap_fg.frontend.matchers.onnx_export import xfeat_detector_onnx

    torch_m = make_matcher("xfeat-lighterglue", top_k=512)
    onnx_m = make_matcher("xfeat-lighterglue", top_k=512, runtime="onnx")
    path = xfeat_detector_onnx()
    assert path.parent == tmp_path / "onnx" and path.is_file()  # built at first use, in the cache
    view, tile, M = warped_pair(naip_2015, 20.0, 1.0, size=224)
    import torch

    from aeromap_fg.frontend.matchers._torch import image_to_tensor

    x = torch.nn.functional.interpolate(image_to_tensor(torch, tile), (224, 224), mode="bilinear", align_corners=False)
    with torch.inference_mode():
        dense_t, dense_o = torch_m.dense(x), onnx_m.dense(x)
        for a, b in zip(dense_t[:3], dense_o[:3]):  # descriptors, heatmap, reliability
            assert a.shape == b.shape and float((a - b).abs().max()) < 1e-3
        # the non-maximum suppression in the graph keeps the pixels that torch keeps
        pt, po = dense_t[3][0].numpy(), dense_o[3][0].numpy()
        assert len(pt) > 512 and len(np.intersect1d(pt @ [1, 1 << 16], po @ [1, 1 << 16])) >= 0.995 * len(pt)
        ft, fo = torch_m.features(tile), onnx_m.features(tile)
    # the same keypoints (their order may differ where scores tie), the same descriptors
    key = lambda k: [tuple(p) for p in np.round(k, 3)]  # noqa: E731
    index = {p: i for i, p in enumerate(key(ft.points))}
    assert set(index) == set(key(fo.points)) and len(index) == 512
    order = [index[p] for p in key(fo.points)]
    assert float(np.abs(fo.descriptors - ft.descriptors[order]).max()) < 1e-4
    mt, mo = torch_m.match(view, tile), onnx_m.match(view, tile)
    # match is the composition of the features path the localizer takes
    again = onnx_m.match_features(onnx_m.uav_features(view), onnx_m.tile_features(tile))
    assert np.array_equal(again.kpts_uav, mo.kpts_uav) and np.array_equal(again.kpts_tile, mo.kpts_tile)
    st = {tuple(np.r_[u, t].round(2)) for u, t in zip(mt.kpts_uav, mt.kpts_tile)}
    so = {tuple(np.r_[u, t].round(2)) for u, t in zip(mo.kpts_uav, mo.kpts_tile)}
    assert len(st) >= 30 and len(st & so) / len(st | so) > 0.9
    assert correct_fraction(mo, M) > 0.6


@pytest.mark.learned
def test_learned_keypoint_budgets_are_respected(naip_2015):
    learned_or_skip()
    view, tile, _ = warped_pair(naip_2015, 0.0, 1.0, size=224)
    import torch

    with torch.inference_mode():
        for budget in (64, 256):
            xf = make_matcher("xfeat-lighterglue", top_k=budget, depth_confidence=0.95)
            assert len(xf.features(tile)) == budget
            assert len(xf.match(view, tile)) <= budget
        xf = make_matcher("xfeat-lighterglue", top_k=64, tile_top_k=128)
        assert len(xf.features(view)) == 64
        assert len(xf.tile_features(tile)) == 128
        al = make_matcher("aliked-lightglue", max_keypoints=128, depth_confidence=0.95, width_confidence=0.99)
        assert al._features(tile)["keypoints"].shape[1] == 128
    with pytest.raises(PluginError, match="runtime"):
        make_matcher("xfeat-lighterglue", runtime="tensorrt")


@pytest.mark.learned
def test_fast_preset_loads_and_localizes(relief_world, camera):
    learned_or_skip()
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.stages.localize import frontend_config
    from tests.frontend.test_localizer import make_frames

    cfg = frontend_config("fast")
    assert cfg.matcher == "xfeat-lighterglue" and cfg.matcher_config.get("runtime") == "onnx"
    loc = Localizer(relief_world[0], camera, cfg)
    frames = make_frames(relief_world, camera, n=2, seed=4)
    for k, (T, gimbal, prior, image) in enumerate(frames):
        m = loc.localize(image, float(k), gimbal, prior)
        assert m.status == "ok", m.status
        assert np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) < 5.0
    with pytest.raises(ConfigError):
        frontend_config("fast", {"no_such_key": 1})


def test_timing_bench_rows_and_table(tiny_world, tmp_path):
    from aeromap_fg.benchmarks import frontend_timing as bench

    site, flight = tiny_world
    row = bench.run_row("sift", "heading", site, flight, 1, seed=0)
    assert row["n_frames"] == 1 and row["matcher_name"] == "sift"
    assert {"ms_total", "ms_matching", "ms_pnp", "ms_adapter"} <= set(row["stages_ms_mean"])
    f = row["frames"][0]
    assert f["wall_ms"] >= f["ms_total"] * 0.99 and f["cpu_ms"] > 0
    assert len(row["loadavg_before"]) == 3
    table = bench.format_table([row])
    assert table.count("\n") == 2 and "| sift | 320x240 | heading | 1 |" in table
    assert bench.frontend_for("sift", "no-heading").no_heading is True
    assert bench.frontend_for("sift", "no-heading").adapter == "fourier-mellin"
    with pytest.raises(ConfigError):
        bench.parse_size("640by480")
    assert bench.main(["--conditions", "sideways", "--sizes", "320x240"]) == 2


@pytest.mark.learned
def test_xfeat_screening_features_are_the_strongest_of_the_full_detection(naip_2015):
    # the screening reads only the budget's strongest: cutting the sort there must give exactly them
    learned_or_skip()
    _, tile, _ = warped_pair(naip_2015, 0.0, 1.0, size=256)
    xf = make_matcher("xfeat-lighterglue", runtime="onnx", top_k=1024, tile_top_k=2048)
    for budget, is_tile in ((200, True), (300, False)):
        full = (xf.tile_features(tile) if is_tile else xf.features(tile)).strongest(budget)
        cut = xf.strongest_features(tile, budget, tile=is_tile)
        assert len(cut) == budget and np.array_equal(cut.points, full.points)
        assert np.array_equal(cut.descriptors, full.descriptors) and np.array_equal(cut.scores, full.scores)
    # a UAV image's screening features are cached apart from its full ones
    assert len(xf.uav_features(tile, 300)) == 300 and len(xf.uav_features(tile)) == 1024
    assert len(xf.uav_features(tile, 300)) == 300 and xf.uav_cache.hits == 1
