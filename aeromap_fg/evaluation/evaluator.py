"""Evaluate estimated trajectories against ground truth: one summary dict per method.

:func:`evaluate_detailed` keeps the per-pose and per-pair arrays that plots and
multi-flight aggregation need; :func:`evaluate` returns only the JSON-ready summaries
(the ``metrics.json`` content, see docs/formats.md, "Evaluation outputs").
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.evaluation.kitti_drift import KITTI_LENGTHS, kitti_drift
from aeromap_fg.evaluation.loading import associate
from aeromap_fg.evaluation.metrics import (
    accumulated_distances,
    apply_similarity,
    nees,
    nees_values,
    rpe_at_length,
    success_statistics,
    umeyama,
)
from aeromap_fg.evaluation.summary import MethodSummary
from aeromap_fg.io.trajectory import Trajectory

DEFAULT_LENGTHS = (100.0, 200.0, 500.0, 1000.0, 1500.0, 2000.0)
ALIGNMENTS = ("none", "se3", "sim3")
#: Below this coverage an estimate's metrics describe only part of the flight: ``evaluate``
#: warns and says so in ``metrics.json`` (``coverage``, ``warnings``); see :func:`coverage`.
MIN_COVERAGE = 0.5

log = logging.getLogger(__name__)


def coverage(gt_timestamps: np.ndarray, associated_gt_ids: np.ndarray) -> float:
    """Share of the reference's time span that the estimate covers, 0..1.

    The span from the first to the last associated reference pose over the reference's
    whole span (1 for a single-pose reference).  One pose of 857 covers 0, so its 100 %
    success rate says nothing about the flight; gaps inside the span are not subtracted
    (an estimate at a lower rate than the reference still covers it)."""
    span = float(gt_timestamps[-1] - gt_timestamps[0])
    if span <= 0:
        return 1.0
    covered = float(gt_timestamps[associated_gt_ids[-1]] - gt_timestamps[associated_gt_ids[0]])
    return min(1.0, covered / span)


def length_key(length: float) -> str:
    """JSON key of a segment length: ``100`` for 100.0, ``12.5`` for 12.5."""
    return f"{float(length):g}"


@dataclass
class MethodEvaluation:
    """Everything computed for one estimate: the summary plus the arrays behind it."""

    name: str
    summary: dict  # MethodSummary.to_dict(): the metrics.json entry
    timestamps: np.ndarray  # of the associated ground-truth poses
    gt_positions: np.ndarray  # (N, 3) associated ground truth
    est_positions: np.ndarray  # (N, 3) associated estimate, after alignment
    errors: np.ndarray  # (N,) 3D error, m
    distance: np.ndarray  # (N,) ground-truth distance flown from the first associated pose, m
    rpe_errors: dict[float, np.ndarray] = field(default_factory=dict)  # length -> translation errors
    nees: np.ndarray | None = None  # (N,) per-pose 6-DoF NEES, NaN where no covariance; None without covariances


def evaluate_detailed(
    gt: Trajectory,
    estimates: dict[str, Trajectory],
    align: str = "none",
    lengths=DEFAULT_LENGTHS,
    success_m: float = 50.0,
    *,
    covariances: dict[str, np.ndarray] | None = None,
    max_diff: float = 0.01,
    rel_tol: float = 0.1,
    pairs_from: str = "reference",
    kitti_step: int = 10,
) -> dict[str, MethodEvaluation]:
    """Evaluate each estimate against ``gt``: ``{method: MethodEvaluation}`` (its ``summary`` is the JSON part).

    Each summary holds ``ape`` (3D error statistics over all associated poses: rmse,
    mean, median, std, min, max, sse, p5..p95, n), ``ape_successful`` (the same over
    poses with error below ``success_m``: the paper's convention), ``success_rate``,
    ``rpe`` (``{"100": stats | None, ...}`` translation RPE at each path length, with a
    reason in ``rpe_notes`` for each None), ``kitti_drift`` and ``nees`` (None without
    covariances). ``align``: ``none`` (default: both live in the map frame), ``se3`` or
    ``sim3`` (Umeyama on the associated positions). Keyword options: ``covariances``
    (``{method: (N_est, 6, 6)}``), ``max_diff`` (association tolerance, s; 0.01 as evo),
    ``rel_tol`` (RPE pair tolerance, 0.1 as evo), ``pairs_from`` (``reference`` or
    ``estimate``), ``kitti_step`` (10).
    """
    if align not in ALIGNMENTS:
        raise InputError(f"unknown alignment {align!r} (choose from {', '.join(ALIGNMENTS)})")
    if not estimates:
        raise InputError("no estimate to evaluate")
    if not success_m > 0:
        raise InputError(f"success threshold must be positive, got {success_m}")
    lengths = [float(x) for x in lengths]
    if any(not x > 0 for x in lengths):
        raise InputError(f"segment lengths must be positive, got {lengths}")
    covariances = covariances or {}
    if not np.all(np.isfinite(gt.poses)):
        raise InputError("ground truth has non-finite poses")
    results = {}
    for name, est in estimates.items():
        if not np.all(np.isfinite(est.poses)):
            raise InputError(f"{name}: non-finite poses")
        assoc = associate(gt, est, max_diff=max_diff, name=name)
        gt_poses = gt.poses[assoc.gt_ids]
        est_poses = est.poses[assoc.est_ids]
        cov = covariances.get(name)
        if cov is not None:
            cov = np.asarray(cov, dtype=float)
            if cov.shape != (len(est), 6, 6):
                raise InputError(f"{name}: covariances must be ({len(est)}, 6, 6), got {cov.shape}")
            cov = cov[assoc.est_ids]
        alignment = None
        if align != "none":
            if len(assoc) < 3:
                raise InputError(f"{name}: {align} alignment needs at least 3 associated poses, got {len(assoc)}")
            R, t, s = umeyama(est_poses[:, :3, 3], gt_poses[:, :3, 3], with_scale=(align == "sim3"))
            est_poses = apply_similarity(est_poses, R, t, s)
            alignment = {"rotation": R.tolist(), "translation": t.tolist(), "scale": s}
            if cov is not None and s != 1.0:
                # A body-frame (right) perturbation is unchanged by a left rigid motion;
                # only the scale stretches its translation part.
                D = np.diag([1, 1, 1, s, s, s])
                cov = D @ cov @ D
        errors = np.linalg.norm(est_poses[:, :3, 3] - gt_poses[:, :3, 3], axis=1)
        gt_dist = accumulated_distances(gt_poses[:, :3, 3])

        rpe, rpe_notes, rpe_errors = {}, {}, {}
        pair_dist = gt_dist if pairs_from == "reference" else accumulated_distances(est_poses[:, :3, 3])
        for length in lengths:
            stats, reason, trans = rpe_at_length(gt_poses, est_poses, length, rel_tol=rel_tol,
                                                 pairs_from=pairs_from, distances=pair_dist)
            rpe[length_key(length)] = stats
            if reason:
                rpe_notes[length_key(length)] = reason
            else:
                rpe_errors[length] = trans

        drift, drift_reason = kitti_drift(gt_poses, est_poses, KITTI_LENGTHS, step=kitti_step)
        nees_stats, nees_reason = (None, "no covariances given") if cov is None else nees(gt_poses, est_poses, cov)
        per_pose_nees = None
        if nees_stats is not None:  # the statistics succeeded, so the solve is not singular
            per_pose_nees = nees_values(gt_poses, est_poses, cov)[0]

        summary = MethodSummary(
            n_gt=int(len(gt)), n_est=int(len(est)), n_matched=int(len(assoc)),
            duration_s=float(gt.timestamps[assoc.gt_ids[-1]] - gt.timestamps[assoc.gt_ids[0]]),
            path_length_m=float(gt_dist[-1]), align=align, alignment=alignment,
            success=success_statistics(errors, success_m), rpe=rpe, rpe_notes=rpe_notes,
            rpe_settings={"pose_relation": "translation_part", "delta_unit": "m", "all_pairs": True,
                          "rel_delta_tol": rel_tol, "pairs_from": pairs_from},
            kitti_drift=drift, nees=nees_stats, coverage=coverage(gt.timestamps, assoc.gt_ids),
            kitti_drift_note=drift_reason or None, nees_note=nees_reason or None,
        )
        if summary.coverage < MIN_COVERAGE:
            warning = (f"covers {100 * summary.coverage:.1f} % of the reference's time span "
                       f"({len(assoc)} of {len(gt)} reference poses associated), under {100 * MIN_COVERAGE:.0f} %: "
                       "its metrics describe only that part of the flight")
            log.warning("%s: %s", name, warning)
            summary.warnings.append(warning)
        results[name] = MethodEvaluation(
            name=name, summary=summary.to_dict(), timestamps=gt.timestamps[assoc.gt_ids],
            gt_positions=gt_poses[:, :3, 3], est_positions=est_poses[:, :3, 3], errors=errors,
            distance=gt_dist, rpe_errors=rpe_errors, nees=per_pose_nees,
        )
    return results


def evaluate(gt: Trajectory, estimates: dict[str, Trajectory], *args, **options) -> dict:
    """Evaluate estimates against ground truth; returns ``{method: summary}`` (the arguments
    and the summary's content: :func:`evaluate_detailed`)."""
    return {name: r.summary for name, r in evaluate_detailed(gt, estimates, *args, **options).items()}
