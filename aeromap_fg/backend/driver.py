"""Offline driver: replay odometry and pose measurements in arrival order through an estimator."""

from __future__ import annotations

import gc
import time
import tracemalloc
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from tqdm import tqdm

from aeromap_fg.backend.base import TIME_TOL, Estimator, OdometryBlock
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


def event_order(measurements: Sequence[PoseMeasurement], odometry_steps: Sequence[OdometryStep]) -> list[tuple[float, int, int]]:
    """Events (time, kind, index) sorted by arrival; kind 0 = odometry (first at ties), 1 = pose.

    A pose is processed at ``max(arrival, capture)``; the estimator itself holds one
    captured after the newest odometry until the odometry reaches it.
    """
    events = [(float(s.t_to), 0, i) for i, s in enumerate(odometry_steps)]
    events += [(float(max(m.arrival, m.t_capture)), 1, i) for i, m in enumerate(measurements) if m.status == "ok"]
    events.sort()
    return events


def fuse(measurements: Sequence[PoseMeasurement], odometry_steps: Sequence[OdometryStep], estimator: Estimator,
         initial: Estimate, gt: Trajectory | None = None, progress: bool = False, track_memory: bool = False) -> FuseResult:
    """Run ``estimator`` over the inputs; ``gt`` (optional) adds NEES / ANEES to the stats."""
    if not odometry_steps:
        raise InputError("no odometry steps to fuse")
    if abs(odometry_steps[0].t_from - initial.t) > TIME_TOL * max(1.0, abs(initial.t)):
        raise InputError(f"initial estimate at t={initial.t} but the odometry starts at t={odometry_steps[0].t_from}")
    if track_memory:
        tracemalloc.start()
    t0 = time.perf_counter()
    estimator.reserve(len(odometry_steps))
    estimator.initialize(initial)
    events = event_order(measurements, odometry_steps)
    # the inputs are long-lived: keep them out of the cyclic GC's full collections, whose
    # pauses otherwise grow with the flight (hundreds of ms at 240k odometry steps)
    gc.collect()
    gc.freeze()
    try:
        _replay(events, measurements, odometry_steps, estimator, progress)
    finally:
        gc.unfreeze()
    estimator.finish()
    causal = estimator.trajectory("causal")
    smoothed = estimator.trajectory("smoothed")
    wall = time.perf_counter() - t0
    stats = estimator.stats()
    stats["wall_s"] = wall
    if track_memory:
        stats["peak_python_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    if gt is not None:
        stats["nees"] = consistency_stats(estimator, causal, smoothed, gt)
    return FuseResult(causal, smoothed, stats)


def _replay(events, measurements, odometry_steps, estimator: Estimator, progress: bool) -> None:
    """Runs of odometry between two measurement arrivals go to the estimator as one
    ``OdometryBlock`` (validated and composed as arrays); measurements one by one."""
    n = len(odometry_steps)
    t_from = np.fromiter((s.t_from for s in odometry_steps), float, n)
    t_to = np.fromiter((s.t_to for s in odometry_steps), float, n)
    T = np.asarray([s.T_from_to for s in odometry_steps], dtype=float)
    cov = np.asarray([s.cov_xi for s in odometry_steps], dtype=float)
    if T.shape != (n, 4, 4) or cov.shape != (n, 6, 6):  # a malformed step: one by one, for its message
        for _, kind, i in events:
            if kind == 0:
                estimator.add_odometry(odometry_steps[i], where=f"odometry step {i} (t_to={odometry_steps[i].t_to})")
            else:
                estimator.add_pose(measurements[i], where=f"measurement {i} (t_capture={measurements[i].t_capture})")
        return
    # validate the whole run once (as arrays); each block then only checks that it continues
    whole = OdometryBlock(t_from, t_to, T, cov)
    if whole.valid(float(t_from[0])):
        T, cov = whole.T, whole.cov
        checked = True
    else:  # each block checks itself (and a bad one is replayed step by step for its message)
        checked = False
    bar = tqdm(total=len(events), disable=not progress, desc=f"fuse {estimator.name}", unit="ev", mininterval=1.0)
    e = 0
    while e < len(events):
        _, kind, i = events[e]
        if kind == 1:
            m = measurements[i]
            estimator.add_pose(m, where=f"measurement {i} (t_capture={m.t_capture})")
            e += 1
            bar.update(1)
            continue
        f = e
        while f < len(events) and events[f][1] == 0:  # odometry events are in index order
            f += 1
        a, b = i, events[f - 1][2] + 1
        estimator.add_odometry_block(OdometryBlock(
            t_from[a:b], t_to[a:b], T[a:b], cov[a:b],
            lambda j, a=a: f"odometry step {a + j} (t_to={odometry_steps[a + j].t_to})",
            checked_after=(float(t_to[a - 1]) if a else float(t_from[0])) if checked else None))
        bar.update(f - e)
        e = f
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
