"""KITTI odometry drift, as defined by the KITTI devkit's ``evaluate_odometry.cpp``.

evo has no such metric; this is a transcription of the devkit's definition:

* ``dist`` = travelled ground-truth distance up to each frame;
* segments start at every ``step``-th frame (10) for each length in 100, 200, ..., 800 m;
  the last frame is the first one whose distance exceeds ``dist[first] + length``
  (strictly), segments running past the end are dropped;
* ``E = (P_first^-1 P_last)^-1 (Q_first^-1 Q_last)`` (estimate P, ground truth Q);
  translation error ``|t(E)| / length``, rotation error ``acos((trace(R(E)) - 1) / 2) / length``;
* the sequence's drift is the mean over all segments, reported as translation % and
  rotation degrees per 100 m (the KITTI leaderboard's units).
"""

from __future__ import annotations

import numpy as np

KITTI_LENGTHS = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)


def kitti_segment_errors(gt_poses: np.ndarray, est_poses: np.ndarray, lengths=KITTI_LENGTHS,
                         step: int = 10) -> dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per length: (first frames, translation error per metre, rotation error rad per metre)."""
    gt_poses = np.asarray(gt_poses, dtype=float)
    est_poses = np.asarray(est_poses, dtype=float)
    positions = gt_poses[:, :3, 3]
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))])
    first = np.arange(0, len(gt_poses), step)
    out = {}
    for length in lengths:
        # Devkit: first i >= first_frame with dist[i] > dist[first_frame] + len.
        last = np.searchsorted(dist, dist[first] + length, side="right")
        valid = last < len(dist)
        f, l = first[valid], last[valid]
        if f.size == 0:
            out[float(length)] = (f, np.zeros(0), np.zeros(0))
            continue
        dq = _relative(gt_poses, f, l)
        dp = _relative(est_poses, f, l)
        # E = inv(dp) @ dq
        R_pT = np.transpose(dp[:, :3, :3], (0, 2, 1))
        R_e = R_pT @ dq[:, :3, :3]
        t_e = np.einsum("nab,nb->na", R_pT, dq[:, :3, 3] - dp[:, :3, 3])
        d = np.clip(0.5 * (np.trace(R_e, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
        out[float(length)] = (f, np.linalg.norm(t_e, axis=1) / length, np.arccos(d) / length)
    return out


def _relative(poses: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    R_iT = np.transpose(poses[i, :3, :3], (0, 2, 1))
    rel = np.tile(np.eye(4), (len(i), 1, 1))
    rel[:, :3, :3] = R_iT @ poses[j, :3, :3]
    rel[:, :3, 3] = np.einsum("nab,nb->na", R_iT, poses[j, :3, 3] - poses[i, :3, 3])
    return rel


def kitti_drift(gt_poses: np.ndarray, est_poses: np.ndarray, lengths=KITTI_LENGTHS, step: int = 10) -> tuple[dict | None, str | None]:
    """The devkit's sequence drift: mean translation % and rotation deg/100 m over all segments.

    Returns (result or None, reason when None). ``per_length`` holds the same averages
    for each segment length that had at least one segment.
    """
    per = kitti_segment_errors(gt_poses, est_poses, lengths, step)
    t_all = np.concatenate([v[1] for v in per.values()]) if per else np.zeros(0)
    r_all = np.concatenate([v[2] for v in per.values()]) if per else np.zeros(0)
    if t_all.size == 0:
        return None, f"trajectory shorter than the shortest KITTI segment ({min(lengths):g} m)"
    to_deg100 = np.degrees(1.0) * 100.0
    return {
        "t_err_pct": float(100.0 * np.mean(t_all)),
        "r_err_deg_per_100m": float(to_deg100 * np.mean(r_all)),
        "n_segments": int(t_all.size),
        "step_frames": int(step),
        "per_length": {
            f"{length:g}": {
                "t_err_pct": float(100.0 * np.mean(t)),
                "r_err_deg_per_100m": float(to_deg100 * np.mean(r)),
                "n_segments": int(t.size),
            }
            for length, (_, t, r) in per.items()
            if t.size
        },
    }, None
