"""The visual grammar, checked on the written files: every figure as PNG, PDF and SVG; in every
figure no two estimators share a colour, and causal / smoothed of one estimator share theirs
(causal dashed); the box plot draws the per-length RPE numbers of metrics.json (KITTI)."""

from __future__ import annotations

import csv
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from aeromap_fg.cli import main
from aeromap_fg.evaluation import FigureOptions, evaluate_detailed, write_report
from aeromap_fg.evaluation import plots as P
from aeromap_fg.evaluation.style import split_method
from tests.conftest import shared_path
from tests.evaluation.helpers import flight, perturbed

METHODS = ("ref-odom/causal", "ekf/causal", "fixed-lag-1s/causal", "fixed-lag-1s/smoothed", "fixed-lag-5s/causal",
           "fixed-lag-5s/smoothed", "isam2/causal", "isam2/smoothed", "retrieval + EKF/causal", "orb-vo/causal")
FIGURES = ("rpe_boxes", "rpe_vs_length", "causal_vs_smoothed", "smoothing_gain", "nees", "trajectories", "error_map",
           "altitude", "error_vs_distance")
# Figures whose artists carry the method tags (error_map is coloured by error, not by method).
TAGGED = tuple(f for f in FIGURES if f != "error_map")


def svg_method_colours(svg: Path) -> dict[str, dict]:
    """``{method: {"colours": set of stroke/fill colours, "dashed": bool}}`` from the SVG's tagged groups."""
    root = ET.parse(svg).getroot()
    out: dict[str, dict] = {}
    for g in root.iter():
        gid = g.get("id", "")
        if not gid.startswith(P.METHOD_GID):
            continue
        name = bytes.fromhex(gid[len(P.METHOD_GID):].split("-")[0]).decode()
        rec = out.setdefault(name, {"colours": set(), "dashed": False})
        for el in g.iter():
            style = el.get("style", "")
            for prop, colour in re.findall(r"(stroke|fill):\s*(#[0-9a-fA-F]{6})", style):
                if colour.lower() != "#ffffff":  # white: a causal box's face, a median on a filled box
                    rec["colours"].add(colour.lower())
            if "stroke-dasharray" in style:
                rec["dashed"] = True
    return out


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    gt = flight(1500, speed=10.0)
    ests = {m: perturbed(gt, 1.0 + k * 0.3, walk=True, seed=40 + k) for k, m in enumerate(METHODS)}
    cov = np.repeat(np.diag([1e-4, 1e-4, 1e-4, 25.0, 25.0, 25.0])[None], len(gt), axis=0)
    cov[::2] = np.nan  # covariances at every other pose only, as estimators record them
    ev = evaluate_detailed(gt, ests, lengths=(100, 200, 500, 1000), covariances={"isam2/smoothed": cov,
                                                                                 "isam2/causal": cov})
    t = gt.timestamps
    updates = {"isam2/causal": {"accepted": t[::30], "rejected": t[7::90], "late": t[11::200]},
               "isam2/smoothed": (t[::30], np.arange(t[::30].size) % 3 > 0)}
    out = tmp_path_factory.mktemp("report")
    written = write_report(out, ev, lengths=(100, 200, 500, 1000), settings={"success_m": 50.0, "flight": "f1"},
                           updates=updates, title="f1")
    return out, ev, written


def test_every_figure_is_png_pdf_and_svg(report):
    out, _, written = report
    for stem in FIGURES:
        png, pdf, svg = (out / f"{stem}.{ext}" for ext in ("png", "pdf", "svg"))
        assert png.stat().st_size > 10_000, stem
        assert pdf.read_bytes()[:5] == b"%PDF-", stem
        assert b"<svg" in svg.read_bytes()[:2000], stem
        assert png in written and pdf in written
    assert (out / "report.html").is_file() and (out / "table.tex").is_file()


@pytest.mark.parametrize("stem", TAGGED)
def test_no_two_estimators_share_a_colour(report, stem):
    out, ev, _ = report
    found = svg_method_colours(out / f"{stem}.svg")
    if stem == "smoothing_gain":  # one bar group per estimator with both outputs
        assert set(found) == {"fixed-lag-1s", "fixed-lag-5s", "isam2"}
    elif stem == "nees":
        assert set(found) == {"isam2/causal", "isam2/smoothed"}
    else:
        assert set(found) == set(METHODS), stem
    names = sorted(found)
    for i, a in enumerate(names):
        assert found[a]["colours"], (stem, a)
        for b in names[i + 1:]:
            same_estimator = split_method(a)[0] == split_method(b)[0]
            shared = found[a]["colours"] & found[b]["colours"]
            if same_estimator:
                assert shared, f"{stem}: {a} and {b} (one estimator) should share a colour"
            else:
                assert not shared, f"{stem}: {a} and {b} share {shared}"
    if stem in ("rpe_vs_length", "causal_vs_smoothed", "trajectories", "altitude", "error_vs_distance", "rpe_boxes"):
        for name, rec in found.items():
            assert rec["dashed"] == name.endswith("/causal"), (stem, name)


def test_estimator_shades_are_far_apart():
    from aeromap_fg.evaluation.style import assign, hex_to_rgb

    styles = assign(METHODS)
    colours = {s.estimator: np.array(hex_to_rgb(s.color)) for s in styles.values()}
    ests = sorted(colours)
    dmin = min(np.linalg.norm(colours[a] - colours[b]) for i, a in enumerate(ests) for b in ests[i + 1:])
    assert dmin > 0.12  # RGB distance in [0, sqrt 3]: visibly different at line width
    # deterministic in the set of names, whatever their order
    assert assign(reversed(METHODS)) == {n: styles[n] for n in reversed(METHODS)}


def test_nees_series_skips_poses_without_covariance(report):
    _, ev, _ = report
    v = ev["isam2/smoothed"].nees
    assert np.isnan(v[::2]).all() and np.isfinite(v[1::2]).all()
    assert ev["isam2/smoothed"].summary["nees"]["n"] == np.isfinite(v).sum()
    assert np.nanmean(v) == pytest.approx(ev["isam2/smoothed"].summary["nees"]["mean"])
    assert ev["ekf/causal"].nees is None


def test_method_filter_and_preset_choose_what_is_drawn(tmp_path, report):
    _, ev, _ = report
    write_report(tmp_path / "f", ev, lengths=(100, 500), settings={}, figures=FigureOptions(methods="isam2/*,ekf/causal"))
    drawn = {r["method"] for r in csv.DictReader((tmp_path / "f" / "rpe_boxes.csv").open())}
    assert drawn == {"isam2/causal", "isam2/smoothed", "ekf/causal"}
    assert set(svg_method_colours(tmp_path / "f" / "trajectories.svg")) == drawn
    # all methods stay in the tables; table.tex holds the chosen ones
    assert len(json.loads((tmp_path / "f" / "table.json").read_text())) == len(METHODS)
    tex = (tmp_path / "f" / "table.tex").read_text()
    assert "isam2/smoothed" in tex and "fixed-lag" not in tex
    write_report(tmp_path / "h", ev, lengths=(100, 500), settings={}, figures=FigureOptions(preset="headline"))
    drawn = {r["method"] for r in csv.DictReader((tmp_path / "h" / "rpe_boxes.csv").open())}
    assert "fixed-lag-5s/smoothed" in drawn and "fixed-lag-5s/causal" not in drawn
    assert {"ref-odom/causal", "orb-vo/causal", "retrieval + EKF/causal", "isam2/causal", "ekf/causal"} <= drawn


def test_slides_style_is_larger(tmp_path):
    import matplotlib.image as mpimg

    q = {"isam2/smoothed": {100.0: P.quantiles(np.arange(1, 50.0)), 500.0: P.quantiles(np.arange(5, 90.0))}}
    paper = mpimg.imread(P.plot_rpe_lines(q, tmp_path / "p")[0])
    slides = mpimg.imread(P.plot_rpe_lines(q, tmp_path / "s", style="slides")[0])
    # paper: 3.5 in at 300 dpi ~ 1050 px wide; slides: 8 in at 150 dpi ~ 1200 px
    assert 900 < paper.shape[1] < 1200 and slides.shape[1] > paper.shape[1]


def test_log_axis_when_methods_spread_over_ten_times():
    narrow = {"a": {100.0: {"median": 10, "p75": 12, "p95": 15}}, "b": {100.0: {"median": 20, "p75": 30, "p95": 60}}}
    wide = {"a": {100.0: {"median": 10, "p75": 12, "p95": 15}}, "b": {100.0: {"median": 90, "p75": 130, "p95": 300}}}
    assert not P.spread_needs_log(narrow)
    assert P.spread_needs_log(wide) and P.spread_needs_log(wide, top="p75")
    fig, _ = P.rpe_box_figure({k: {L: {**v, "p5": 1, "p25": 5, "mean": 1, "n": 1} for L, v in d.items()}
                               for k, d in wide.items()})
    assert fig.axes[0].get_yscale() == "log"


def test_lost_stretches():
    err = np.array([1, 60, 70, 2, 3, 80, 1, 55])
    assert P.lost_stretches(err, 50.0) == [(1, 3), (5, 6), (7, 8)]
    assert P.lost_stretches(np.zeros(4)) == []


def test_box_plot_draws_the_kitti_rpe_of_metrics_json(tmp_path):
    """KITTI 00 with ORB-SLAM (evo's example data): boxes, medians and whiskers = metrics.json."""
    gt = shared_path("trajectories", "KITTI_00_gt.txt")
    est = shared_path("trajectories", "KITTI_00_ORB.txt")
    out = tmp_path / "kitti"
    assert main(["evaluate", "--gt", str(gt), "--est", f"orb={est}", "--format", "kitti", "--align", "se3",
                 "--lengths", "100,200,400,800", "--out", str(out)]) == 0
    rpe = json.loads((out / "metrics.json").read_text())["methods"]["orb"]["rpe"]
    rows = list(csv.DictReader((out / "rpe_boxes.csv").open()))
    assert [float(r["length_m"]) for r in rows] == [100, 200, 400, 800]
    for r in rows:
        stats = rpe[r["length_m"]]
        for key in ("p5", "p25", "median", "p75", "p95"):
            assert float(r[key]) == pytest.approx(stats[key], rel=1e-5), (r["length_m"], key)
    # the numbers are read back from the drawn artists, and the figure is what was written
    assert rpe["100"]["median"] < rpe["800"]["median"]
    assert (out / "rpe_boxes.pdf").read_bytes()[:5] == b"%PDF-"
