"""``fixed-lag``: ``gtsam.IncrementalFixedLagSmoother`` (or the batch one) over a window of ``lag_s`` seconds."""

from __future__ import annotations

import math

import gtsam
import numpy as np

from aeromap_fg.backend.base import register_estimator
from aeromap_fg.backend.estimators.graph import GraphSmoother, X
from aeromap_fg.backend.estimators.window import KeyWindow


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
        self._window = KeyWindow(c.lag_s)
        self._lagged: dict[int, np.ndarray] = {}
        self._lagged_cov: list[tuple[int, np.ndarray]] = []
        self._last_lagged_cov_t = -math.inf
        super()._on_initialize(T0, P0)

    def _solver_update(self, graph, values, stamps, remove):
        # snapshot the keys this update marginalises: their lagged (final) estimate
        for k in self._window.leaving(self.times.view, stamps):
            self._lagged[k] = self._estimate(k)
            if self.times[k] - self._last_lagged_cov_t >= self.config.fixed_lag.smoothed_cov_record_s - 1e-9:
                self._lagged_cov.append((k, self._marginal(k)))
                self._last_lagged_cov_t = self.times[k]
        if not self.config.fixed_lag.method == "incremental":
            before = self._smoother.getFactors().size()
        self._smoother.update(graph, values, stamps, remove)
        self._window.insert(stamps)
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
        return self._window.alive(k)

    def _factor_index(self, a: int, b: int) -> int:
        if self.config.fixed_lag.method == "incremental":
            return self._seg[a][1]
        factors, keys = self._smoother.getFactors(), [X(a), X(b)]
        for i in range(factors.size() - 1, -1, -1):
            if factors.exists(i) and list(factors.at(i).keys()) == keys:
                return i
        raise RuntimeError(f"between factor {a}-{b} not found in the batch smoother")

    def _oldest_index(self) -> int:
        return self._window.oldest_index(self.times.view)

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
        for k in self._window.keys:
            est[k] = self._estimate(k)
        return est

    def smoothed_covariances(self):
        """Marginals of the lagged output: a key's as it left the window, one every
        ``fixed_lag.smoothed_cov_record_s`` seconds."""
        if not self._lagged_cov:
            return None
        idx = [k for k, _ in self._lagged_cov]
        return self.times.view[idx].copy(), np.asarray([c for _, c in self._lagged_cov]).reshape(-1, 6, 6)

    def _extra_stats(self) -> dict:
        out = super()._extra_stats()
        out.update({"lag_s": self.config.fixed_lag.lag_s, "method": self.config.fixed_lag.method,
                    "window_keys": len(self._window.keys)})
        return out
