"""Trajectory error metrics: absolute 3D error, success rate, RPE versus segment length, NEES.

Every number follows evo's definitions (the numbers are tested equal to ``evo_ape`` /
``evo_rpe``):

* APE (translation part): ``|p_est - p_gt|`` per associated pose, after an optional
  SE(3) / Sim(3) Umeyama alignment (evo's ``geometry.umeyama_alignment``; the default is
  no alignment, since estimates and ground truth both live in the site's map frame).
* RPE at a path length ``delta`` (translation part, ``delta_unit = m``, all pairs): for
  every pose ``i`` the pose ``j > i`` whose travelled distance from ``i`` is closest to
  ``delta`` is taken if within ``rel_tol * delta``; the error is the translation of
  ``(Q_i^-1 Q_j)^-1 (P_i^-1 P_j)``. evo's own pair search is a Python loop that is
  quadratic in the number of poses; :func:`rpe_pairs` finds the very same pairs with a
  vectorised search over the cumulative distance.
* NEES: ``xi = Log(T_est^-1 T_gt)`` (right perturbation, GTSAM tangent order
  ``[rx, ry, rz, tx, ty, tz]``) and ``xi^T P^-1 xi``.
"""

from __future__ import annotations

import math

import numpy as np

# Percentiles reported with every error distribution.
PERCENTILES = (5, 25, 75, 95)


def error_statistics(errors: np.ndarray) -> dict | None:
    """evo's statistics (rmse, mean, median, std, min, max, sse) plus p5/p25/p75/p95 and n."""
    errors = np.asarray(errors, dtype=float)
    if errors.size == 0:
        return None
    stats = {
        "n": int(errors.size),
        "rmse": float(math.sqrt(np.mean(errors**2))),
        "mean": float(np.mean(errors)),
        "median": float(np.median(errors)),
        "std": float(np.std(errors)),
        "min": float(np.min(errors)),
        "max": float(np.max(errors)),
        "sse": float(np.sum(errors**2)),
    }
    for q, v in zip(PERCENTILES, np.percentile(errors, PERCENTILES)):
        stats[f"p{q}"] = float(v)
    return stats


def success_statistics(errors: np.ndarray, success_m: float) -> dict:
    """The success block of a summary: threshold, count and rate below it, APE over all and over the successes.

    One place for the keys (and their order) that a flight's summary and a pooled one share.
    """
    ok = errors < success_m
    return {
        "success_m": float(success_m),
        "n_success": int(ok.sum()),
        "success_rate": float(ok.mean()),
        "ape": error_statistics(errors),
        "ape_successful": error_statistics(errors[ok]),
    }


def umeyama(est_positions: np.ndarray, gt_positions: np.ndarray, with_scale: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotation, translation and scale mapping estimate positions onto ground truth (evo's Umeyama)."""
    from evo.core import geometry

    try:
        R, t, s = geometry.umeyama_alignment(est_positions.T, gt_positions.T, with_scale)
    except geometry.GeometryException as exc:
        from aeromap_fg.errors import InputError

        raise InputError(f"alignment impossible: {exc}") from None
    return np.asarray(R), np.asarray(t), float(s)


def apply_similarity(poses: np.ndarray, R: np.ndarray, t: np.ndarray, s: float) -> np.ndarray:
    """Left-apply ``x -> s R x + t`` to poses as evo does (scale translations, then SE(3))."""
    out = np.array(poses, dtype=float, copy=True)
    out[:, :3, :3] = R @ out[:, :3, :3]
    out[:, :3, 3] = (s * out[:, :3, 3]) @ R.T + t
    return out


def accumulated_distances(positions: np.ndarray) -> np.ndarray:
    """Travelled distance from the first position to each one (evo's ``accumulated_distances``)."""
    from evo.core import geometry

    return np.asarray(geometry.accumulated_distances(np.asarray(positions, dtype=float)))


def rpe_pairs(distances: np.ndarray, delta: float, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of evo's ``filter_pairs_by_path(all_pairs=True)``, vectorised.

    evo: for each ``i < n-1`` take ``j = i+1+argmin_k |(d[i+1+k] - d[i]) - delta|`` (first
    index on ties) and keep it when that difference is ``<= tol``. ``d`` is non-decreasing,
    so the minimiser sits next to the insertion point of ``d[i] + delta``; the exact
    expression evo evaluates is re-checked on the neighbours so rounding cannot differ.
    """
    d = np.asarray(distances, dtype=float)
    n = d.size
    if n < 2:
        return np.zeros(0, int), np.zeros(0, int)
    i = np.arange(n - 1)
    k = np.searchsorted(d, d[i] + delta, side="left")
    best_j = np.full(i.shape, -1)
    best_err = np.full(i.shape, np.inf)
    # Candidates around the crossing, in increasing index order so that ties keep the first.
    for shift in (-2, -1, 0, 1):
        c = np.clip(k + shift, 0, n - 1)
        # argmin returns the first index holding the candidate's value among j > i.
        first = np.maximum(np.searchsorted(d, d[c], side="left"), i + 1)
        first = np.minimum(first, n - 1)
        err = np.abs((d[first] - d[i]) - delta)
        better = (err < best_err) | ((err == best_err) & (first < best_j))
        best_err = np.where(better, err, best_err)
        best_j = np.where(better, first, best_j)
    keep = best_err <= tol
    return i[keep], best_j[keep]


def relative_errors(gt_poses: np.ndarray, est_poses: np.ndarray, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) of ``(Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` for each pair."""
    Rq_i, Rp_i = gt_poses[i, :3, :3], est_poses[i, :3, :3]
    dq = np.einsum("nba,nb->na", Rq_i, gt_poses[j, :3, 3] - gt_poses[i, :3, 3])
    dp = np.einsum("nba,nb->na", Rp_i, est_poses[j, :3, 3] - est_poses[i, :3, 3])
    Rq_rel = np.einsum("nba,nbc->nac", Rq_i, gt_poses[j, :3, :3])
    Rp_rel = np.einsum("nba,nbc->nac", Rp_i, est_poses[j, :3, :3])
    # The error's translation is R_Qrel^T (t_Prel - t_Qrel). Applying R_Qrel^T (rather than
    # dropping it as a pure rotation) keeps evo's numbers on files whose rotation
    # matrices are only orthonormal to 1e-7, as KITTI's are.
    trans = np.linalg.norm(np.einsum("nba,nb->na", Rq_rel, dp - dq), axis=1)
    cos = np.clip((np.einsum("nab,nab->n", Rq_rel, Rp_rel) - 1.0) / 2.0, -1.0, 1.0)
    return trans, np.degrees(np.arccos(cos))


def rpe_at_length(gt_poses: np.ndarray, est_poses: np.ndarray, length: float, *, rel_tol: float = 0.1,
                  pairs_from: str = "reference", distances: np.ndarray | None = None) -> tuple[dict | None, str | None, np.ndarray]:
    """RPE (translation, all pairs) at one path length.

    Returns (statistics or None, reason when None, translation errors). ``pairs_from``
    chooses whose travelled distance defines the segments: ``reference`` (ground truth,
    evo's ``--pairs_from_reference``; the default here, since an estimate's jitter
    inflates its own path length) or ``estimate`` (evo's default).
    """
    if pairs_from not in ("reference", "estimate"):
        raise ValueError(f"pairs_from must be 'reference' or 'estimate', not {pairs_from!r}")
    if distances is None:
        source = gt_poses if pairs_from == "reference" else est_poses
        distances = accumulated_distances(source[:, :3, 3])
    total = float(distances[-1]) if len(distances) else 0.0
    empty = np.zeros(0)
    if total < length * (1.0 - rel_tol):
        return None, f"segment length {length:g} m exceeds the trajectory's path length ({total:.1f} m)", empty
    i, j = rpe_pairs(distances, length, rel_tol * length)
    if i.size == 0:
        return None, f"no pose pair {length:g} m (+-{100 * rel_tol:g}%) apart along the path", empty
    trans, rot = relative_errors(gt_poses, est_poses, i, j)
    stats = error_statistics(trans)
    stats["length_m"] = float(length)
    stats["mean_pct"] = 100.0 * stats["mean"] / length
    stats["rot_mean_deg"] = float(np.mean(rot))
    stats["rot_median_deg"] = float(np.median(rot))
    return stats, None, trans


def se3_log(T: np.ndarray) -> np.ndarray:
    """Vectorised ``gtsam.Pose3.Logmap``: (N,4,4) -> (N,6) in ``[rx, ry, rz, tx, ty, tz]``."""
    from scipy.spatial.transform import Rotation

    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    w = Rotation.from_matrix(T[:, :3, :3]).as_rotvec()
    t = T[:, :3, 3]
    theta = np.linalg.norm(w, axis=1)
    u = t.copy()
    big = theta > 1e-10
    if np.any(big):
        axis = w[big] / theta[big, None]
        wt = np.cross(axis, t[big])
        wwt = np.cross(axis, wt)
        half = 0.5 * theta[big]
        u[big] = t[big] - half[:, None] * wt + (1.0 - half / np.tan(half))[:, None] * wwt
    return np.hstack([w, u])


def nees_values(gt_poses: np.ndarray, est_poses: np.ndarray, covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pose 6-DoF and position-only (3-DoF) NEES; NaN where a pose has no finite covariance.

    Raises ``np.linalg.LinAlgError`` on a singular covariance.
    """
    cov = np.asarray(covariances, dtype=float)
    n = len(est_poses)
    eps6, eps3 = np.full(n, np.nan), np.full(n, np.nan)
    ok = np.all(np.isfinite(cov), axis=(1, 2))
    if not np.any(ok):
        return eps6, eps3
    R_e = est_poses[:, :3, :3]
    rel = np.tile(np.eye(4), (n, 1, 1))
    rel[:, :3, :3] = np.einsum("nba,nbc->nac", R_e, gt_poses[:, :3, :3])
    rel[:, :3, 3] = np.einsum("nba,nb->na", R_e, gt_poses[:, :3, 3] - est_poses[:, :3, 3])
    xi = se3_log(rel[ok])
    P = cov[ok]
    eps6[ok] = np.einsum("ni,ni->n", xi, np.linalg.solve(P, xi[:, :, None])[:, :, 0])
    eps3[ok] = np.einsum("ni,ni->n", xi[:, 3:], np.linalg.solve(P[:, 3:, 3:], xi[:, 3:, None])[:, :, 0])
    return eps6, eps3


def nees(gt_poses: np.ndarray, est_poses: np.ndarray, covariances: np.ndarray) -> tuple[dict | None, str | None]:
    """Normalised estimation error squared of poses with 6x6 right-perturbation covariances.

    Returns statistics of the 6-DoF NEES (expected value 6 for a consistent estimator),
    of the position-only NEES (3-DoF, the translation block) and the share of poses inside
    the two-sided 95% chi-square interval.
    """
    from scipy.stats import chi2

    cov = np.asarray(covariances, dtype=float)
    if not np.any(np.all(np.isfinite(cov), axis=(1, 2))):
        return None, "no finite covariances"
    try:
        eps6, eps3 = nees_values(gt_poses, est_poses, cov)
    except np.linalg.LinAlgError:
        return None, "singular covariance"
    ok = np.isfinite(eps6)
    eps6, eps3 = eps6[ok], eps3[ok]
    lo6, hi6 = chi2.ppf([0.025, 0.975], 6)
    return {
        "n": int(eps6.size),
        "mean": float(np.mean(eps6)),
        "median": float(np.median(eps6)),
        "position_mean": float(np.mean(eps3)),
        "position_median": float(np.median(eps3)),
        "within_95": float(np.mean((eps6 >= lo6) & (eps6 <= hi6))),
        "dof": 6,
    }, None
