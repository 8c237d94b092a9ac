"""Offline driver: replay odometry and pose measurements in arrival order through an estimator."""

from __future__ import annotations

import gc
import time
import tracemalloc
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from tqdm import tqdm

from aeromap_fg.backend.base import TIME_TOL, Estimator, OdometryBlock, valid_as_given
from aeromap_fg.backend.consistency import nees_summary
from aeromap_fg.errors import InputError
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement


@dataclass
class FuseResult:
    """Causal and smoothed trajectories at the odometry times, and the run's statistics."""

    causal: Trajectory
    smoothed: Trajectory
    stats: dict = field(default_factory=dict)


def event_order(measurements: Sequence[PoseMeasurement], odometry_steps: Sequence[OdometryStep] | OdometryBlock) -> list[tuple[float, int, int]]:
    """Events (time, kind, index) sorted by arrival; kind 0 = odometry (first at ties), 1 = pose.

    A pose is processed at ``max(arrival, capture)``; the estimator itself holds one
    captured after the newest odometry until the odometry reaches it.
    """
    t, kind, idx = _event_arrays(measurements, _odometry_times(odometry_steps))
    return list(zip(t.tolist(), kind.tolist(), idx.tolist()))


def _odometry_times(odometry_steps) -> np.ndarray:
    if isinstance(odometry_steps, OdometryBlock):
        return odometry_steps.t_to
    return np.fromiter((s.t_to for s in odometry_steps), float, len(odometry_steps))


def _event_arrays(measurements, t_odo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``event_order`` as arrays (time, kind, index), sorted by (time, kind, index)."""
    ok = [i for i, m in enumerate(measurements) if m.status == "ok"]
    t_m = np.fromiter((max(measurements[i].arrival, measurements[i].t_capture) for i in ok), float, len(ok))
    t = np.r_[np.asarray(t_odo, dtype=float), t_m]
    kind = np.r_[np.zeros(len(t_odo), dtype=np.int64), np.ones(len(ok), dtype=np.int64)]
    idx = np.r_[np.arange(len(t_odo), dtype=np.int64), np.asarray(ok, dtype=np.int64)]
    order = np.lexsort((idx, kind, t))
    return t[order], kind[order], idx[order]


def fuse(measurements: Sequence[PoseMeasurement], odometry_steps: Sequence[OdometryStep] | OdometryBlock,
         estimator: Estimator, initial: Estimate, gt: Trajectory | None = None, progress: bool = False,
         track_memory: bool = False) -> FuseResult:
    """Run ``estimator`` over the inputs; ``gt`` (optional) adds NEES / ANEES to the stats.

    ``odometry_steps``: ``OdometryStep``s, or the same as one ``OdometryBlock`` of arrays
    (what a reader of a long flight hands over without building a step object per row)."""
    if not len(odometry_steps):
        raise InputError("no odometry steps to fuse")
    t_first = float(odometry_steps.t_from[0]) if isinstance(odometry_steps, OdometryBlock) else odometry_steps[0].t_from
    if abs(t_first - initial.t) > TIME_TOL * max(1.0, abs(initial.t)):
        raise InputError(f"initial estimate at t={initial.t} but the odometry starts at t={t_first}")
    if track_memory:
        tracemalloc.start()
    t0 = time.perf_counter()
    estimator.reserve(len(odometry_steps))
    estimator.initialize(initial)
    # the inputs are long-lived: keep them out of the cyclic GC's full collections, whose
    # pauses otherwise grow with the flight (hundreds of ms at 240k odometry steps)
    gc.collect()
    gc.freeze()
    try:
        _replay(measurements, odometry_steps, estimator, progress)
    finally:
        gc.unfreeze()
    estimator.finish()
    # the finished estimator's record is the result: no copy of it (a long flight's poses)
    causal = estimator.trajectory("causal", copy=False)
    smoothed = estimator.trajectory("smoothed", copy=False)
    wall = time.perf_counter() - t0
    stats = estimator.stats()
    stats["wall_s"] = wall
    if track_memory:
        stats["peak_python_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    if gt is not None:
        stats["nees"] = consistency_stats(estimator, causal, smoothed, gt)
    return FuseResult(causal, smoothed, stats)


def _as_block(odometry_steps) -> OdometryBlock | None:
    """The odometry as one block of arrays; None if a step is malformed (shapes)."""
    if isinstance(odometry_steps, OdometryBlock):
        return odometry_steps
    n = len(odometry_steps)
    t_from = np.fromiter((s.t_from for s in odometry_steps), float, n)
    t_to = np.fromiter((s.t_to for s in odometry_steps), float, n)
    try:
        T = np.asarray([s.T_from_to for s in odometry_steps], dtype=float)
        cov = np.asarray([s.cov_xi for s in odometry_steps], dtype=float)
    except ValueError:  # ragged: some step is not 4x4 / 6x6
        return None
    if T.shape != (n, 4, 4) or cov.shape != (n, 6, 6):
        return None
    return OdometryBlock(t_from, t_to, T, cov, copy=False)  # fresh arrays: validation may normalise them


def _replay(measurements, odometry_steps, estimator: Estimator, progress: bool) -> None:
    """Runs of odometry between two measurement arrivals go to the estimator as one
    ``OdometryBlock`` (validated and composed as arrays); measurements one by one."""
    block = _as_block(odometry_steps)
    def where(j: int) -> str:
        t = block.t_to[j] if block is not None else odometry_steps[j].t_to
        return f"odometry step {j} (t_to={t})"

    _, kinds, idx = _event_arrays(measurements, _odometry_times(odometry_steps))
    if block is None:  # a malformed step: one by one, for its message
        for kind, i in zip(kinds.tolist(), idx.tolist()):
            if kind == 0:
                estimator.add_odometry(odometry_steps[i], where=where(i))
            else:
                estimator.add_pose(measurements[i], where=f"measurement {i} (t_capture={measurements[i].t_capture})")
        return
    # the measurements' checks as arrays too: those add_pose would take unchanged skip them
    # (only where add_pose is the base class's: an estimator that overrides it gets every call)
    if type(estimator).add_pose is Estimator.add_pose:
        as_given = valid_as_given(measurements)
    else:
        as_given = np.zeros(len(measurements), dtype=bool)
    t_from, t_to = block.t_from, block.t_to
    # validate the whole run once (as arrays); each block then only checks that it continues
    checked = block.valid(float(t_from[0]))
    T, cov = block.T, block.cov  # (normalised in place by valid)
    if checked:  # the blocks below are slices of these: the timeline keeps them in place
        estimator.adopt_odometry(T, cov)
    bar = tqdm(total=len(kinds), disable=not progress, desc=f"fuse {estimator.name}", unit="ev", mininterval=1.0)
    # runs of odometry events: [starts[r], ends[r]) in event order (odometry events are in index order)
    is_odo = kinds == 0
    edges = np.flatnonzero(np.diff(np.r_[0, is_odo.astype(np.int8), 0]))
    runs = iter(zip(edges[0::2].tolist(), edges[1::2].tolist()))
    next_run = next(runs, None)
    e = 0
    n_events = len(kinds)
    while e < n_events:
        if next_run is not None and e == next_run[0]:
            f = next_run[1]
            a, b = int(idx[e]), int(idx[f - 1]) + 1
            estimator.add_odometry_block(OdometryBlock(
                t_from[a:b], t_to[a:b], T[a:b], cov[a:b], lambda j, a=a: where(a + j),
                checked_after=(float(t_to[a - 1]) if a else float(t_from[0])) if checked else None))
            bar.update(f - e)
            e = f
            next_run = next(runs, None)
            continue
        i = int(idx[e])
        m = measurements[i]
        if as_given[i]:
            estimator.add_checked_pose(m)
        else:
            estimator.add_pose(m, where=f"measurement {i} (t_capture={m.t_capture})")
        e += 1
        bar.update(1)
    bar.close()


def consistency_stats(estimator: Estimator, causal: Trajectory, smoothed: Trajectory, gt: Trajectory) -> dict:
    """NEES of the causal output (and the smoothed one where covariances exist)."""
    out = {}
    t, P = estimator.causal_covariances()
    idx = np.searchsorted(causal.timestamps, t)
    out["causal"] = nees_summary(t, causal.poses[idx], P, gt)
    sm = estimator.smoothed_covariances()
    if sm is not None:
        ts, Ps = sm
        idx = np.searchsorted(smoothed.timestamps, ts)
        out["smoothed"] = nees_summary(ts, smoothed.poses[idx], Ps, gt)
    else:
        out["smoothed"] = None
    return out
