"""The keys a GTSAM fixed-lag smoother still holds, and the lateness rule of a windowed smoother.

``gtsam.IncrementalFixedLagSmoother`` marginalises a key once its time stamp is more than
the lag before the newest one.  ``fixed-lag`` and the windowed ``isam2`` (its causal pass)
keep the same record here: which keys are alive (in time order), which an update is
about to marginalise (so that their estimate can be kept first), and the oldest
odometry index a measurement may still be applied at.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import gtsam
import numpy as np


class KeyWindow:
    """Alive keys (odometry indices, in time order) of a smoother with a lag of ``lag_s`` seconds."""

    def __init__(self, lag_s: float):
        self.lag_s = lag_s
        self.keys: deque[int] = deque()
        self.latest = -math.inf  # the newest time stamp the smoother has seen

    def leaving(self, times: np.ndarray, stamps: dict[int, float]) -> list[int]:
        """The keys an update with ``stamps`` (gtsam key -> time) marginalises, in time
        order; they are no longer counted alive.  Call before the update."""
        new_latest = max([self.latest, *stamps.values()])
        out = []
        while self.keys and times[self.keys[0]] < new_latest - self.lag_s:
            out.append(self.keys.popleft())
        self.latest = new_latest
        return out

    def insert(self, stamps: dict[int, float]) -> None:
        """Record the keys of ``stamps`` as alive (after the update that added them)."""
        for key in stamps:
            i = gtsam.symbolIndex(key)
            pos = bisect.bisect_left(list(self.keys), i) if self.keys and i < self.keys[-1] else len(self.keys)
            self.keys.insert(pos, i)

    def alive(self, k: int) -> bool:
        """Whether key index ``k`` is still in the window (not marginalised)."""
        return bool(self.keys) and k >= self.keys[0]

    def oldest_index(self, times: np.ndarray) -> int:
        """Oldest odometry index a measurement may be applied at: it needs its key, or the
        key before it, alive, and is late once captured more than the lag before the
        newest odometry (keys come only with measurements: the window alone would trail
        the newest odometry in an outage)."""
        n = len(times)
        by_time = int(np.searchsorted(times, times[n - 1] - self.lag_s - 1e-9, side="left"))
        return max(self.keys[0] if self.keys else 0, min(by_time, n - 1))
