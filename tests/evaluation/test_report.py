"""LaTeX tables, re-rendering a saved metrics.json, and the new CLI options' bad input."""

from __future__ import annotations

import csv
import json

import pytest

from aeromap_fg.cli import main
from aeromap_fg.evaluation.style import select
from aeromap_fg.evaluation.tables import latex_escape, to_latex
from aeromap_fg.io.trajectory import write_tum
from tests.evaluation.helpers import flight, perturbed

ROWS = [
    {"method": "ours + EKF/causal", "success_pct": 75.48, "mean_3d_m": 12.28, "p95_3d_m": 42.49, "rpe_100m": 35.9,
     "rpe_500m": 178.3},
    {"method": "ours + iSAM2/smoothed", "success_pct": 89.38, "mean_3d_m": 9.739, "p95_3d_m": 37.70, "rpe_100m": 13.57,
     "rpe_500m": None},
    {"method": "retrieval_baseline #2", "success_pct": 94.19, "mean_3d_m": 17.07, "p95_3d_m": 38.0, "rpe_100m": 38.88,
     "rpe_500m": 153.0},
]


def test_latex_table_is_booktabs_with_the_best_in_bold():
    tex = to_latex(ROWS, [100, 500], caption="Trajectory, 8 flights", label="tab:traj")
    lines = tex.splitlines()
    assert lines.count(r"\toprule") == 1 and lines.count(r"\midrule") == 1 and lines.count(r"\bottomrule") == 1
    assert r"\begin{tabular}{lrrrrr}" in tex and r"\caption{Trajectory, 8 flights}" in tex
    body = {ln.split(" & ")[0]: ln.split(" & ")[1:] for ln in lines if ln.endswith(r"\\") and " & " in ln}
    isam = body[latex_escape("ours + iSAM2/smoothed")]
    assert isam[1] == r"\textbf{9.74}" and isam[3] == r"\textbf{13.6}" and isam[4].startswith("--")
    retr = body[r"retrieval\_baseline \#2"]
    assert retr[0] == r"\textbf{94.2}"  # success: higher is better
    assert retr[2] == "38.00" and retr[4].startswith(r"\textbf{153.0}")
    assert r"\cmidrule(lr){2-4}\cmidrule(lr){5-6}" in tex


def test_select_patterns_and_errors():
    from aeromap_fg.errors import InputError

    names = ["ekf/causal", "isam2/causal", "isam2/smoothed", "odometry-only/causal"]
    assert select(names, "isam2/*") == ["isam2/causal", "isam2/smoothed"]
    assert select(names, preset="headline") == names  # one of each family: all are headline rows
    with pytest.raises(InputError, match="matches no method"):
        select(names, "orb*")
    with pytest.raises(InputError, match="unknown preset"):
        select(names, preset="best")


@pytest.fixture(scope="module")
def runs_eval(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for k, name in enumerate(["f1", "f2"]):
        gt = flight(700, seed=k)
        write_tum(root / "data" / name / "gt.tum", gt.timestamps, gt.poses)
        for est, sig in (("ekf", 2.0), ("isam2", 1.0)):
            d = root / "runs" / name / est
            d.mkdir(parents=True)
            c = perturbed(gt, sig, walk=True, seed=10 * k + 1)
            write_tum(d / "causal.tum", c.timestamps, c.poses)
            s = c if est == "ekf" else perturbed(gt, 0.3, walk=True, seed=10 * k + 2)
            write_tum(d / "smoothed.tum", s.timestamps, s.poses)
            (d / "stats.json").write_text(json.dumps({"updates": {"accepted": gt.timestamps[::40].tolist(),
                                                                  "rejected": gt.timestamps[3::200].tolist()}}))
            (d / "run.json").write_text(json.dumps({"estimator": est, "flight": name,
                                                    "gt": str(root / "data" / name / "gt.tum")}))
    out = root / "ev"
    assert main(["evaluate", "--runs", str(root / "runs"), "--lengths", "100,200,500", "--out", str(out)]) == 0
    return out


def test_runs_report_has_pooled_figures_and_flight_pages(runs_eval):
    out = runs_eval
    for stem in ("rpe_boxes", "rpe_vs_length", "smoothing_gain"):
        assert (out / f"{stem}.pdf").is_file() and (out / f"{stem}.svg").is_file(), stem
    page = (out / "report.html").read_text()
    assert "flights/f1/report.html" in page and "id='perflight'" in page
    assert (out / "flights" / "f1" / "report.html").is_file()
    assert (out / "flights" / "f1" / "causal_vs_smoothed.png").is_file()
    assert r"\toprule" in (out / "table.tex").read_text()


def test_metrics_json_alone_re_renders_the_same_boxes(runs_eval, tmp_path, capsys):
    out = runs_eval
    pooled_csv = list(csv.DictReader((out / "rpe_boxes.csv").open()))  # drawn from the pooled raw pairs
    again = tmp_path / "again"
    assert main(["evaluate", "--metrics", str(out / "metrics.json"), "--out", str(again)]) == 0
    redrawn = list(csv.DictReader((again / "rpe_boxes.csv").open()))  # drawn from metrics.json statistics
    assert len(redrawn) == len(pooled_csv) == 3 * 3  # ekf/causal, isam2/causal, isam2/smoothed x 3 lengths
    for a, b in zip(sorted(pooled_csv, key=lambda r: (r["method"], r["length_m"])),
                    sorted(redrawn, key=lambda r: (r["method"], r["length_m"]))):
        assert a["method"] == b["method"] and a["length_m"] == b["length_m"]
        for k in ("p5", "p25", "median", "p75", "p95"):
            assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-5)
    assert (again / "smoothing_gain.png").is_file() and (again / "per_flight.md").is_file()
    assert (again / "report.html").is_file()
    capsys.readouterr()


def _err(capsys):
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    return err


def test_bad_figure_options_are_one_line(tmp_path, runs_eval, capsys):
    m = str(runs_eval / "metrics.json")
    assert main(["evaluate", "--metrics", m, "--methods", "nothing*", "--out", str(tmp_path / "o")]) == 1
    assert "matches no method" in _err(capsys)
    assert main(["evaluate", "--metrics", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")]) == 1
    assert "not found" in _err(capsys)
    (tmp_path / "x.json").write_text("[1, 2]")
    assert main(["evaluate", "--metrics", str(tmp_path / "x.json"), "--out", str(tmp_path / "o")]) == 1
    assert "no 'methods'" in _err(capsys)
    assert main(["evaluate", "--metrics", m, "--table-lengths", "abc", "--out", str(tmp_path / "o")]) == 1
    assert "--lengths" in _err(capsys)


def test_update_events_read_late_measurements(tmp_path):
    from types import SimpleNamespace

    from aeromap_fg.evaluation.events import update_events
    from aeromap_fg.stages.fuse import update_record

    est = SimpleNamespace(events=[{"t_capture": 1.0, "outcome": "accepted"}, {"t_capture": 2.0, "outcome": "rejected"},
                                  {"t_capture": 3.0, "outcome": "dropped_late"}, {"t_capture": 4.0, "outcome": "accepted"},
                                  {"t_capture": 5.0, "outcome": "before_start"}])
    record = update_record(est)
    assert record == {"accepted": [1.0, 4.0], "rejected": [2.0], "late": [3.0]}
    (tmp_path / "stats.json").write_text(json.dumps({"dropped_late": 1, "updates": record}))
    ev = update_events(tmp_path / "stats.json")
    assert ev["accepted"].tolist() == [1.0, 4.0] and ev["rejected"].tolist() == [2.0] and ev["late"].tolist() == [3.0]
    # an older file: no late list; a count under the same name is not a list of times
    (tmp_path / "old.json").write_text(json.dumps({"accepted": [{"t": 1.5}], "rejected": [], "dropped_late": 4}))
    ev = update_events(tmp_path / "old.json")
    assert ev["accepted"].tolist() == [1.5] and ev["late"].size == 0
    assert update_events(tmp_path / "missing.json") is None


def test_cli_import_leaves_matplotlib_unloaded():
    """``aeromap-fg evaluate --help`` stays instant: the figure code is imported on use only."""
    import subprocess
    import sys

    code = ("import sys, aeromap_fg.cli, aeromap_fg.cli.evaluate, aeromap_fg.evaluation.style; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_method_filter_over_flights_that_lack_some_methods(tmp_path):
    root = tmp_path / "runs"
    for k, (name, ests) in enumerate((("f1", ("ekf",)), ("f2", ("ekf", "isam2")))):
        gt = flight(500, seed=k)
        write_tum(tmp_path / "data" / name / "gt.tum", gt.timestamps, gt.poses)
        for est in ests:
            d = root / name / est
            d.mkdir(parents=True)
            c = perturbed(gt, 1.0, walk=True, seed=k + 5)
            write_tum(d / "causal.tum", c.timestamps, c.poses)
            (d / "run.json").write_text(json.dumps({"estimator": est, "flight": name,
                                                    "gt": str(tmp_path / "data" / name / "gt.tum")}))
    out = tmp_path / "ev"
    assert main(["evaluate", "--runs", str(root), "--lengths", "100,200", "--methods", "isam2/*", "--out", str(out)]) == 0
    assert {r["method"] for r in csv.DictReader((out / "rpe_boxes.csv").open())} == {"isam2/causal"}
    assert (out / "flights" / "f1" / "table.md").is_file() and not (out / "flights" / "f1" / "rpe_boxes.png").exists()
    assert (out / "flights" / "f2" / "rpe_boxes.png").is_file()
