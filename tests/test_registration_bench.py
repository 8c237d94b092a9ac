"""aeromap_fg.benchmarks.registration: per-bin breakdown, the confidence gate (same test as the localizer), gate calibration."""

from __future__ import annotations

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from aeromap_fg.benchmarks.registration import datasets, gate, modes, pair, summary
from aeromap_fg.benchmarks.registration import report as tables
from aeromap_fg.frontend.adapters import AdapterResult, ScaleYawAdapter
from aeromap_fg.frontend.localizer import LocalizerConfig


class FixedAdapter(ScaleYawAdapter):
    """Returns a fixed estimate and counts its calls."""

    name = "fixed"

    def __init__(self, scale=1.2, yaw=0.5, confidence=0.3):
        self.value = (scale, yaw, confidence)
        self.calls = 0

    def _estimate(self, uav, tile, prior):
        self.calls += 1
        return AdapterResult(*self.value)


def _rgb(seed: int, n: int = 64) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (n, n, 3), dtype=np.uint8)


def _row(pair, abs_yaw, scale, success, **kw):
    return {"pair": pair, "abs_yaw_deg": abs_yaw, "true_scale": scale, "success": success, "centre_error_m": 3.0 if success else None,
            "n_inliers": 10, "ms_total": 1.0, "ms_match": 1.0, "ms_adapter": 0.0, **kw}


# ------------------------------------------------------------------ bins
def test_breakdown_by_yaw_and_scale_bins_counts_edges_into_the_upper_bin():
    rows = [_row(0, 10, 0.75, True), _row(1, 45.0, 0.9, False), _row(2, 60, 1.0, True), _row(3, 89.9, 1.1, True),
            _row(4, 90.0, 1.3, False), _row(5, 180.0, 1.39, True), _row(6, 135.0, 0.7, False)]
    s = summary.summarize(rows, summary.naip_bin_spec())
    assert s["n"] == 7 and s["success_rate"] == pytest.approx(4 / 7)
    yaw = s["by_yaw"]
    assert list(yaw) == ["0-45", "45-90", "90-135", "135-180"]
    assert [yaw[k]["n"] for k in yaw] == [1, 3, 1, 2]
    assert [yaw[k]["n_success"] for k in yaw] == [1, 2, 0, 1]
    assert yaw["45-90"]["success_rate"] == pytest.approx(2 / 3)
    sc = s["by_scale"]
    assert list(sc) == ["<0.9", "0.9-1.1", ">1.1"]
    assert [sc[k]["n"] for k in sc] == [2, 2, 3]  # 0.9 -> middle, 1.1 -> upper
    assert [sc[k]["success_rate"] for k in sc] == pytest.approx([0.5, 0.5, 2 / 3])
    assert s["median_centre_error_m_success"] == 3.0 and s["rows"] is rows


def test_empty_bin_has_no_rate_and_agl_terciles_split_the_cases():
    spec = summary.agl_bin_spec([100, 110, 120, 200, 210, 220, 300, 310, 320])
    key, inner, labels = spec["agl"]
    assert key == "agl_m" and len(labels) == 3
    rows = [_row(i, 5.0, 1.0, i % 2 == 0, agl_m=a) for i, a in enumerate([100, 110, 120, 200, 210, 220, 300, 310, 320])]
    s = summary.summarize(rows, spec)
    assert [v["n"] for v in s["by_agl"].values()] == [3, 3, 3]
    assert [v["n_success"] for v in s["by_agl"].values()] == [2, 1, 2]
    assert s["by_yaw"]["90-135"] == {"n": 0, "n_success": 0, "success_rate": None}


def test_wrap_and_yaw_error():
    assert pair.wrap_deg(190.0) == pytest.approx(-170.0)
    assert pair.wrap_deg(-180.0) == 180.0 and pair.wrap_deg(540.0) == 180.0
    assert abs(pair.wrap_deg(359.0 - 1.0)) == pytest.approx(2.0)


# ------------------------------------------------------------------ gating
def test_parse_mode():
    assert modes.parse_mode("none") == ("none", None)
    assert modes.parse_mode("fourier-mellin@0.25") == ("fourier-mellin", 0.25)
    for bad in ("fourier-mellin@x", "none@0.2", "true@0.1", "fourier-mellin@nan"):
        with pytest.raises(ValueError):
            modes.parse_mode(bad)


def test_gated_rectifier_falls_back_to_none_below_the_confidence_and_shares_the_estimate():
    fake = FixedAdapter(scale=1.2, yaw=0.5, confidence=0.3)
    cache: dict = {}
    plain = modes.Rectifier("fourier-mellin", adapter=fake, cache=cache)
    low = modes.Rectifier("fourier-mellin@0.25", adapter=fake, cache=cache)
    high = modes.Rectifier("fourier-mellin@0.35", adapter=fake, cache=cache)
    args = (_rgb(0), _rgb(1), 100.0, 0.9, 0.4)
    r0 = plain(*args, key=7)
    r1 = low(*args, key=7)
    r2 = high(*args, key=7)
    assert fake.calls == 1  # one estimate per (adapter, pair), shared by its gated variants
    assert (r0.scale, r0.yaw, r0.fallback) == (pytest.approx(1.2), pytest.approx(0.5), False)
    assert (r1.scale, r1.yaw, r1.fallback) == (pytest.approx(1.2), pytest.approx(0.5), False)  # 0.3 >= 0.25
    assert (r2.scale, r2.yaw, r2.fallback) == (1.0, 0.0, True)  # 0.3 < 0.35: as none (prior heading 0)
    assert r2.adapter_scale == pytest.approx(1.2) and r2.confidence == pytest.approx(0.3)
    none = modes.Rectifier("none")(*args)
    assert (none.scale, none.yaw, none.fallback, none.confidence) == (1.0, 0.0, True, None)
    true = modes.Rectifier("true")(*args)
    assert (true.scale, true.yaw, true.fallback) == (0.9, 0.4, False)


def test_non_finite_estimate_falls_back_even_ungated():
    fake = FixedAdapter(scale=float("nan"), yaw=0.5, confidence=0.9)
    r = modes.Rectifier("fourier-mellin", adapter=fake)(_rgb(0), _rgb(1), 100.0, 1.0, 0.0)
    assert r.fallback and r.scale == 1.0


@pytest.mark.parametrize("conf,gate", [(0.1, 0.25), (0.25, 0.25), (0.4, 0.25), (0.0, 0.0), (0.6, 0.7)])
def test_gate_is_the_localizers_min_adapter_confidence(conf, gate):
    """The bench's gate and Localizer.rectification fall back on exactly the same estimates."""
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.site import MapGrid, Site, SiteFrame
    from tests.frontend.synthetic import SimCamera, body_pose

    n = 200
    site = Site(path=None, name="t", frame=SiteFrame(47.0, -99.0, 0.0), grid=MapGrid(n, n, 1.0, -n / 2, n / 2), satellite=_rgb(3, n),
                dem=np.zeros((n, n), np.float32), buildings=np.zeros((n, n), bool), metadata={})
    fake = FixedAdapter(scale=0.8, yaw=1.0, confidence=conf)
    loc = Localizer(site, SimCamera(), {"min_adapter_confidence": gate, "osm_mask": False}, matcher=object(), adapter=fake)
    _, yaw, scale, c = loc.rectification(_rgb(4, 240), body_pose(0.0, 0.0, 100.0, 0.3), 100.0)
    localizer_fell_back = math.isnan(scale)
    bench = modes.Rectifier(f"fourier-mellin@{gate}", adapter=FixedAdapter(0.8, 1.0, conf))(_rgb(0), _rgb(1), 100.0, 1.0, 0.0)
    assert bench.fallback == localizer_fell_back == (conf < gate)
    assert c == pytest.approx(conf)


# ------------------------------------------------------------------ one pair, end to end
def _texture_site(n=480, seed=5):
    from aeromap_fg.site import MapGrid, Site, SiteFrame

    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.normal(0, 1, (n, n)).astype(np.float32), (0, 0), 3.0)
    img = np.zeros((n, n, 3), np.uint8)
    for k in range(60):  # fields and blobs: corners and blobs for SIFT
        x, y, w, h = rng.integers(0, n - 40, 2).tolist() + rng.integers(8, 40, 2).tolist()
        cv2.rectangle(img, (x, y), (x + w, y + h), tuple(int(v) for v in rng.integers(40, 255, 3)), -1)
    img = np.clip(img.astype(np.float32) + 25 * base[..., None], 0, 255).astype(np.uint8)
    return Site(path=None, name="tex", frame=SiteFrame(47.0, -99.0, 0.0), grid=MapGrid(n, n, 1.0, 0.0, float(n)), satellite=img,
                dem=np.zeros((n, n), np.float32), buildings=np.zeros((n, n), bool), metadata={})


def _one_pair():
    """A view of the texture site at scale 1.1 and yaw 70 deg, its prior, its true centre and
    the tile renderers (north-up and rectified) evaluate_pair takes."""
    site = _texture_site()
    centre, view_m, view_px, s, yaw = np.array([240.0, 240.0]), 200.0, 200, 1.1, math.radians(70.0)
    view = site.tile(centre, view_m, view_px, yaw_rad=yaw, scale=s).image
    prior = centre + np.array([4.0, -3.0])
    u, v = site.grid.enu_to_pixel(centre[0], centre[1])
    north_up = lambda: site.tile(prior, view_m, view_px)  # noqa: E731
    rectified = lambda sc, yw: datasets.naip_match_tile(site, prior, view_m, view_px, sc, yw, 1.4, 5.0)  # noqa: E731
    return SimpleNamespace(view=view, view_m=view_m, s=s, yaw=yaw, truth_px=np.array([float(u), float(v)]),
                           north_up=north_up, rectified=rectified)


class CountingMatcher:
    def __init__(self, inner):
        self.inner, self.calls = inner, 0

    def match(self, a, b):
        self.calls += 1
        return self.inner.match(a, b)


def test_evaluate_pair_true_rectification_succeeds_and_a_fallback_reuses_the_none_match():
    from aeromap_fg.frontend.matchers import make_matcher

    p = _one_pair()
    yaw = p.yaw
    matcher = CountingMatcher(make_matcher("sift"))
    cache: dict = {}
    common = dict(match_cache=cache, matcher_name="sift", fallback_tile=lambda: p.rectified(1.0, 0.0), footprint_m=p.view_m)

    def run(rect):
        return pair.evaluate_pair(matcher, rect, p.view, p.north_up, p.rectified, p.view_m, p.s, p.yaw, p.truth_px, 1.0, 10.0,
                                 key=0, **common)

    true_row = run(modes.Rectifier("true"))
    assert true_row["success"] and true_row["centre_error_m"] < 3.0 and true_row["n_inliers"] >= 12
    assert true_row["true_yaw_deg"] == pytest.approx(70.0) and true_row["abs_yaw_deg"] == pytest.approx(70.0)
    assert true_row["yaw_error_deg"] == pytest.approx(0.0, abs=1e-9) and true_row["scale_ratio"] == pytest.approx(1.0)
    none_row = run(modes.Rectifier("none"))
    assert none_row["yaw_error_deg"] == pytest.approx(70.0) and none_row["confidence"] is None
    assert matcher.calls == 2
    gated = run(modes.Rectifier("fourier-mellin@0.5", adapter=FixedAdapter(0.5, 3.0, 0.2)))
    assert matcher.calls == 2  # the fallback matched the same tile as none: reused, not re-matched
    assert gated["fallback"] and gated["n_inliers"] == none_row["n_inliers"] and gated["success"] == none_row["success"]
    assert gated["adapter_scale"] == pytest.approx(0.5) and gated["confidence"] == pytest.approx(0.2)
    wrong = run(modes.Rectifier("fourier-mellin", adapter=FixedAdapter(1.1, yaw + math.pi, 0.9)))  # 180 deg off
    assert matcher.calls == 3 and not wrong["fallback"] and wrong["yaw_error_deg"] == pytest.approx(180.0)


def test_yaw_check_matches_the_turned_tile_when_the_adapter_yaw_is_off_by_a_half_or_quarter_turn():
    from tests.frontend.synthetic import UprightOnlyMatcher

    p = _one_pair()
    yaw = p.yaw

    def run(mode, adapter_yaw):
        matcher = UprightOnlyMatcher()
        rect = modes.Rectifier(mode, adapter=FixedAdapter(p.s, adapter_yaw, 0.9))
        row = pair.evaluate_pair(matcher, rect, p.view, p.north_up, p.rectified, p.view_m, p.s, p.yaw, p.truth_px, 1.0, 10.0,
                                key=0, footprint_m=p.view_m)
        return row, matcher.calls

    plain, calls = run("fixed", yaw + math.pi)
    assert not plain["success"] and calls == 1 and plain["yaw_hypotheses"] == 1
    checked, calls = run("fixed+flip", yaw + math.pi)
    assert checked["success"] and calls == 2 and checked["yaw_offset_deg"] == 180.0 and checked["yaw_hypotheses"] == 2
    assert checked["yaw_error_deg"] == pytest.approx(0.0, abs=1e-6) and checked["centre_error_m"] < 3.0
    assert checked["ms_total"] >= checked["ms_adapter"] + checked["ms_match"] and checked["ms_match"] > 0
    right, calls = run("fixed+flip", yaw)  # weak (< yaw_check_inliers) but right: the worse flip does not replace it
    assert right["n_inliers"] < LocalizerConfig().yaw_check_inliers and calls == 2
    assert right["success"] and right["yaw_offset_deg"] == 0.0 and right["n_inliers"] == run("fixed", yaw)[0]["n_inliers"]
    # +turns: 90, 180, 270 in turn; an adapter 100 deg off is recovered (to 10 deg) by the first turn ...
    quarter, calls = run("fixed+turns", yaw - math.radians(100.0))
    assert quarter["success"] and quarter["yaw_offset_deg"] == 90.0 and quarter["yaw_error_deg"] == pytest.approx(10.0, abs=1e-6)
    # ... and, the right tile being weak here, the other two are tried as well and lose to it
    assert calls == 4 and quarter["yaw_hypotheses"] == 4
    with pytest.raises(ValueError, match="ambiguities"):
        modes.Rectifier("none+flip")


# ------------------------------------------------------------------ calibration
def _report(year, none_success, fm_conf, fm_success, matcher="sift"):
    none_rows = [{"pair": i, "success": s} for i, s in enumerate(none_success)]
    fm_rows = [{"pair": i, "success": s, "confidence": c, "adapter_scale": 1.0, "adapter_yaw_deg": 10.0}
               for i, (c, s) in enumerate(zip(fm_conf, fm_success))]
    return {"map_year": year, "results": {f"{matcher}|none": {"rows": none_rows}, f"{matcher}|fourier-mellin": {"rows": fm_rows}}}


def test_calibrate_gate_maximises_mean_success_and_prefers_the_lowest_threshold():
    rep = _report("2012", [True, True, False, False], [0.1, 0.5, 0.2, 0.6], [False, True, False, True])
    # thresholds: 0 -> [0,1,0,1]; 0.15, 0.35, 0.55 -> [1,1,0,1]; above 0.6 -> none [1,1,0,0]
    np.testing.assert_array_equal(gate.gated_success(rep["results"]["sift|none"]["rows"], rep["results"]["sift|fourier-mellin"]["rows"], 0.35),
                                  [True, True, False, True])
    cal = gate.calibrate_gate([rep], "fourier-mellin")
    assert cal["threshold"] == pytest.approx(0.15) and cal["mean_success"] == pytest.approx(0.75)
    assert cal["ungated_mean_success"] == pytest.approx(0.5) and cal["none_mean_success"] == pytest.approx(0.5)
    # a second year where only a high gate helps moves the optimum up (mean over both groups)
    rep2 = _report("2009", [True, True, True, False], [0.3, 0.4, 0.45, 0.7], [False, False, False, True])
    cal2 = gate.calibrate_gate([rep, rep2], "fourier-mellin")
    assert cal2["threshold"] == pytest.approx(0.475) and cal2["mean_success"] == pytest.approx((0.75 + 1.0) / 2)
    # per matcher: a matcher that gains from every estimate keeps no gate
    rep3 = _report("2012", [False] * 4, [0.1, 0.5, 0.2, 0.6], [True, True, False, False], matcher="xfeat")
    cal3 = gate.calibrate_gate([rep, rep3], "fourier-mellin")
    assert cal3["per_matcher"]["sift"]["threshold"] == pytest.approx(0.15) and cal3["per_matcher"]["xfeat"]["threshold"] == 0.0
    assert cal3["per_matcher"]["xfeat"]["mean_success"] == pytest.approx(0.5) and cal3["per_matcher"]["xfeat"]["none_mean_success"] == 0.0
    with pytest.raises(ValueError, match="no report"):
        gate.calibrate_gate([rep], "learned")


def test_tables_show_overall_and_every_bin():
    rows = [_row(0, 10, 0.8, True), _row(1, 100, 1.2, False)]
    report = {"dataset": "naip", "success_m": 20.0, "results": {"sift|none": summary.summarize(rows, summary.naip_bin_spec())}}
    md = tables.format_tables(report)
    assert "| sift | none | **50** | 100 | - | 0 | - | 100 | - | 0 |" in md
    assert "|yaw| 0-45 deg (n=1)" in md and "scale >1.1 (n=1)" in md


def test_aeromap_fg_bench_runs_the_packaged_bench_and_lists_no_helper_module(tmp_path, capsys):
    import json

    from aeromap_fg.cli import main
    from aeromap_fg.cli.bench import benchmark_names

    assert {"registration", "single_frame", "adapter"} <= set(benchmark_names()) and "_frames" not in benchmark_names()
    rows = [_row(0, 10, 0.8, True), _row(1, 100, 1.2, False)]
    report = {"dataset": "naip", "map_year": "2015", "view_year": "2020", "pairs": 2, "view_m": 1500.0, "view_px": 300,
              "scale_range": [0.7, 1.4], "prior_sigma_m": 20.0, "success_m": 20.0, "seed": 0,
              "results": {"sift|none": summary.summarize(rows, summary.naip_bin_spec())}}
    (tmp_path / "r.json").write_text(json.dumps(report))
    assert main(["bench", "registration", "table", str(tmp_path / "r.json"), "--md", str(tmp_path / "r.md")]) == 0
    assert "| sift | none | **50** |" in capsys.readouterr().out
    assert (tmp_path / "r.md").read_text().startswith("# Registration benchmark\n\nNAIP map 2015 vs view 2020: 2 pairs")


def test_gains_and_losses_attribute_lost_pairs_to_scale_or_yaw():
    def fm(pair, success, ratio, yaw_err, conf=0.1, fallback=False):
        return {**_row(pair, 10, 1.0, success), "scale_ratio": ratio, "yaw_error_deg": yaw_err, "confidence": conf, "fallback": fallback,
                "adapter_scale": ratio, "adapter_yaw_deg": yaw_err, "true_yaw_deg": 0.0}

    none_rows = [_row(i, 10, 1.0, s) for i, s in enumerate([True, True, True, False, True])]
    fm_rows = [fm(0, False, 0.5, 3.0), fm(1, False, 1.02, 179.0), fm(2, True, 1.0, 1.0), fm(3, True, 1.0, 2.0), fm(4, False, 1.0, 0.0, 0.05, True)]
    res = {"sift|none": summary.summarize(none_rows), "sift|fourier-mellin": summary.summarize(fm_rows)}
    (g,) = summary.gains_and_losses(res)
    assert (g["gained"], g["lost"]) == (1, 3)
    assert g["lost_scale_off_10pct"] == 1 and g["lost_scale_under_0.75"] == 1
    assert g["lost_yaw_off_10deg"] == 1 and g["lost_yaw_flipped_180"] == 1 and g["lost_both_right"] == 0  # the fallback is not counted
    assert "| sift | fourier-mellin | 1 | 3 | 1 | 1 | 1 | 1 | 0 | 0.100 |" in tables.format_tables({"success_m": 20.0, "results": res})


def test_attribute_losses_swaps_scale_and_yaw_on_lost_pairs_only():
    none_rows = [_row(0, 10, 1.0, True), _row(1, 10, 1.0, True), _row(2, 10, 1.0, False)]
    fm_rows = [{**_row(i, 10, 1.0, s), "fallback": False, "true_yaw_deg": 90.0, "yaw_deg": y, "scale": sc, "scale_ratio": sc,
                "yaw_error_deg": abs(y - 90.0)} for i, (s, sc, y) in enumerate([(False, 0.5, 92.0), (True, 1.0, 90.0), (False, 0.5, 0.0)])]
    calls = []

    def rerun(pair, scale, yaw):
        calls.append((pair, round(scale, 6), round(math.degrees(yaw), 6)))
        return scale > 0.9  # only the scale matters to this fake matcher

    a = summary.attribute_losses(none_rows, fm_rows, rerun)
    assert a["lost"] == 1 and a["won_with_true_yaw"] == 0 and a["won_with_true_scale"] == 1
    assert calls == [(0, 0.5, 90.0), (0, 1.0, 92.0)]


def test_composed_gated_rows_equal_a_gated_run():
    """compose_gated_rows (used for per-matcher gates on a finished report) gives the rows a gated run gives."""
    from aeromap_fg.frontend.matchers import make_matcher

    site = _texture_site()
    view_m, view_px = 200.0, 200
    matcher = make_matcher("sift")
    cases = []
    for k, (s, yaw_deg) in enumerate([(1.1, 70.0), (0.9, 200.0), (1.0, 20.0)]):
        c = np.array([200.0 + 30 * k, 240.0])
        u, v = site.grid.enu_to_pixel(c[0], c[1])
        cases.append((site.tile(c, view_m, view_px, yaw_rad=math.radians(yaw_deg), scale=s).image, c + 3.0, s, math.radians(yaw_deg),
                      np.array([float(u), float(v)])))
    estimates = {0: (1.1, math.radians(70.0), 0.6), 1: (0.5, 1.0, 0.1), 2: (1.0, math.radians(20.0), 0.3)}

    class PerPair(FixedAdapter):
        def _estimate(self, uav, tile, prior):
            return AdapterResult(*estimates[self.pair])

    adapter = PerPair()
    rows = {}
    for mode in ("none", "fixed", "fixed@0.25"):
        cache: dict = {}
        rect = modes.Rectifier(mode, adapter=adapter, cache={}) if mode != "none" else modes.Rectifier("none")
        rows[mode] = []
        for i, (view, prior, s, yaw, truth) in enumerate(cases):
            adapter.pair = i
            rectified = lambda sc, yw, p=prior: datasets.naip_match_tile(site, p, view_m, view_px, sc, yw, 1.4, 5.0)  # noqa: E731
            rows[mode].append(pair.evaluate_pair(matcher, rect, view, lambda p=prior: site.tile(p, view_m, view_px), rectified, view_m, s, yaw,
                                                truth, 1.0, 10.0, key=i, match_cache=cache, matcher_name="sift",
                                                fallback_tile=lambda r=rectified: r(1.0, 0.0), footprint_m=view_m))
    composed = gate.compose_gated_rows(rows["none"], rows["fixed"], 0.25)
    assert [r["fallback"] for r in composed] == [r["fallback"] for r in rows["fixed@0.25"]] == [False, True, False]
    for a, b in zip(composed, rows["fixed@0.25"]):
        for k in ("success", "centre_error_m", "n_inliers", "scale", "yaw_deg", "confidence", "adapter_scale"):
            assert a[k] == pytest.approx(b[k]), k
    report = {"dataset": "naip", "results": {"sift|none": summary.summarize(rows["none"]), "sift|fixed": summary.summarize(rows["fixed"])}}
    assert gate.apply_gate(report, "fixed", {"sift": 0.25, "xfeat-lighterglue": 0.1}, "per-matcher") == ["sift|fixed@per-matcher"]
    assert report["results"]["sift|fixed@per-matcher"]["success_rate"] == pytest.approx(np.mean([r["success"] for r in rows["fixed@0.25"]]))


def test_adapter_options_in_the_mode_string():
    assert modes.split_adapter_options("fourier-mellin") == ("fourier-mellin", {})
    assert modes.split_adapter_options("fourier-mellin:zooms=[1.0];peaks=5") == ("fourier-mellin", {"zooms": [1.0], "peaks": 5})
    rect = modes.Rectifier("fourier-mellin:zooms=[1.0]@0.2")
    assert rect.adapter.zooms == (1.0,) and rect.min_confidence == 0.2 and rect.base == "fourier-mellin:zooms=[1.0]"
    with pytest.raises(ValueError, match="KEY=VALUE"):
        modes.split_adapter_options("fourier-mellin:zooms")


def test_bench_tiles_use_the_localizers_geometry_and_scale_band():
    """Issue 15: the bench calls the localizer's tile geometry and refuses the same adapter scales."""
    from aeromap_fg.frontend.localizer import tile_geometry
    from aeromap_fg.site import MapGrid, Site, SiteFrame

    n = 400
    site = Site(path=None, name="t", frame=SiteFrame(47.0, -99.0, 0.0), grid=MapGrid(n, n, 1.0, -n / 2, n / 2), satellite=_rgb(3, n),
                dem=np.zeros((n, n), np.float32), buildings=np.zeros((n, n), bool), metadata={})
    tile = datasets.naip_match_tile(site, (0.0, 0.0), 150.0, 300, 0.9, 0.2, 1.4, 20.0)
    geo = tile_geometry(0.9 * 150.0, 20.0, 300, 1.0, LocalizerConfig())
    tile = tile[0] if isinstance(tile, tuple) else tile
    assert tile.out_px == geo.px and tile.gsd_m * tile.out_px == pytest.approx(geo.side_m)
    wild = modes.Rectifier("fourier-mellin", adapter=FixedAdapter(0.016, 1.0, 0.9))(_rgb(0), _rgb(1), 100.0, 1.0, 0.0, footprint_m=100.0)
    assert wild.scale == pytest.approx(1.0) and wild.extras.get("scale_refused") and not wild.fallback
    fine = modes.Rectifier("fourier-mellin", adapter=FixedAdapter(0.8, 1.0, 0.9))(_rgb(0), _rgb(1), 100.0, 1.0, 0.0, footprint_m=100.0)
    assert fine.scale == pytest.approx(0.8) and not fine.extras.get("scale_refused")
