"""The online paper tables' lost-time column."""

from __future__ import annotations

import numpy as np

from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.lie import make_T
from aeromap_fg.pipeline.paper import lost_seconds


def _line(t, offset):
    return Trajectory(t, np.stack([make_T(np.eye(3), [10.0 * ti + o, 0.0, 100.0]) for ti, o in zip(t, offset)]))


def test_lost_seconds_counts_the_time_above_50_m():
    t = np.arange(0.0, 100.0, 0.5)
    gt = _line(t, np.zeros_like(t))
    off = np.where((t >= 20.0) & (t < 32.0), 80.0, 10.0)  # 12 s at 80 m, the rest at 10 m
    assert abs(lost_seconds(_line(t, off), gt) - 12.0) < 1e-9
    assert lost_seconds(_line(t, np.full_like(t, 49.0)), gt) == 0.0
    # an estimate at other times than the reference is compared at its own times
    t2 = np.arange(0.0, 99.0, 0.1)
    assert abs(lost_seconds(_line(t2, np.where(t2 < 30.0, 60.0, 0.0)), gt) - 30.0) < 1e-6
