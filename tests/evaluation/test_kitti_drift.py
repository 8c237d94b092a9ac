"""KITTI devkit drift on hand-made trajectories whose drift is known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aeromap_fg.evaluation import KITTI_LENGTHS, kitti_drift
from aeromap_fg.evaluation.kitti_drift import kitti_segment_errors


def _line(n: int, h: float) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = np.arange(n) * h
    return poses


def _segments(n: int, h: float, step: int = 10):
    """Devkit segments on a straight line of step h: (length, actual length) per segment."""
    segs = []
    for first in range(0, n, step):
        for L in KITTI_LENGTHS:
            # last = first frame whose distance exceeds dist[first] + L (strictly)
            last = first + int(np.floor(L / h + 1e-9)) + 1
            if last < n:
                segs.append((L, (last - first) * h))
    return segs


def test_scale_drift_of_two_percent():
    n, h = 4000, 0.5
    gt = _line(n, h)
    est = gt.copy()
    est[:, :3, 3] *= 1.02
    d, reason = kitti_drift(gt, est)
    segs = _segments(n, h)
    expected = 100 * np.mean([0.02 * actual / L for L, actual in segs])
    assert reason is None and d["n_segments"] == len(segs)
    assert d["t_err_pct"] == pytest.approx(expected, rel=1e-9)
    assert d["t_err_pct"] == pytest.approx(2.0, abs=0.01)
    assert d["r_err_deg_per_100m"] == pytest.approx(0.0, abs=1e-6)


def test_heading_drift_of_one_degree_per_100m():
    n, h = 4000, 0.5
    k = np.radians(1.0) / 100.0  # rad per metre
    gt = _line(n, h)
    est = gt.copy()
    s = np.arange(n) * h
    est[:, :3, :3] = Rotation.from_rotvec(np.outer(k * s, [0, 0, 1])).as_matrix()
    d, _ = kitti_drift(gt, est)
    segs = _segments(n, h)
    expected = np.degrees(1.0) * 100 * np.mean([k * actual / L for L, actual in segs])
    assert d["r_err_deg_per_100m"] == pytest.approx(expected, rel=1e-6)
    assert d["r_err_deg_per_100m"] == pytest.approx(1.0, abs=0.01)


def test_integrated_heading_bias_on_a_curvy_path():
    """Odometry with a constant heading bias b (rad/m) integrated along the path: every
    segment of length L rotates by b*L, so the devkit rotation drift is b in deg/100 m."""
    rng = np.random.default_rng(3)
    n, h = 3000, 0.97  # no segment end falls on an exact tie
    yaw = np.cumsum(rng.normal(0, 0.02, n))
    b = np.radians(0.5) / 100.0
    gt = np.tile(np.eye(4), (n, 1, 1))
    est = gt.copy()
    for poses, bias in ((gt, 0.0), (est, b)):
        pos = np.zeros(3)
        for i in range(n):
            psi = yaw[i] + bias * h * i
            poses[i, :3, :3] = Rotation.from_rotvec([0, 0, psi]).as_matrix()
            poses[i, :3, 3] = pos
            pos = pos + h * np.array([np.cos(psi), np.sin(psi), 0.0])
    d, _ = kitti_drift(gt, est)
    per = kitti_segment_errors(gt, est)
    ref = _devkit_literal(gt, est)
    for L, (first, t, r) in per.items():
        rows = [x for x in ref if x[1] == L]
        assert [x[0] for x in rows] == first.tolist()
        np.testing.assert_allclose(t, [x[2] for x in rows], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(r, [x[3] for x in rows], rtol=1e-6, atol=1e-12)
        # by construction: rotation error = b * (actual segment length) / L
        np.testing.assert_allclose(r, [b * x[4] / L for x in rows], rtol=1e-6)
    assert d["r_err_deg_per_100m"] == pytest.approx(0.5, abs=0.01)
    assert d["t_err_pct"] > 0.1  # a heading error bends the path


def _devkit_literal(gt, est, step=10):
    """Line-by-line transcription of calcSequenceErrors() in evaluate_odometry.cpp."""
    dist = [0.0]
    for i in range(1, len(gt)):
        dist.append(dist[-1] + float(np.linalg.norm(gt[i, :3, 3] - gt[i - 1, :3, 3])))
    out = []
    for first in range(0, len(gt), step):
        for L in KITTI_LENGTHS:
            last = next((i for i in range(first, len(dist)) if dist[i] > dist[first] + L), -1)
            if last == -1:
                continue
            dg = np.linalg.inv(gt[first]) @ gt[last]
            dr = np.linalg.inv(est[first]) @ est[last]
            E = np.linalg.inv(dr) @ dg
            a = 0.5 * (np.trace(E[:3, :3]) - 1.0)
            out.append((first, L, np.linalg.norm(E[:3, 3]) / L, np.arccos(max(min(a, 1.0), -1.0)) / L,
                        dist[last] - dist[first]))
    return out


def test_short_trajectory_gives_reason():
    d, reason = kitti_drift(_line(50, 1.0), _line(50, 1.0))
    assert d is None and "shorter" in reason
