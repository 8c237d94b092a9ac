"""``ekf``: the paper's delayed-state error-state EKF on SE(3).

State: nominal body pose ``T`` with a right-multiplicative error ``T_true = T Exp(d)``,
``d ~ N(0, P)`` in GTSAM's tangent order.  Propagation with the odometry increment
``U`` (covariance ``Q``): ``T <- T U``, ``P <- F P F^T + Q`` with ``F = Ad(U^-1)``, the
Jacobian of the composition.  Update with an absolute pose ``Z`` (covariance ``R``):
residual ``e = Log(Z^-1 T)``, ``H = dLog`` (the inverse right Jacobian, ~I), innovation
covariance ``S = H P H^T + R``, gate ``gamma = e^T S^-1 e < chi2``, gain
``K = P H^T S^-1``, ``T <- T Exp(-K e)``, Joseph form
``P <- (I - K H) P (I - K H)^T + K R K^T``.

Delayed states: the filter keeps the states, increments and applied measurements of
the last ``ekf.buffer_s`` seconds.  A measurement captured at odometry index ``k`` and
arriving at ``j > k`` updates the state at ``k``; the states ``k+1 .. j`` are then
re-propagated with the buffered increments, re-applying the measurements already used
there (their gate decisions are kept: causal decisions are final) and any widening of
the covariance a re-anchoring made there (``P_k <- P_k + W``).
"""

from __future__ import annotations

import numpy as np

from aeromap_fg import lie
from aeromap_fg.backend.base import Estimator, register_estimator
from aeromap_fg.backend.compose import chain


@register_estimator("ekf")
class DelayedStateEKF(Estimator):
    """Delayed-state SE(3) EKF; ``smoothed`` output is the causal one."""

    def _on_initialize(self, T0: np.ndarray, P0: np.ndarray) -> None:
        self._first = 0  # odometry index of the oldest buffered state
        self._T: list[np.ndarray] = [T0]
        self._P: list[np.ndarray] = [P0]
        self._applied: dict[int, list[tuple[np.ndarray, np.ndarray, float]]] = {}
        self._widened: dict[int, np.ndarray] = {}
        self._repropagated_steps = 0

    def _on_odometry(self, n: int) -> None:
        inc, Q = self.increments[n - 1], self.inc_covs[n - 1]
        self._T.append(self._T[-1] @ inc)
        self._P.append(lie.propagate_cov(self._P[-1], inc, Q))
        self._trim(n)

    def _on_odometry_block(self, t_to: np.ndarray, T: np.ndarray, cov: np.ndarray) -> None:
        """The same propagation for a run of steps: one batched chain (``backend.compose``)."""
        n0, n1 = self._append_block(t_to, T, cov)
        D, C = chain(T, cov, self._P[-1])
        Tn = self._T[-1] @ D
        self._T.extend(Tn)
        self._P.extend(C)
        self._record_causal_block(n0, Tn, {i: C[i - n0].copy() for i in self._causal_cov_due(n0, n1)})
        self._trim(n1 - 1)

    def _trim(self, n: int) -> None:
        t_oldest = self.times[n] - self.config.ekf.buffer_s
        # trim in blocks so that the amortised cost stays O(1) per step
        if self.times[self._first] >= t_oldest:
            return
        drop = min(int(np.searchsorted(self.times.view[self._first:], t_oldest)), len(self._T) - 1)
        if drop > 64 or (drop and drop * 4 > len(self._T)):
            del self._T[:drop]
            del self._P[:drop]
            for book in (self._applied, self._widened):
                for i in [i for i in book if i < self._first + drop]:
                    del book[i]
            self._first += drop

    def _oldest_index(self) -> int:
        t_oldest = self.times[self.times.n - 1] - self.config.ekf.buffer_s
        i = self._first + int(np.searchsorted(self.times.view[self._first:], t_oldest))
        return min(i, self.times.n - 1)

    def _predict(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        i = k - self._first
        return self._T[i], self._P[i]

    def _update(self, i: int, Z: np.ndarray, R: np.ndarray) -> None:
        T, P = self._T[i], self._P[i]
        e, H = lie.logmap_with_jacobian(lie.inv_T(Z) @ T)
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T  # P H^T S^-1 (S, P symmetric)
        self._T[i] = lie.orthonormalize(T @ lie.exp_se3(-K @ e))
        A = np.eye(6) - K @ H
        P_new = A @ P @ A.T + K @ R @ K.T
        self._P[i] = 0.5 * (P_new + P_new.T)

    def _repropagate(self, k: int) -> None:
        n = self.times.n - 1
        if n <= k:
            return
        # between two indices with a widening or an applied measurement the states are a
        # plain odometry chain: composed in one batch from the state before it
        marks = sorted(i for i in {*self._widened, *self._applied} if k < i <= n)
        start = k
        for end in [*marks, n]:
            if end > start:
                a, b = start + 1 - self._first, end + 1 - self._first
                D, C = chain(self.increments.view[start:end], self.inc_covs.view[start:end],
                             self._P[a - 1])
                self._T[a:b] = list(self._T[a - 1] @ D)
                self._P[a:b] = list(C)
            if end in self._widened:
                i = end - self._first
                self._P[i] = self._P[i] + self._widened[end]
            for Z, R, _ in self._applied.get(end, ()):
                self._update(end - self._first, Z, R)
            start = end
        self._repropagated_steps += n - k

    def _apply(self, k: int, Z: np.ndarray, R: np.ndarray, gamma: float, accepted: bool) -> None:
        w = self._robust_weight(gamma)
        R_eff = R / w
        self._update(k - self._first, Z, R_eff)
        self._applied.setdefault(k, []).append((Z, R_eff, gamma))
        self._repropagate(k)

    def _widen(self, k: int, extra: np.ndarray) -> bool:
        i = k - self._first
        self._P[i] = self._P[i] + extra
        # remembered, so that a re-propagation from an older late measurement keeps it
        self._widened[k] = self._widened.get(k, 0.0) + extra
        self._repropagate(k)
        return True

    def _current(self, with_cov: bool) -> tuple[np.ndarray, np.ndarray | None]:
        return self._T[-1], (self._P[-1].copy() if with_cov else None)

    def _smoothed_poses(self) -> np.ndarray:
        return self.causal_poses.view  # (``trajectory`` copies it unless told not to)

    def smoothed_covariances(self):
        return self.causal_covariances()

    def _extra_stats(self) -> dict:
        return {"repropagated_steps": int(self._repropagated_steps), "buffer_s": self.config.ekf.buffer_s}
