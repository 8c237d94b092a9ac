"""``isam2``: ``gtsam.ISAM2`` over the whole flight; the final estimate iterated to the batch optimum.

Two ways to run the causal (incremental) pass, one final estimate:

* ``isam2.causal_window_s: null``: one ``gtsam.ISAM2`` holds the whole flight, and each
  update's cost grows with it (GTSAM walks the whole Bayes tree: docs/backend_speed.md);
* ``isam2.causal_window_s: W`` (the default): the causal pass runs on
  ``gtsam.IncrementalFixedLagSmoother`` with a lag of ``W`` seconds (iSAM2 with the keys
  older than ``W`` marginalised: their linearisation is fixed once they leave), a flat
  cost; every factor it is given is also kept in the whole flight's graph, which is
  solved once at the end, from the causal estimates, by the same iterations as the
  whole-tree mode.  The same gate decisions therefore give the same graph and the same
  final estimate.  A measurement captured more than ``W`` before the newest odometry
  (or whose key, or the key before it, has left the window) is dropped as late, and a
  re-anchoring cannot widen a segment whose first key has left it, as in ``fixed-lag``.
"""

from __future__ import annotations

import gtsam
import numpy as np

from aeromap_fg.backend.base import register_estimator
from aeromap_fg.backend.estimators.graph import GraphSmoother, X
from aeromap_fg.backend.estimators.window import KeyWindow


@register_estimator("isam2")
class Isam2Smoother(GraphSmoother):
    """``gtsam.ISAM2`` over the whole flight: causal (when newest) and final smoothed poses."""

    def _params(self, causal_window: bool = False) -> gtsam.ISAM2Params:
        """The solver's settings; ``causal_window``: those of the windowed causal pass (its
        own translation threshold).  The final solve relinearises at ``relinearize_threshold``
        throughout: GTSAM's forced relinearisation still skips a variable whose update is
        below the threshold, so the final estimate is the batch optimum only to within it."""
        c = self.config.isam2
        params = gtsam.ISAM2Params()
        if causal_window and c.causal_relinearize_threshold_pos_m is not None:
            per_dim = gtsam.ISAM2ThresholdMap()  # per component of the Pose3 tangent [rot, trans]
            per_dim.insert(("x", np.r_[[c.relinearize_threshold] * 3, [c.causal_relinearize_threshold_pos_m] * 3]))
            params.setRelinearizeThreshold(per_dim)
        else:
            params.setRelinearizeThreshold(c.relinearize_threshold)
        params.relinearizeSkip = c.relinearize_skip
        params.setFactorization(c.factorization)
        # check for relinearisation only where the update touched the Bayes tree: the
        # full check visits every variable of the flight at each update
        params.enablePartialRelinearizationCheck = c.partial_relinearization_check
        params.findUnusedFactorSlots = c.find_unused_factor_slots
        return params

    def _on_initialize(self, T0, P0):
        w = self.config.isam2.causal_window_s
        self._final_solve_s: float | None = None  # time of the final solve (``finish``)
        self._window: KeyWindow | None = None
        # (solver state, smoothed marginals): ``smoothed_covariances`` computes them once per state
        self._smoothed_cov_cache: tuple[int, tuple[np.ndarray, np.ndarray]] | None = None
        if w is None:
            self._isam = gtsam.ISAM2(self._params())
        else:
            params = self._params(causal_window=True)
            # the window marginalises factors continually: reuse their slots
            params.findUnusedFactorSlots = True
            self._causal = gtsam.IncrementalFixedLagSmoother(w, params)
            self._window = KeyWindow(w)
            self._isam = None  # the whole flight's solver, built at the end
            self._graph = gtsam.NonlinearFactorGraph()  # every factor given to the window
            self._slot: dict[int, int] = {}  # window factor index -> index in _graph
            self._start: dict[int, np.ndarray] = {}  # key -> where the final solve starts
        super()._on_initialize(T0, P0)

    @property
    def _windowed(self) -> bool:
        """In the windowed causal pass (until ``finish`` hands over to the whole-flight solver)."""
        return self._window is not None

    def _solver_update(self, graph, values, stamps, remove):
        if not self._windowed:
            result = self._isam.update(graph, values, remove)
            return list(result.getNewFactorsIndices())
        for k in self._window.leaving(self.times.view, stamps):
            self._start[k] = self._estimate(k)  # its estimate as it leaves the window
        self._causal.update(graph, values, stamps, remove)
        self._window.insert(stamps)
        idx = list(self._causal.getISAM2Result().getNewFactorsIndices())
        for i in remove:
            self._graph.remove(self._slot.pop(i))
        for j, i in enumerate(idx):
            self._graph.push_back(graph.at(j))
            self._slot[i] = self._graph.size() - 1
        for key in values.keys():
            self._start[gtsam.symbolIndex(key)] = values.atPose3(key).matrix()
        return idx

    def _extra_updates(self) -> int:
        return self.config.isam2.extra_updates

    def _alive(self, k: int) -> bool:
        return self._window.alive(k) if self._windowed else True

    def _oldest_index(self) -> int:
        return self._window.oldest_index(self.times.view) if self._windowed else 0

    def _on_finish(self) -> None:
        """Iterate iSAM2 (forced relinearisation) until the graph error settles: the final
        estimate is then the batch optimum of the whole flight's graph.  Windowed: the
        whole graph goes to a new ``gtsam.ISAM2`` first, from the causal estimates."""
        t0 = self.timer()
        self._solver_state += 1  # the hand-over and the iterations below change the solver
        if self._windowed:
            self._hand_over()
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
        self._final_solve_s = self.timer() - t0

    def _hand_over(self) -> None:
        """End of the windowed pass: the whole flight's graph to a new ``gtsam.ISAM2``, from
        each key's causal estimate; from then on this estimator is a whole-tree one (the
        segments' factor indices are those of the new solver)."""
        for k in self._window.keys:
            self._start[k] = self._estimate(k)
        graph, between = gtsam.NonlinearFactorGraph(), {}
        for i in range(self._graph.size()):
            if self._graph.exists(i):
                f = self._graph.at(i)
                if f.size() == 2:  # an odometry segment (one factor per pair of keys)
                    between[tuple(f.keys())] = graph.size()
                graph.push_back(f)
        values = gtsam.Values()
        for k in self._keys:
            values.insert(X(k), gtsam.Pose3(self._start[k]))
        self._isam = gtsam.ISAM2(self._params())
        self._isam.update(graph, values)
        self._seg = {a: (b, between[(X(a), X(b))]) for a, (b, _) in self._seg.items()}
        self._window_keys = len(self._window.keys)
        self._window = self._causal = self._graph = self._slot = None

    def _estimate(self, k: int) -> np.ndarray:
        if self._windowed:
            return self._causal.calculateEstimatePose3(X(k)).matrix()
        return self._isam.calculateEstimatePose3(X(k)).matrix()

    def _marginal(self, k: int) -> np.ndarray:
        if self._windowed:
            return np.asarray(self._causal.marginalCovariance(X(k)))
        return np.asarray(self._isam.marginalCovariance(X(k)))

    def _key_estimates(self) -> dict[int, np.ndarray]:
        if self._windowed:  # before the final solve: each key's newest causal estimate
            est = {k: self._start[k] for k in self._keys}
            est.update({k: self._estimate(k) for k in self._window.keys})
            return est
        values = self._isam.calculateEstimate()
        return {k: values.atPose3(X(k)).matrix() for k in self._keys}

    def factor_graph(self) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        """The graph iSAM2 holds (removed factors left out) and its linearisation point
        (windowed: the whole flight's, after ``finish``)."""
        if getattr(self, "_isam", None) is None:  # not yet started, or the window not yet handed over
            raise RuntimeError("isam2: no graph yet (the windowed pass hands its whole graph to iSAM2 at finish(): call it first)")
        factors = self._isam.getFactorsUnsafe()
        g = gtsam.NonlinearFactorGraph()
        for i in range(factors.size()):
            if factors.exists(i):
                g.push_back(factors.at(i))
        return g, self._isam.getLinearizationPoint()

    def key_indices(self) -> list[int]:
        return list(self._keys)

    def smoothed_covariances(self):
        """Marginals of the smoothed output at ``smoothed_nees_samples`` keys spread over the
        flight; kept until the solver changes (an update, ``finish``: ``_solver_state``; NEES and the
        run directory both ask)."""
        state = self._solver_state
        cached = self._smoothed_cov_cache
        if cached is None or cached[0] != state:
            self._smoothed_cov_cache = (state, self._smoothed_marginals())
        t, P = self._smoothed_cov_cache[1]
        return t.copy(), P.copy()

    def _smoothed_marginals(self):
        m = self.config.isam2.smoothed_nees_samples
        keys = self._keys
        pick = sorted({keys[int(i)] for i in np.linspace(0, len(keys) - 1, min(m, len(keys)))})
        return self.times.view[pick].copy(), np.asarray([self._marginal(k) for k in pick]).reshape(-1, 6, 6)

    def _extra_stats(self) -> dict:
        out = super()._extra_stats()
        out["causal_window_s"] = self.config.isam2.causal_window_s
        out["final_solve_s"] = self._final_solve_s
        if self.config.isam2.causal_window_s is not None:
            out["window_keys"] = len(self._window.keys) if self._windowed else self._window_keys
        return out
