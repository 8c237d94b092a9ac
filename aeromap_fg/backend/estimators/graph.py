"""What ``fixed-lag`` and ``isam2`` share: the key bookkeeping of a GTSAM factor-graph smoother.

Graph: one ``Pose3`` variable per *key*; ``PriorFactorPose3`` for the initial pose and
for every PnP measurement, ``BetweenFactorPose3`` for the odometry between consecutive
keys.  Keys: 30 Hz odometry over a 134-minute flight would be 240k variables, so the
smoothers keep a key at each applied measurement's (associated) capture time, and one
after ``keyframe_interval_s`` seconds without, and pre-integrate the odometry between keys
(composed increment, covariance propagated with the composition Jacobian: the same
arithmetic the EKF does step by step, so the information is the same).  A late
measurement captured between two existing keys ``a < k < b`` *splits* the segment:
the ``a-b`` factor is removed (``factorsToRemove`` / ``removeFactorIndices``) and
replaced by ``a-k`` and ``k-b``.  Outputs stay at the odometry rate: the causal pose at
step ``n`` is the newest key's estimate composed with the increments since; the
smoothed pose between two keys is the forward composition from the first with the
closure error at the second spread along the segment in proportion to the
accumulated odometry variance.  ``keyframe_interval_s: 0`` makes every step a key (the
tests show both give the same answer).  A measurement captured after the newest key is
gated against that key's estimate and marginal carried along the odometry (what a new
key there would get); if applied, its key, the odometry factor and its prior go to the
solver in one update.

Re-anchoring in a graph: the covariance of the odometry segment that ends at the
anchoring fix's key is widened by ``W``, the graph analogue of the EKF's
``P_k <- P_k + W``: the key may then move to where the agreeing fixes put it.
"""

from __future__ import annotations

import bisect

import gtsam
import numpy as np

from aeromap_fg import lie
from aeromap_fg.backend.base import Estimator, _Grow, _rigid
from aeromap_fg.backend.compose import (adjoints_inv, compose, compose_many, conditional_offsets, padded_groups,
                                        prefix_products, segments, transport)
from aeromap_fg.backend.compose import exp_se3 as batch_exp
from aeromap_fg.backend.compose import inv as batch_inv


def X(i: int) -> int:
    return gtsam.symbol("x", i)


_EPS_COV = 1e-12 * np.eye(6)


def _gaussian(cov: np.ndarray):
    return gtsam.noiseModel.Gaussian.Covariance(np.asarray(cov, dtype=float) + _EPS_COV)


class PendingChain:
    """The odometry composed since the newest key ``start`` to index ``end``: ``D``, ``C``,
    composed on demand (``at``: a gate, a key's odometry factor, the current estimate)
    from the timeline's increments, and extended from where it ends, so that each step
    is composed once (and only up to where something needs it)."""

    def __init__(self, start: int, increments: _Grow, covs: _Grow):
        self._inc, self._covs = increments, covs
        self.restart(start)

    def at(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(D, C) from ``start`` to index ``k >= start``, ``D`` re-orthonormalised where the
        products drifted (``_rigid``)."""
        D, C = self.at_raw(k)
        return _rigid(D), C

    def at_raw(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``at`` as composed (no re-orthonormalisation: the causal pose)."""
        if k == self.end:
            return self._D, self._C
        inc, covs = self._inc.view, self._covs.view
        if k > self.end:  # extend from the end
            D, C = compose(inc[self.end:k], covs[self.end:k], self._C)
            self.end, self._D, self._C = k, self._D @ D, C
            return self._D, self._C
        # before the end (a measurement captured before one gated earlier): from the start
        D, C = compose(inc[self.start:k], covs[self.start:k])
        return D, C

    def restart(self, k: int) -> None:
        """A key at ``k``: the chain now starts (empty) there."""
        self.start = self.end = k
        self._D, self._C = np.eye(4), np.zeros((6, 6))


class GraphSmoother(Estimator):
    """Key bookkeeping shared by the two GTSAM smoothers (see module docstring)."""

    can_use_refused = True

    # -- solver hooks -------------------------------------------------------
    def _solver_update(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values,
                       stamps: dict[int, float], remove: list[int]) -> list[int]:
        raise NotImplementedError

    def _estimate(self, k: int) -> np.ndarray:
        raise NotImplementedError

    def _marginal(self, k: int) -> np.ndarray:
        raise NotImplementedError

    def _alive(self, k: int) -> bool:
        return True

    def _factor_index(self, a: int, b: int) -> int:
        return self._seg[a][1]

    # -- bookkeeping ----------------------------------------------------------
    def _on_initialize(self, T0: np.ndarray, P0: np.ndarray) -> None:
        self._keys: list[int] = [0]
        self._seg: dict[int, tuple[int, int]] = {}  # key a -> (next key b, factor index)
        self._seg_extra: dict[int, np.ndarray] = {}  # key b -> re-anchoring covariance added to (a, b)
        self._seg_cov: dict[int, tuple[int, np.ndarray]] = {}  # key b -> (a, odometry covariance of (a, b))
        self._pend = PendingChain(0, self.increments, self.inc_covs)
        # the causal record, composed at the end (``_complete_causal``): poses j0 .. j1-1 are
        # ``T_L @ D_Lj`` (key L's estimate then), covariances ``propagate_cov(P_L, D_Li, C_Li)``
        self._rec_j0: list[int] = []
        self._rec_j1: list[int] = []
        self._rec_L: list[int] = []
        self._rec_T: list[np.ndarray] = []
        self._rec_cov: list[tuple[int, int, np.ndarray]] = []  # (i, L, P_L)
        self._L_T = T0
        self._L_P: np.ndarray | None = P0
        self._n_updates = 0
        # bumped wherever the solver's state changes (each update; a subclass's final
        # solve): what caches of its marginals are keyed on
        self._solver_state = 0
        self._n_splits = 0
        g = gtsam.NonlinearFactorGraph()
        g.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(T0), _gaussian(P0)))
        v = gtsam.Values()
        v.insert(X(0), gtsam.Pose3(T0))
        self._update(g, v, {0: self.times[0]}, [])

    def _update(self, g, v, stamps_idx: dict[int, float], remove: list[int]) -> list[int]:
        stamps = {X(i): t for i, t in stamps_idx.items()}
        idx = self._solver_update(g, v, stamps, remove)
        self._n_updates += 1
        self._solver_state += 1
        L = self._keys[-1]
        self._L_T = self._estimate(L)
        self._L_P = None  # marginal computed lazily
        return idx

    def _between(self, a: int, b: int, D: np.ndarray, Q: np.ndarray):
        self._seg_cov[b] = (a, Q)  # (the smoothed output's bridges use it)
        extra = self._seg_extra.get(b)
        if extra is not None:
            Q = Q + extra
        return gtsam.BetweenFactorPose3(X(a), X(b), gtsam.Pose3(D), _gaussian(Q))

    def _on_odometry(self, n: int) -> None:
        if self.times[n] - self.times[self._keys[-1]] >= self.config.keyframe_interval_s - 1e-9:
            self._extend(n)

    def _on_odometry_block(self, t_to: np.ndarray, T: np.ndarray, cov: np.ndarray) -> None:
        """``_on_odometry`` for a run of steps, and their causal record: nothing is composed
        here (the gate, a key and the causal output compose what they need, when they
        need it); a key is added where one is due (``keyframe_interval_s``)."""
        kf = self.config.keyframe_interval_s - 1e-9
        m = len(t_to)
        pos = 0
        while pos < m:
            # first step at which a key is due (as _on_odometry tests it, step by step)
            e = int(np.searchsorted(t_to[pos:], self.times[self._keys[-1]] + kf, side="left")) + pos
            stop = min(e, m - 1)
            n0, n1 = self._append_block(t_to[pos:stop + 1], T[pos:stop + 1], cov[pos:stop + 1])
            last = n1 if e >= m else n1 - 1  # steps recorded against the newest key (a key step: after _extend)
            if last > n0:
                self._defer_causal(n0, last)
            if e < m:
                self._extend(n1 - 1)
                self._record_causal()
            pos = stop + 1

    def _defer_causal(self, j0: int, j1: int) -> None:
        """The causal record of steps j0 .. j1-1 from the newest key (composed at the end),
        with the covariances ``_causal_cov_due`` names there."""
        L = self._defer_poses(j0, j1)
        for i in self._causal_cov_due(j0, j1):
            if self._L_P is None:
                self._L_P = self._marginal(L)
            self._rec_cov.append((i, L, self._L_P))
            self._last_cov_record_t = self.times[i]

    def _defer_poses(self, j0: int, j1: int) -> int:
        """Record that the causal poses j0 .. j1-1 are the newest key's estimate now composed
        with the odometry from it (``_complete_causal``); returns that key."""
        L = self._keys[-1]
        self._rec_j0.append(j0)
        self._rec_j1.append(j1)
        self._rec_L.append(L)
        self._rec_T.append(self._L_T)
        return L

    def _record_causal(self, force_cov: bool = False) -> None:
        n = self.times.n - 1
        L = self._defer_poses(n, n + 1)
        if self._cov_record_due(force_cov):
            if self._L_P is None:
                self._L_P = self._marginal(L)
            if self._rec_cov and self._rec_cov[-1][0] == n:
                self._rec_cov[-1] = (n, L, self._L_P)
            else:
                self._rec_cov.append((n, L, self._L_P))
                self._last_cov_record_t = self.times[n]

    def _complete_causal(self) -> None:
        """Compose the deferred causal record into ``causal_poses`` / ``causal_covs``.

        Poses: one chain per key, from it to the last index recorded against it, all keys
        at once (``compose.segments``); each index takes its newest record (a measurement
        handled after the newest step records that step again), ``T_L @ D_Lj``.
        Covariances: ``propagate_cov(P_L, D_Li, C_Li)``, all at once (``compose_many``)."""
        if self._rec_j0:
            j0, j1 = np.asarray(self._rec_j0, dtype=int), np.asarray(self._rec_j1, dtype=int)
            L_rec = np.asarray(self._rec_L, dtype=int)
            T_rec = np.asarray(self._rec_T).reshape(-1, 4, 4)
            n = int(j1.max())
            owner = np.full(n, -1)  # the newest record of each index
            for r, (s, e) in enumerate(zip(j0.tolist(), j1.tolist())):
                owner[s:e] = r
            js = np.flatnonzero(owner >= 0)
            L_j = L_rec[owner[js]]
            keys, u_j = np.unique(L_j, return_inverse=True)
            last = np.full(len(keys), -1)  # the last index recorded against each key
            np.maximum.at(last, u_j, js)
            self.causal_poses.reserve(n)
            self.causal_poses.n = max(self.causal_poses.n, n)
            out = self.causal_poses.view
            at_key = js[js == L_j]  # the key's own estimate
            out[at_key] = T_rec[owner[at_key]]
            key_of = np.full(n, -1)  # the key each index is recorded against
            key_of[js] = L_j
            u = np.flatnonzero(last > keys)
            # segments (and compose_many) index the step into an index; the timeline keeps the
            # step out of it (increments[i]: i -> i + 1): every segment's ends shifted by one
            for g, D, _, valid in segments(self.increments.view, None, keys[u] - 1, last[u] - 1,
                                           self.BRIDGE_BATCH):
                k = keys[u[g], None]
                idx = np.minimum(k + 1 + np.arange(D.shape[1])[None, :], n - 1)
                mine = valid & (key_of[idx] == k)  # prefixes recorded against this key
                sel = idx[mine]
                out[sel] = T_rec[owner[sel]] @ D[mine]
            self._rec_j0, self._rec_j1, self._rec_L, self._rec_T = [], [], [], []
        if self._rec_cov:
            i = np.asarray([c[0] for c in self._rec_cov], dtype=int)
            L = np.asarray([c[1] for c in self._rec_cov], dtype=int)
            covs = np.asarray([c[2] for c in self._rec_cov]).reshape(-1, 6, 6).copy()
            moved = np.flatnonzero(i > L)
            _, covs[moved] = compose_many(self.increments.view, self.inc_covs.view, L[moved] - 1, i[moved] - 1,
                                          covs[moved], self.BRIDGE_BATCH)
            for k, c in zip(i.tolist(), covs):
                if self.causal_cov_index and self.causal_cov_index[-1] == k:
                    self.causal_covs[-1] = c
                else:
                    self.causal_cov_index.append(k)
                    self.causal_covs.append(c)
            self._rec_cov = []

    def _from_newest(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Composed odometry and its covariance from the newest key to index k >= it (read
        from the pending chain)."""
        return self._pend.at(k)

    def _extend(self, k: int, *factors) -> None:
        """New newest key at odometry index k >= newest key, with ``factors`` on it (a
        measurement's prior) in the same solver update."""
        L = self._keys[-1]
        g = gtsam.NonlinearFactorGraph()
        if k == L:
            if factors:
                for f in factors:
                    g.add(f)
                self._update(g, gtsam.Values(), {}, [])
            return
        D, Q = self._from_newest(k)
        g.add(self._between(L, k, D, Q))  # first: its index is idx[0]
        for f in factors:
            g.add(f)
        v = gtsam.Values()
        v.insert(X(k), gtsam.Pose3(self._L_T @ D))
        self._keys.append(k)
        idx = self._update(g, v, {k: self.times[k]}, [])
        self._seg[L] = (k, idx[0])
        self._pend.restart(k)

    def _split(self, k: int) -> None:
        """Insert key k between existing keys a < k < b (a late measurement)."""
        j = bisect.bisect_left(self._keys, k)
        a, b = self._keys[j - 1], self._keys[j]
        D_ak, Q_ak = self._segment(a, k)
        D_kb, Q_kb = self._segment(k, b)
        remove = [self._factor_index(a, b)]
        g = gtsam.NonlinearFactorGraph()
        g.add(self._between(a, k, D_ak, Q_ak))
        g.add(self._between(k, b, D_kb, Q_kb))  # keeps any re-anchoring widening of the segment into b
        v = gtsam.Values()
        v.insert(X(k), gtsam.Pose3(self._estimate(a) @ D_ak))
        self._keys.insert(j, k)
        idx = self._update(g, v, {k: self.times[k]}, remove)
        self._seg[a] = (k, idx[0])
        self._seg[k] = (b, idx[1])
        self._n_splits += 1

    def _ensure_key(self, k: int) -> None:
        if k > self._keys[-1]:
            self._extend(k)
        elif self._keys[bisect.bisect_left(self._keys, k)] != k:
            self._split(k)

    def _oldest_index(self) -> int:
        return 0

    def _predict(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        if k > self._keys[-1]:
            # after the newest key: what a new key there would get (the newest key's
            # estimate and marginal carried along the odometry), without a solver update;
            # the key is added only if the measurement is applied (``_apply``)
            D, C = self._from_newest(k)
            if self._L_P is None:
                self._L_P = self._marginal(self._keys[-1])
            return self._L_T @ D, lie.propagate_cov(self._L_P, D, C)
        self._ensure_key(k)
        return self._estimate(k), self._marginal(k)

    def _prior_noise(self, R: np.ndarray):
        rc = self.config.robust
        base = _gaussian(R)
        if rc.kernel == "huber":
            return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(rc.k), base)
        if rc.kernel == "cauchy":
            return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(rc.k), base)
        return base

    def _apply(self, k: int, Z: np.ndarray, R: np.ndarray, gamma: float, accepted: bool) -> None:
        prior = gtsam.PriorFactorPose3(X(k), gtsam.Pose3(Z), self._prior_noise(R))
        if k > self._keys[-1]:
            self._extend(k, prior)  # the measurement's key and its prior: one solver update
        else:
            self._ensure_key(k)
            g = gtsam.NonlinearFactorGraph()
            g.add(prior)
            self._update(g, gtsam.Values(), {}, [])
        for _ in range(self._extra_updates()):
            self._update(gtsam.NonlinearFactorGraph(), gtsam.Values(), {}, [])

    def _extra_updates(self) -> int:
        return 0

    def _widen(self, k: int, extra: np.ndarray) -> bool:
        self._ensure_key(k)
        j = bisect.bisect_left(self._keys, k)
        if j == 0 or not self._alive(self._keys[j - 1]):
            return False
        a = self._keys[j - 1]
        self._seg_extra[k] = self._seg_extra.get(k, 0.0) + extra
        D, Q = self._segment(a, k)
        g = gtsam.NonlinearFactorGraph()
        g.add(self._between(a, k, D, Q))
        idx = self._update(g, gtsam.Values(), {}, [self._factor_index(a, k)])
        self._seg[a] = (k, idx[0])
        return True

    def _current(self, with_cov: bool) -> tuple[np.ndarray, np.ndarray | None]:
        D, C = self._pend.at_raw(self.times.n - 1)
        T = self._L_T @ D
        if not with_cov:
            return T, None
        if self._L_P is None:
            self._L_P = self._marginal(self._keys[-1])
        return T, lie.propagate_cov(self._L_P, D, C)

    # -- smoothed output ------------------------------------------------------
    def _key_estimates(self) -> dict[int, np.ndarray]:
        raise NotImplementedError

    def _smoothed_poses(self) -> np.ndarray:
        est = self._key_estimates()
        keys = np.asarray(sorted(est), dtype=int)
        n = self.times.n
        T_keys = np.asarray([est[k] for k in keys]).reshape(-1, 4, 4)
        out = np.empty((n, 4, 4))
        out[keys] = T_keys
        self._bridges(keys[:-1], keys[1:], T_keys[:-1], T_keys[1:], out)
        last = keys[-1]
        if last + 1 < n:  # after the newest key: dead reckoning, as causal
            out[last + 1:] = T_keys[-1] @ prefix_products(self.increments.view[last:n - 1])
        out[:keys[0]] = T_keys[0]
        return out

    #: steps (segments x padded length) composed at once by ``_bridges``: bounds its memory
    BRIDGE_BATCH = 2048

    def _bridges(self, a: np.ndarray, b: np.ndarray, T_a: np.ndarray, T_b: np.ndarray, out: np.ndarray) -> None:
        """Poses strictly between two smoothed keys, for every segment (a, b): the
        conditional mean of the odometry chain.

        With ``d_i`` the error of the forward composition ``F_i = T_a U_a+1 .. U_i`` and
        the closure error ``e = Log(F_b^-1 T_b)``: ``E[d_i | d_b = e] = C_ai Ad(D_ib^-1)^T
        C_ab^-1 e`` (``C_ai`` the pre-integrated covariance a -> i, ``D_ib`` the increment
        i -> b), i.e. what the smoother itself would give a key at i without measurements.
        Segments are composed together, grouped by length (padded with identity steps of
        zero noise, which leave every prefix unchanged: ``compose.segments``).
        """
        todo = np.flatnonzero(b - a > 1)
        if not len(todo):
            return
        C_ab = self._segment_covs(a[todo], b[todo])
        # (segment ends shifted by one: see _complete_causal)
        for g, valid, U, Q in padded_groups(self.increments.view, self.inc_covs.view, a[todo] - 1, b[todo] - 1,
                                            self.BRIDGE_BATCH):
            s = todo[g]
            D = prefix_products(U)  # padded: D[:, -1] is the whole segment's
            F = T_a[s, None] @ D
            E = batch_inv(F[:, -1]) @ T_b[s]
            err = np.asarray([lie.log_se3(x) for x in E]).reshape(-1, 6)
            w = self._closure_weights(C_ab[g], err)
            # C_ai Ad(D_ib^-1)^T w = C_ai Ad(D_ai)^T v with v = Ad(D_ab^-1)^T w (D_ib^-1 = D_ab^-1 D_ai)
            v = (adjoints_inv(D[:, -1]).swapaxes(-1, -2) @ w[..., None])[..., 0]
            xi = conditional_offsets(D[:, :-1], Q[:, :-1], v)
            # inner poses i = a+1 .. b-1 are the chain's prefixes 0 .. m-2
            inner = valid[:, 1:]  # prefix j is an inner pose where j + 1 < m
            poses = F[:, :-1][inner] @ batch_exp(xi[inner])
            out[(a[s, None] + 1 + np.arange(D.shape[1] - 1)[None, :])[inner]] = poses

    def _segment_covs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The pre-integrated odometry covariance of each segment (a, b): the one its factor was
        given (before any re-anchoring widening), composed anew for a pair that is no
        factor's segment."""
        out = np.empty((len(a), 6, 6))
        missing = []
        for i, (ai, bi) in enumerate(zip(a.tolist(), b.tolist())):
            rec = self._seg_cov.get(bi)
            if rec is not None and rec[0] == ai:
                out[i] = rec[1]
            else:
                missing.append(i)
        if missing:
            m = np.asarray(missing)
            _, out[m] = compose_many(self.increments.view, self.inc_covs.view, a[m] - 1, b[m] - 1,
                                     np.zeros((len(m), 6, 6)), self.BRIDGE_BATCH)
        return out

    @staticmethod
    def _closure_weights(C_ab: np.ndarray, err: np.ndarray) -> np.ndarray:
        """``C_ab^-1 e`` per segment; zero where ``C_ab`` is singular (no odometry noise)."""
        C_ab = C_ab + _EPS_COV
        try:
            return np.linalg.solve(C_ab, err[..., None])[..., 0]
        except np.linalg.LinAlgError:
            w = np.zeros_like(err)
            for i in range(len(err)):
                try:
                    w[i] = np.linalg.solve(C_ab[i], err[i])
                except np.linalg.LinAlgError:
                    pass
            return w

    def _extra_stats(self) -> dict:
        return {"keys": len(self._keys), "solver_updates": self._n_updates, "segment_splits": self._n_splits,
                "keyframe_interval_s": self.config.keyframe_interval_s}
