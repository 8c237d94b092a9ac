"""Golden numbers: evo's own CLI results on evo's example data (../shared/data/trajectories)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aeromap_fg.cli import main
from aeromap_fg.evaluation import evaluate, load_trajectory
from tests.conftest import shared_path


@pytest.fixture(scope="module")
def kitti():
    gt = load_trajectory(shared_path("trajectories", "KITTI_00_gt.txt"), "kitti")
    est = load_trajectory(shared_path("trajectories", "KITTI_00_ORB.txt"), "kitti")
    return gt, est


def test_kitti_ape_se3_matches_evo_cli(kitti):
    # evo_ape kitti KITTI_00_gt.txt KITTI_00_ORB.txt -a  ->  rmse 1.303450
    gt, est = kitti
    r = evaluate(gt, {"orb": est}, align="se3")["orb"]
    assert r["n_matched"] == 4541
    assert r["ape"]["rmse"] == pytest.approx(1.303450, abs=5e-7)


def test_kitti_ape_sim3_matches_evo_cli(kitti):
    # evo_ape kitti KITTI_00_gt.txt KITTI_00_ORB.txt -as  ->  rmse 0.9377
    gt, est = kitti
    r = evaluate(gt, {"orb": est}, align="sim3")["orb"]
    assert r["ape"]["rmse"] == pytest.approx(0.9377, abs=5e-5)
    assert r["alignment"]["scale"] != 1.0


def test_all_ape_statistics_equal_evo(kitti):
    """Every statistic equals evo's own APE code path (evo.main_ape.ape), for all alignments."""
    from evo.core import metrics
    from evo.main_ape import ape
    from evo.tools import file_interface

    gt, est = kitti
    for align, a, s in (("none", False, False), ("se3", True, False), ("sim3", True, True)):
        ref = file_interface.read_kitti_poses_file(str(shared_path("trajectories", "KITTI_00_gt.txt")))
        e = file_interface.read_kitti_poses_file(str(shared_path("trajectories", "KITTI_00_ORB.txt")))
        res = ape(ref, e, metrics.PoseRelation.translation_part, align=a, correct_scale=s)
        ours = evaluate(gt, {"orb": est}, align=align)["orb"]["ape"]
        for key in ("rmse", "mean", "median", "std", "min", "max", "sse"):
            assert ours[key] == pytest.approx(res.stats[key], rel=1e-9, abs=1e-9), (align, key)
        np.testing.assert_allclose(np.percentile(res.np_arrays["error_array"], 95), ours["p95"], rtol=1e-9)


def test_euroc_ape_matches_evo(tmp_path):
    """EuRoC ground truth + TUM estimate, timestamp association as evo_ape euroc -a."""
    from evo.core import metrics, sync
    from evo.main_ape import ape
    from evo.tools import file_interface

    gt_file = shared_path("trajectories", "V102_groundtruth.csv")
    est_file = shared_path("trajectories", "V102.txt")
    ref = file_interface.read_euroc_csv_trajectory(str(gt_file))
    e = file_interface.read_tum_trajectory_file(str(est_file))
    ref, e = sync.associate_trajectories(ref, e, max_diff=0.01)
    res = ape(ref, e, metrics.PoseRelation.translation_part, align=True)
    gt = load_trajectory(gt_file, "euroc", role="gt")
    est = load_trajectory(est_file, "euroc", role="estimate")
    ours = evaluate(gt, {"v": est}, align="se3", lengths=(1.0, 5.0))["v"]
    assert ours["n_matched"] == ref.num_poses
    assert ours["ape"]["rmse"] == pytest.approx(res.stats["rmse"], rel=1e-9)
    assert ours["ape"]["max"] == pytest.approx(res.stats["max"], rel=1e-9)


def test_cli_writes_golden_numbers(tmp_path, capsys):
    out = tmp_path / "ev"
    rc = main(["evaluate", "--gt", str(shared_path("trajectories", "KITTI_00_gt.txt")),
               "--est", f"orb={shared_path('trajectories', 'KITTI_00_ORB.txt')}", "--format", "kitti",
               "--align", "se3", "--out", str(out), "--no-plots"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["methods"]["orb"]["ape"]["rmse"] == pytest.approx(1.303450, abs=5e-7)
    assert "| orb |" in (out / "table.md").read_text()
    assert "1.303" in capsys.readouterr().out


def test_kitti_drift_of_orb_slam2_matches_published(kitti):
    """ORB-SLAM2 (stereo) on KITTI 00, devkit metric: 0.70 % and 0.25 deg/100 m
    (Mur-Artal & Tardos 2017, Table II); computed here without alignment, as the devkit does."""
    gt, est = kitti
    d = evaluate(gt, {"orb": est}, align="none")["orb"]["kitti_drift"]
    assert d["t_err_pct"] == pytest.approx(0.70, abs=0.005)
    assert d["r_err_deg_per_100m"] == pytest.approx(0.25, abs=0.005)
