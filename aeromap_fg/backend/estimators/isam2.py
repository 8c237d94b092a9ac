"""``isam2``: ``gtsam.ISAM2`` over the whole flight; the final estimate iterated to the batch optimum."""

from __future__ import annotations

import gtsam
import numpy as np

from aeromap_fg.backend.base import register_estimator
from aeromap_fg.backend.estimators.graph import GraphSmoother, X


@register_estimator("isam2")
class Isam2Smoother(GraphSmoother):
    """``gtsam.ISAM2`` over the whole flight: causal (when newest) and final smoothed poses."""

    def _on_initialize(self, T0, P0):
        c = self.config.isam2
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(c.relinearize_threshold)
        params.relinearizeSkip = c.relinearize_skip
        params.setFactorization(c.factorization)
        # check for relinearisation only where the update touched the Bayes tree: the
        # full check visits every variable of the flight at each update
        params.enablePartialRelinearizationCheck = c.partial_relinearization_check
        params.findUnusedFactorSlots = c.find_unused_factor_slots
        self._isam = gtsam.ISAM2(params)
        super()._on_initialize(T0, P0)

    def _solver_update(self, graph, values, stamps, remove):
        result = self._isam.update(graph, values, remove)
        return list(result.getNewFactorsIndices())

    def _extra_updates(self) -> int:
        return self.config.isam2.extra_updates

    def _on_finish(self) -> None:
        """Iterate iSAM2 (forced relinearisation) until the graph error settles: the final
        estimate is then the batch optimum of the whole flight's graph."""
        c = self.config.isam2
        graph = None
        prev = None
        for _ in range(c.final_iterations):
            self._isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), [], None, None, None, True)
            if graph is None:
                graph, _ = self.factor_graph()
            err = graph.error(self._isam.calculateEstimate())
            if prev is not None and abs(prev - err) <= 1e-9 * max(1.0, err):
                break
            prev = err
        self._L_T = self._estimate(self._keys[-1])
        self._L_P = None

    def _estimate(self, k: int) -> np.ndarray:
        return self._isam.calculateEstimatePose3(X(k)).matrix()

    def _marginal(self, k: int) -> np.ndarray:
        return np.asarray(self._isam.marginalCovariance(X(k)))

    def _key_estimates(self) -> dict[int, np.ndarray]:
        values = self._isam.calculateEstimate()
        return {k: values.atPose3(X(k)).matrix() for k in self._keys}

    def factor_graph(self) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        """The graph iSAM2 holds (removed factors left out) and its linearisation point."""
        factors = self._isam.getFactorsUnsafe()
        g = gtsam.NonlinearFactorGraph()
        for i in range(factors.size()):
            if factors.exists(i):
                g.push_back(factors.at(i))
        return g, self._isam.getLinearizationPoint()

    def key_indices(self) -> list[int]:
        return list(self._keys)

    def smoothed_covariances(self):
        m = self.config.isam2.smoothed_nees_samples
        keys = self._keys
        pick = sorted({keys[int(i)] for i in np.linspace(0, len(keys) - 1, min(m, len(keys)))})
        return self.times.view[pick].copy(), np.asarray([self._marginal(k) for k in pick]).reshape(-1, 6, 6)
