"""``aeromap-fg evaluate``: round trips (files in, metrics/tables/plots out), run trees, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aeromap_fg.cli import main
from aeromap_fg.evaluation import write_covariances
from aeromap_fg.evaluation.loading import read_kitti
from aeromap_fg.io.trajectory import read_tum, write_tum
from tests.evaluation.helpers import flight, perturbed

PLOTS = ("rpe_vs_length", "trajectories", "altitude", "error_vs_distance")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("traj")
    gt = flight(1200, speed=10.0)
    write_tum(d / "gt.tum", gt.timestamps, gt.poses)
    a, b = perturbed(gt, 1.0, walk=True, seed=5), perturbed(gt, 3.0, seed=6)
    write_tum(d / "a.tum", a.timestamps, a.poses)
    write_tum(d / "b.tum", b.timestamps, b.poses)
    return d, gt


def test_gt_est_round_trip(tmp_path, files, capsys):
    d, gt = files
    out = tmp_path / "ev"
    (tmp_path / "stats.json").write_text(json.dumps({"updates": {"accepted": gt.timestamps[::30].tolist(),
                                                                 "rejected": gt.timestamps[7::90].tolist()}}))
    rc = main(["evaluate", "--gt", str(d / "gt.tum"), "--est", f"walk={d / 'a.tum'}", f"noisy={d / 'b.tum'}",
               "--lengths", "100,500,20000", "--success-m", "5", "--updates", f"walk={tmp_path / 'stats.json'}",
               "--out", str(out)])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["methods"]) == {"walk", "noisy"}
    noisy = m["methods"]["noisy"]
    # white noise, 3 m per axis: 3D error ~ 3 * chi_3 (mean 4.79 m)
    assert noisy["ape"]["mean"] == pytest.approx(3 * 2 * np.sqrt(2 / np.pi), rel=0.05)
    assert 0.2 < noisy["success_rate"] < 0.8 and noisy["ape_successful"]["max"] < 5
    assert noisy["rpe"]["20000"] is None and "exceeds" in noisy["rpe_notes"]["20000"]
    assert set(noisy["rpe"]["500"]) >= {"rmse", "mean", "median", "p95", "max", "n"}
    table = (out / "table.md").read_text()
    assert "| walk |" in table and "| noisy |" in table and "RPE@500 m" in table
    assert (out / "table.csv").read_text().splitlines()[0].startswith("method,n,success_pct")
    assert len(json.loads((out / "table.json").read_text())) == 2
    for stem in PLOTS:
        assert (out / f"{stem}.png").stat().st_size > 10_000 and (out / f"{stem}.pdf").stat().st_size > 3_000
    assert "walk" in capsys.readouterr().out


def test_kitti_format_with_covariances(tmp_path, files):
    d, gt = files
    kitti = tmp_path / "gt.txt"
    np.savetxt(kitti, gt.poses[:, :3, :].reshape(-1, 12))
    est = read_tum(d / "b.tum")
    np.savetxt(tmp_path / "est.txt", est.poses[:, :3, :].reshape(-1, 12))
    assert np.allclose(read_kitti(kitti).poses, gt.poses)
    cov = np.repeat(np.diag([1e-6, 1e-6, 1e-6, 9.0, 9.0, 9.0])[None], len(est), axis=0)
    write_covariances(tmp_path / "cov.csv", np.arange(len(est), dtype=float), cov)
    out = tmp_path / "ev"
    assert main(["evaluate", "--gt", str(kitti), "--est", f"b={tmp_path / 'est.txt'}", "--format", "kitti",
                 "--cov", f"b={tmp_path / 'cov.csv'}", "--out", str(out), "--no-plots"]) == 0
    m = json.loads((out / "metrics.json").read_text())["methods"]["b"]
    assert m["n_matched"] == len(gt)
    assert m["nees"]["position_mean"] == pytest.approx(3.0, rel=0.1)


def _run_dir(root, flight_name, estimator, gt_rel, causal, smoothed=None, updates=None):
    d = root / flight_name / estimator
    d.mkdir(parents=True)
    write_tum(d / "causal.tum", causal.timestamps, causal.poses)
    if smoothed is not None:
        write_tum(d / "smoothed.tum", smoothed.timestamps, smoothed.poses)
    (d / "config.yaml").write_text("estimator: %s\n" % estimator)
    (d / "stats.json").write_text(json.dumps(updates or {}))
    (d / "run.json").write_text(json.dumps({"estimator": estimator, "flight": flight_name, "gt": gt_rel}))
    return d


def test_runs_tree_aggregates_flights(tmp_path):
    root = tmp_path / "runs"
    n_poses = {}
    for k, name in enumerate(["flightA", "flightB"]):
        gt = flight(900 + 300 * k, seed=k)
        n_poses[name] = len(gt)
        gdir = tmp_path / "data" / name
        write_tum(gdir / "gt.tum", gt.timestamps, gt.poses)
        ekf = perturbed(gt, 2.0, walk=True, seed=10 + k)
        # a filter: smoothed output identical to the causal one -> shown once
        _run_dir(root, name, "ekf", str(gdir / "gt.tum"), ekf, ekf,
                 updates={"accepted": gt.timestamps[::20].tolist(), "rejected": [{"t": float(gt.timestamps[5])}]})
        rd = _run_dir(root, name, "isam2", f"../../../data/{name}/gt.tum", perturbed(gt, 2.0, walk=True, seed=20 + k),
                      perturbed(gt, 0.5, walk=True, seed=30 + k))
        write_covariances(rd / "smoothed_cov.csv", gt.timestamps,
                          np.repeat(np.diag([1e-6, 1e-6, 1e-6, 100.0, 100.0, 100.0])[None], len(gt), axis=0))
    # a run without ground truth is skipped
    nogt = root / "nogt"
    nogt.mkdir()
    write_tum(nogt / "causal.tum", gt.timestamps, gt.poses)
    (nogt / "run.json").write_text(json.dumps({"estimator": "ekf", "flight": None, "gt": None}))
    out = tmp_path / "ev"
    assert main(["evaluate", "--runs", str(root), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["flights"]) == {"flightA", "flightB"}
    assert set(m["methods"]) == {"ekf/causal", "isam2/causal", "isam2/smoothed"}
    pooled = m["methods"]["isam2/smoothed"]
    assert pooled["n_flights"] == 2 and pooled["n_matched"] == sum(n_poses.values())
    per = [m["flights"][f]["isam2/smoothed"] for f in ("flightA", "flightB")]
    expected_mean = sum(p["ape"]["mean"] * p["n_matched"] for p in per) / pooled["n_matched"]
    assert pooled["ape"]["mean"] == pytest.approx(expected_mean, rel=1e-9)
    assert pooled["rpe"]["100"]["n"] == sum(p["rpe"]["100"]["n"] for p in per)
    assert m["methods"]["isam2/smoothed"]["ape"]["mean"] < m["methods"]["isam2/causal"]["ape"]["mean"]
    assert "| isam2/smoothed |" in (out / "table.md").read_text()
    assert pooled["nees"]["n"] == pooled["n_matched"] and pooled["nees"]["position_mean"] > 0
    assert m["methods"]["isam2/causal"]["nees"] is None
    rows = json.loads((out / "per_flight.json").read_text())
    assert len(rows) == 6 and {r["flight"] for r in rows} == {"flightA", "flightB"}
    assert (out / "rpe_vs_length.png").stat().st_size > 15_000 and (out / "rpe_vs_length.pdf").is_file()
    assert (out / "flights" / "flightA" / "error_vs_distance.png").is_file()


def _err(capsys):
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    return err


@pytest.mark.parametrize("args,message", [
    (["--est", "a=MISSING.tum"], "not found"),
    (["--est", "a.tum"], "NAME=PATH"),
    (["--est", "=a.tum"], "NAME=PATH"),
    (["--est", "a=A", "--format", "rosbag"], "unknown --format"),
    (["--est", "a=A", "--align", "affine"], "unknown --align"),
    (["--est", "a=A", "--lengths", "100,x"], "--lengths"),
    (["--est", "a=A", "--lengths", "-5"], "--lengths"),
    (["--est", "a=A", "--updates", "b=A"], "--updates names no --est"),
    ([], "at least one --est"),
])
def test_bad_input_is_one_line(tmp_path, files, capsys, args, message):
    d, _ = files
    args = [a.replace("=A", f"={d / 'a.tum'}") for a in args]
    rc = main(["evaluate", "--gt", str(d / "gt.tum"), *args, "--out", str(tmp_path / "o")])
    assert rc == 1
    assert message in _err(capsys)


def test_no_overlapping_timestamps(tmp_path, files, capsys):
    d, gt = files
    write_tum(tmp_path / "late.tum", gt.timestamps + 1e6, gt.poses)
    assert main(["evaluate", "--gt", str(d / "gt.tum"), "--est", f"late={tmp_path / 'late.tum'}",
                 "--out", str(tmp_path / "o")]) == 1
    assert "no timestamps within" in _err(capsys)


def test_bad_runs_dirs(tmp_path, capsys):
    assert main(["evaluate", "--runs", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 1
    assert "not found" in _err(capsys)
    (tmp_path / "empty").mkdir()
    assert main(["evaluate", "--runs", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 1
    assert "no run directory" in _err(capsys)
    bad = tmp_path / "bad" / "r"
    bad.mkdir(parents=True)
    (bad / "run.json").write_text("{not json")
    assert main(["evaluate", "--runs", str(tmp_path / "bad"), "--out", str(tmp_path / "o")]) == 1
    assert "not valid JSON" in _err(capsys)


def test_site_background_from_a_real_site_directory(tmp_path, capsys):
    site_mod = pytest.importorskip("aeromap_fg.site")
    import matplotlib.image as mpimg

    grid = site_mod.MapGrid(width=400, height=400, gsd_m=1.0, e_min=-200.0, n_max=200.0)
    yy, xx = np.mgrid[0:400, 0:400]
    sat = np.stack([(xx * 0.6) % 256, (yy * 0.6) % 256, ((xx + yy) // 8 % 2) * 200], axis=-1).astype(np.uint8)
    site_dir = site_mod.write_site(tmp_path / "site", name="syn", frame=site_mod.SiteFrame(47.0, 8.0, 400.0),
                                   grid=grid, satellite=sat, dem=np.full((400, 400), 400.0, np.float32),
                                   buildings=np.zeros((400, 400), bool), provenance={"satellite": {"source": "test"}})
    a = np.linspace(0, 2 * np.pi, 400)
    gt = np.tile(np.eye(4), (400, 1, 1))
    gt[:, 0, 3], gt[:, 1, 3], gt[:, 2, 3] = 120 * np.cos(a), 120 * np.sin(a), 500.0
    t = np.arange(400.0)
    write_tum(tmp_path / "gt.tum", t, gt)
    est = gt.copy()
    est[:, :3, 3] += np.random.default_rng(0).normal(0, 3.0, (400, 3))
    write_tum(tmp_path / "est.tum", t, est)
    outs = {}
    for tag, extra in (("site", ["--site", str(site_dir)]), ("plain", [])):
        out = tmp_path / f"ev_{tag}"
        assert main(["evaluate", "--gt", str(tmp_path / "gt.tum"), "--est", f"e={tmp_path / 'est.tum'}",
                     "--lengths", "100,200", "--out", str(out), *extra]) == 0, capsys.readouterr().err
        outs[tag] = mpimg.imread(out / "trajectories.png")[..., :3]
    # the checkerboard/gradient background is drawn: far more colour variation than a white plot
    assert outs["site"].std() > 1.5 * outs["plain"].std()
