"""``fixed-lag``: ``gtsam.IncrementalFixedLagSmoother`` (or the batch one) over a window of ``lag_s`` seconds."""

from __future__ import annotations

import bisect
import math
from collections import deque

import gtsam
import numpy as np

from aeromap_fg.backend.base import register_estimator
from aeromap_fg.backend.estimators.graph import GraphSmoother, X


@register_estimator("fixed-lag")
class FixedLagSmoother(GraphSmoother):
    """``gtsam.IncrementalFixedLagSmoother`` (or Batch); lag in seconds.

    ``causal``: the newest pose at each step.  ``smoothed`` (lagged): each key's
    estimate at the moment it left the window (t - lag), then the window at the end.
    Measurements on keys already marginalised are counted (``dropped_late``) and dropped.
    """

    def _on_initialize(self, T0, P0):
        c = self.config.fixed_lag
        if c.method == "incremental":
            params = gtsam.ISAM2Params()
            params.setRelinearizeThreshold(c.relinearize_threshold)
            params.relinearizeSkip = c.relinearize_skip
            # reuse the slots of marginalised factors: otherwise iSAM2's factor vector
            # (and the cost of each update) grows with the flight
            params.findUnusedFactorSlots = True
            self._smoother = gtsam.IncrementalFixedLagSmoother(c.lag_s, params)
        else:
            self._smoother = gtsam.BatchFixedLagSmoother(c.lag_s)
        self._window: deque[int] = deque()  # alive keys in time order
        self._latest_stamp = -math.inf
        self._lagged: dict[int, np.ndarray] = {}
        self._lagged_cov: list[tuple[int, np.ndarray]] = []
        self._last_lagged_cov_t = -math.inf
        super()._on_initialize(T0, P0)

    def _solver_update(self, graph, values, stamps, remove):
        lag = self.config.fixed_lag.lag_s
        new_latest = max([self._latest_stamp, *stamps.values()])
        # snapshot the keys this update marginalises: their lagged (final) estimate
        while self._window and self.times[self._window[0]] < new_latest - lag:
            k = self._window.popleft()
            self._lagged[k] = self._estimate(k)
            if self.times[k] - self._last_lagged_cov_t >= self.config.covariance_record_s:
                self._lagged_cov.append((k, self._marginal(k)))
                self._last_lagged_cov_t = self.times[k]
        if not self.config.fixed_lag.method == "incremental":
            before = self._smoother.getFactors().size()
        self._smoother.update(graph, values, stamps, remove)
        self._latest_stamp = new_latest
        for key in stamps:
            i = gtsam.symbolIndex(key)
            pos = bisect.bisect_left(list(self._window), i) if self._window and i < self._window[-1] else len(self._window)
            self._window.insert(pos, i)
        if self.config.fixed_lag.method == "incremental":
            return list(self._smoother.getISAM2Result().getNewFactorsIndices())
        return self._batch_indices(graph, before)

    def _batch_indices(self, graph, before: int) -> list[int]:
        """BatchFixedLagSmoother reuses free slots: find our new factors by their keys."""
        factors = self._smoother.getFactors()
        out = []
        for j in range(graph.size()):
            keys = list(graph.at(j).keys())
            if len(keys) != 2:
                out.append(-1)
                continue
            found = -1
            for i in range(factors.size() - 1, -1, -1):
                if factors.exists(i) and list(factors.at(i).keys()) == keys:
                    found = i
                    break
            out.append(found)
        return out

    def _alive(self, k: int) -> bool:
        return bool(self._window) and k >= self._window[0]

    def _factor_index(self, a: int, b: int) -> int:
        if self.config.fixed_lag.method == "incremental":
            return self._seg[a][1]
        factors, keys = self._smoother.getFactors(), [X(a), X(b)]
        for i in range(factors.size() - 1, -1, -1):
            if factors.exists(i) and list(factors.at(i).keys()) == keys:
                return i
        raise RuntimeError(f"between factor {a}-{b} not found in the batch smoother")

    def _oldest_index(self) -> int:
        # a measurement needs its key, or the key before it, inside the window, and is
        # late once captured more than lag_s before the newest odometry (keys come only
        # with measurements: the window alone would trail the newest odometry in an outage)
        n = self.times.n
        t_old = self.times[n - 1] - self.config.fixed_lag.lag_s - 1e-9
        by_time = int(np.searchsorted(self.times.view, t_old, side="left"))
        return max(self._window[0] if self._window else 0, min(by_time, n - 1))

    def _estimate(self, k: int) -> np.ndarray:
        return self._smoother.calculateEstimatePose3(X(k)).matrix()

    def _marginal(self, k: int) -> np.ndarray:
        if self.config.fixed_lag.method == "incremental":
            return np.asarray(self._smoother.marginalCovariance(X(k)))
        factors = self._smoother.getFactors()
        g = gtsam.NonlinearFactorGraph()
        for i in range(factors.size()):
            if factors.exists(i):
                g.push_back(factors.at(i))
        return np.asarray(gtsam.Marginals(g, self._smoother.calculateEstimate()).marginalCovariance(X(k)))

    def _key_estimates(self) -> dict[int, np.ndarray]:
        est = dict(self._lagged)
        for k in self._window:
            est[k] = self._estimate(k)
        return est

    def smoothed_covariances(self):
        """Marginals of the lagged output: each sampled key's when it left the window."""
        if not self._lagged_cov:
            return None
        idx = [k for k, _ in self._lagged_cov]
        return self.times.view[idx].copy(), np.asarray([c for _, c in self._lagged_cov]).reshape(-1, 6, 6)

    def _extra_stats(self) -> dict:
        out = super()._extra_stats()
        out.update({"lag_s": self.config.fixed_lag.lag_s, "method": self.config.fixed_lag.method,
                    "window_keys": len(self._window)})
        return out
