"""RPE versus segment length equals evo's (CLI and library), and the fast pair search equals evo's."""

from __future__ import annotations

import subprocess
import shutil

import numpy as np
import pytest

from aeromap_fg.evaluation import evaluate, load_trajectory, rpe_pairs
from aeromap_fg.evaluation.metrics import accumulated_distances, rpe_at_length
from tests.conftest import shared_path
from tests.evaluation.helpers import flight, perturbed


def _evo_rpe(ref, est, delta, align=False, pairs_from_reference=True):
    from evo.core import metrics
    from evo.main_rpe import rpe

    return rpe(ref, est, metrics.PoseRelation.translation_part, delta=delta, delta_unit=metrics.Unit.meters,
               all_pairs=True, pairs_from_reference=pairs_from_reference, align=align)


@pytest.mark.parametrize("align,pairs_from", [("none", "reference"), ("se3", "estimate")])
def test_rpe_equals_evo_library_on_kitti(align, pairs_from):
    """The very function evo_rpe calls (evo.main_rpe.rpe), at several lengths."""
    from evo.tools import file_interface

    gt_f, est_f = shared_path("trajectories", "KITTI_00_gt.txt"), shared_path("trajectories", "KITTI_00_ORB.txt")
    gt, est = load_trajectory(gt_f, "kitti"), load_trajectory(est_f, "kitti")
    lengths = (100.0, 1500.0)
    ours = evaluate(gt, {"orb": est}, align=align, lengths=lengths, pairs_from=pairs_from)["orb"]["rpe"]
    for length in lengths:
        ref = file_interface.read_kitti_poses_file(str(gt_f))
        e = file_interface.read_kitti_poses_file(str(est_f))
        res = _evo_rpe(ref, e, length, align=(align == "se3"), pairs_from_reference=(pairs_from == "reference"))
        mine = ours[f"{length:g}"]
        assert mine["n"] == res.np_arrays["error_array"].size
        for key in ("rmse", "mean", "median", "std", "min", "max"):
            assert mine[key] == pytest.approx(res.stats[key], rel=1e-9), (length, key)


def test_rpe_equals_evo_rpe_cli(tmp_path):
    """Run the installed evo_rpe console script with --save_results and compare."""
    exe = shutil.which("evo_rpe")
    if exe is None:
        pytest.skip("evo_rpe console script not on PATH")
    from evo.tools import file_interface

    gt_f, est_f = shared_path("trajectories", "KITTI_00_gt.txt"), shared_path("trajectories", "KITTI_00_ORB.txt")
    res_file = tmp_path / "rpe200.zip"
    subprocess.run([exe, "kitti", str(gt_f), str(est_f), "-a", "--delta", "200", "--delta_unit", "m", "--all_pairs",
                    "--pairs_from_reference", "--save_results", str(res_file), "--no_warnings", "--silent"],
                   check=True, cwd=tmp_path, timeout=120)
    res = file_interface.load_res_file(str(res_file))
    gt, est = load_trajectory(gt_f, "kitti"), load_trajectory(est_f, "kitti")
    mine = evaluate(gt, {"orb": est}, align="se3", lengths=(200.0,))["orb"]["rpe"]["200"]
    assert mine["n"] == res.np_arrays["error_array"].size
    for key in ("rmse", "mean", "median", "max"):
        assert mine[key] == pytest.approx(res.stats[key], rel=1e-9)


def _evo_pairs(d, delta, tol):
    from evo.core import filters

    poses = [np.eye(4) for _ in d]
    for p, x in zip(poses, np.concatenate([[0.0], np.cumsum(np.diff(d))])):
        p[0, 3] = x
    return filters.filter_pairs_by_path(poses, delta, tol, all_pairs=True)


@pytest.mark.parametrize("seed", range(6))
def test_fast_pair_search_equals_evo(seed):
    """Including stationary stretches (repeated distances) and exact ties."""
    rng = np.random.default_rng(seed)
    steps = rng.choice([0.0, 0.5, 1.0, 1.5, rng.uniform(0, 3)], size=600, p=[0.2, 0.2, 0.3, 0.1, 0.2])
    d = np.concatenate([[0.0], np.cumsum(steps)])
    for delta in (3.0, 10.0, 50.0, 2000.0):
        for tol in (0.0, 0.1 * delta, 0.5):
            # Positions on a line give evo exactly these cumulative distances.
            evo_pairs = _evo_pairs(d, delta, tol)
            i, j = rpe_pairs(accumulated_distances(np.column_stack([d, 0 * d, 0 * d])), delta, tol)
            assert list(zip(i.tolist(), j.tolist())) == evo_pairs, (seed, delta, tol)


def test_length_longer_than_trajectory_gives_none_with_reason():
    gt = flight(300, speed=10.0)  # about 3 km
    est = perturbed(gt, 1.0)
    r = evaluate(gt, {"e": est}, lengths=(100.0, 1000.0, 5000.0))["e"]
    assert r["rpe"]["100"]["n"] > 100 and r["rpe"]["1000"]["n"] > 10
    assert r["rpe"]["5000"] is None
    assert "exceeds" in r["rpe_notes"]["5000"]


def test_rpe_of_random_walk_matches_theory():
    """Position random walk, sigma per axis and step: the relative error after k steps
    is sigma*sqrt(k)*chi_3, whose mean is sigma*sqrt(k)*2*sqrt(2/pi)."""
    gt = flight(3000, speed=10.0)
    sigma = 0.5
    est = perturbed(gt, sigma, walk=True, seed=4)
    r = evaluate(gt, {"e": est}, lengths=(100.0, 400.0))["e"]["rpe"]
    chi3_mean = 2.0 * np.sqrt(2.0 / np.pi)
    assert r["100"]["mean"] == pytest.approx(sigma * np.sqrt(10) * chi3_mean, rel=0.1)
    assert r["400"]["mean"] == pytest.approx(sigma * np.sqrt(40) * chi3_mean, rel=0.2)


def test_rpe_zero_for_perfect_estimate():
    gt = flight(500)
    stats, reason, errs = rpe_at_length(gt.poses, gt.poses.copy(), 200.0)
    assert reason is None and stats["max"] < 1e-9 and errs.size == stats["n"]
