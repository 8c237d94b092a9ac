"""Benchmark: evaluating a long trajectory (default 50,000 poses) at six RPE lengths.

Target: the full ``aeromap_fg.evaluation.evaluate`` (association, APE, success, RPE at
100..2000 m with all pairs, KITTI drift, NEES) under 10 s. For reference it also times
evo's own all-pairs RPE code path (``evo.core.metrics.RPE``; its pair search loops over
every pose) at the same lengths and checks both give the same numbers.

    OMP_NUM_THREADS=1 python -m aeromap_fg.benchmarks.evaluation [--poses 50000] [--out results/evaluation/evaluation_bench.json] [--skip-evo]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeromap_fg.evaluation import DEFAULT_LENGTHS, evaluate
from aeromap_fg.evaluation.loading import associate
from aeromap_fg.evaluation.metrics import accumulated_distances, rpe_at_length
from aeromap_fg.io.trajectory import Trajectory


def make_flight(n: int, seed: int = 0) -> tuple[Trajectory, Trajectory, np.ndarray]:
    """A 10 Hz, 10 m/s flight (1 m per pose) and a drifting, noisy estimate with covariances."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.1
    yaw = np.cumsum(0.01 * np.sin(2 * np.pi * t / 600.0) + rng.normal(0, 0.002, n))
    pos = np.column_stack([np.cumsum(np.cos(yaw)), np.cumsum(np.sin(yaw)), 300 + 5 * np.sin(t / 30)])
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, :3, :3] = Rotation.from_rotvec(np.outer(yaw, [0, 0, 1])).as_matrix()
    gt[:, :3, 3] = pos
    est = gt.copy()
    est[:, :3, 3] += np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0) + rng.normal(0, 1.0, (n, 3))
    est[:, :3, :3] = est[:, :3, :3] @ Rotation.from_rotvec(rng.normal(0, 0.002, (n, 3))).as_matrix()
    cov = np.repeat(np.diag([1e-5, 1e-5, 1e-5, 4.0, 4.0, 4.0])[None], n, axis=0)
    return Trajectory(t, gt), Trajectory(t.copy(), est), cov


def timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def evo_rpe_all_lengths(gt: Trajectory, est: Trajectory, lengths) -> dict[str, dict]:
    """evo's metric code path, as evo_rpe runs it (pairs from the reference)."""
    from evo.core import metrics
    from evo.core.trajectory import PoseTrajectory3D

    ref = PoseTrajectory3D(poses_se3=list(gt.poses), timestamps=gt.timestamps)
    e = PoseTrajectory3D(poses_se3=list(est.poses), timestamps=est.timestamps)
    out = {}
    for L in lengths:
        m = metrics.RPE(metrics.PoseRelation.translation_part, L, metrics.Unit.meters, 0.1, all_pairs=True,
                        pairs_from_reference=True)
        m.process_data((ref, e))
        out[f"{L:g}"] = m.get_all_statistics() | {"n": int(m.error.size)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=50_000)
    ap.add_argument("--out", default="results/evaluation/evaluation_bench.json")
    ap.add_argument("--skip-evo", action="store_true", help="skip timing evo's own all-pairs RPE")
    args = ap.parse_args(argv)

    gt, est, cov = make_flight(args.poses)
    lengths = DEFAULT_LENGTHS
    rows = []
    _, t_assoc = timed(associate, gt, est)
    rows.append(("association (evo matching_time_indices)", t_assoc))
    d = accumulated_distances(gt.positions)
    t_rpe = 0.0
    for L in lengths:
        _, dt = timed(rpe_at_length, gt.poses, est.poses, L, distances=d)
        t_rpe += dt
    rows.append((f"RPE all pairs, {len(lengths)} lengths (vectorised pairs)", t_rpe))
    res, t_full = timed(evaluate, gt, {"est": est}, covariances={"est": cov})
    rows.append(("evaluate(): full, align none, with NEES", t_full))
    _, t_se3 = timed(evaluate, gt, {"est": est}, align="se3")
    rows.append(("evaluate(): full, align se3", t_se3))
    result = res["est"]

    evo_stats, t_evo, max_rel_diff = None, None, None
    if not args.skip_evo:
        evo_stats, t_evo = timed(evo_rpe_all_lengths, gt, est, lengths)
        rows.append((f"evo metrics.RPE all pairs, {len(lengths)} lengths (reference)", t_evo))
        diffs = []
        for key, ref in evo_stats.items():
            mine = result["rpe"][key]
            assert mine["n"] == ref["n"], (key, mine["n"], ref["n"])
            diffs += [abs(mine[s] - ref[s]) / max(abs(ref[s]), 1e-12) for s in ("rmse", "mean", "median", "max")]
        max_rel_diff = float(max(diffs))

    print(f"evaluation benchmark: {args.poses} poses, {d[-1] / 1000:.1f} km, lengths {', '.join(f'{x:g}' for x in lengths)} m")
    print(f"{'step':<62} {'seconds':>8}")
    for name, sec in rows:
        print(f"{name:<62} {sec:8.3f}")
    print(f"target: evaluate() < 10 s -> {'PASS' if t_full < 10 else 'FAIL'} ({t_full:.2f} s)")
    if max_rel_diff is not None:
        print(f"equal to evo: max relative difference of RPE statistics {max_rel_diff:.2e}; speed-up {t_evo / t_rpe:.0f}x")
    print(f"{'length (m)':>10} {'pairs':>7} {'mean (m)':>9} {'p95 (m)':>8}")
    for key, s in result["rpe"].items():
        print(f"{key:>10} {s['n']:7d} {s['mean']:9.3f} {s['p95']:8.3f}")

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "poses": args.poses, "path_km": float(d[-1] / 1000), "lengths_m": list(lengths),
        "seconds": dict(rows), "target_s": 10.0, "pass": bool(t_full < 10),
        "max_rel_diff_vs_evo": max_rel_diff, "rpe": result["rpe"], "ape": result["ape"],
        "kitti_drift": result["kitti_drift"], "nees": result["nees"],
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine()},
    }, indent=1) + "\n")
    print(f"wrote {out}")
    return 0 if t_full < 10 else 1


if __name__ == "__main__":
    raise SystemExit(main())
