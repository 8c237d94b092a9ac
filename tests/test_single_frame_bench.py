"""aeromap_fg.benchmarks.single_frame: the per-method statistics (success radii, wrong answers) over all frames."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.benchmarks import single_frame as bench


def test_success_counts_every_frame_and_wrong_answers_are_localized_frames_beyond_the_radius():
    errors = np.array([1.0, 4.0, 12.0, 30.0, 49.0, 60.0, np.inf, np.inf])  # two frames not localized
    r = bench.stats(errors, len(errors), 50.0)
    assert r["localized"] == 6
    assert r["success_rate"] == pytest.approx(5 / 8)
    assert r["success_rate_at_m"] == pytest.approx({"5": 2 / 8, "10": 2 / 8, "20": 3 / 8, "50": 5 / 8})
    assert r["wrong_rate_beyond_m"] == pytest.approx({"20": 3 / 8})
    assert r["mean_m"] == pytest.approx(np.mean([1, 4, 12, 30, 49, 60]))
    assert r["mean_success_m"] == pytest.approx(np.mean([1, 4, 12, 30, 49]))


def test_frontend_settings_parse_yaml_values_and_reject_a_missing_value():
    import argparse

    assert bench.frontend_setting("yaw_check_inliers=0") == ("yaw_check_inliers", 0)
    assert bench.frontend_setting("yaw_check_offsets_deg=[180]") == ("yaw_check_offsets_deg", [180])
    with pytest.raises(argparse.ArgumentTypeError):
        bench.frontend_setting("yaw_check_inliers")


def test_the_matcher_config_of_the_settings_reaches_the_shared_matcher():
    # the bench hands every Localizer one matcher, which then ignores its config's matcher_config
    m = bench.shared_matcher("sift", 1, {"matcher_config": {"contrast_threshold": 0.005}, "antialias": "psf"})
    assert m.sift.getContrastThreshold() == pytest.approx(0.005)
    assert bench.shared_matcher("sift", 1, {}).sift.getContrastThreshold() == pytest.approx(0.02)


def test_a_preset_gives_the_settings_and_matcher_and_set_overrides_it():
    import argparse

    args = argparse.Namespace(config="lowalt", set=[("map_feature_cache", "off")], matcher=None, adapter=None)
    settings = bench.bench_settings(args)
    assert args.matcher == "sift" and args.adapter == "none"
    assert settings["antialias"] == "psf" and settings["matcher_config"]["contrast_threshold"] == pytest.approx(0.005)
    assert settings["map_feature_cache"] == "off"
    plain = argparse.Namespace(config=None, set=None, matcher=None, adapter=None)
    assert bench.bench_settings(plain) == {} and plain.matcher == "sift"


def test_another_matcher_than_the_presets_does_not_get_the_presets_matcher_config():
    """``--config lowalt --matcher xfeat-lighterglue`` once handed SIFT's contrast threshold to XFeat."""
    import argparse

    args = argparse.Namespace(config="lowalt", set=None, matcher="aliked-lightglue", adapter=None)
    settings = bench.bench_settings(args)
    assert "matcher_config" not in settings and settings["antialias"] == "psf" and args.matcher == "aliked-lightglue"
    given = argparse.Namespace(config="lowalt", set=[("matcher_config", {"max_keypoints": 512})], matcher="aliked-lightglue", adapter=None)
    assert bench.bench_settings(given)["matcher_config"] == {"max_keypoints": 512}
    same = argparse.Namespace(config="lowalt", set=None, matcher="sift", adapter=None)
    assert bench.bench_settings(same)["matcher_config"]["contrast_threshold"] == pytest.approx(0.005)


def test_every_command_drops_the_presets_matcher_config_for_another_matcher():
    """The same rule in the stages (localize, paper tables, the online loop) as in the bench."""
    from aeromap_fg.stages.localize import frontend_config

    assert frontend_config("lowalt", {"matcher": "xfeat-lighterglue"}).matcher_config == {}
    assert frontend_config("lowalt", {"matcher": "sift"}).matcher_config["contrast_threshold"] == pytest.approx(0.005)
    assert frontend_config("lowalt").matcher_config["contrast_threshold"] == pytest.approx(0.005)
    given = frontend_config("lowalt", {"matcher": "xfeat-lighterglue", "matcher_config": {"top_k": 512}})
    assert given.matcher_config == {"top_k": 512}
