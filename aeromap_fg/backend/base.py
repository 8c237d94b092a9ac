"""The estimator interface shared by ``ekf``, ``fixed-lag`` and ``isam2``, and its registry.

An estimator receives odometry steps (in time order) and absolute pose measurements
(in *arrival* order: a measurement captured at ``t_capture`` may arrive later, after
further odometry).  The base class owns everything the three estimators must do the
same way, so that their outputs differ only by the estimation method:

* the odometry timeline (one entry per odometry time, its increment and covariance);
* measurement association: a measurement is attached to the odometry time nearest its
  capture time; when they differ it is moved there along the odometry increment
  (``Z_k = Z @ D``), its covariance transported and widened by that fraction of the
  increment's covariance;
* the effective measurement noise ``R = cov_scale * cov + diag(floor)``
  (``MeasurementNoise.apply``);
* the chi2 gate on ``gamma = e^T (H P H^T + R)^-1 e`` with ``e = Log(Z^-1 T_k)``
  against the estimator's predicted marginal covariance ``P`` at the capture time;
* re-acquisition: when the estimate is lost (horizontal sigma too large, or refusals
  for too long a time) single measurements are no longer trusted; the estimate is
  re-anchored only on several fixes that agree with each other through the odometry
  between them (``ReacquireConfig``), which a burst of outliers cannot fake;
* the causal record (the estimate of each odometry time while it was the newest),
  statistics and per-update timings.

Subclasses implement the ``_hook`` methods.  Adding an estimator::

    from aeromap_fg.backend import Estimator, register_estimator

    @register_estimator("my-filter")
    class MyFilter(Estimator):
        ...  # implement _on_initialize, _on_odometry, _predict, _apply, _widen,
             # _current, _oldest_index, _smoothed_poses

``_on_odometry(n)`` is called after index ``n`` is appended; the step that reached it is
``increments[n - 1]`` with covariance ``inc_covs[n - 1]`` (``increments[i]`` is the step
from index i to i + 1).

or expose the class in the ``aeromap_fg.estimators`` entry-point group of a package.
"""

from __future__ import annotations

import bisect
import math
import time
from typing import Callable

import numpy as np

from aeromap_fg import lie
from aeromap_fg.backend.compose import compose
from aeromap_fg.backend.config import BackendConfig, as_config
from aeromap_fg.backend.records import FuseStats, TimingSummary, UpdateEvent
from aeromap_fg.errors import InputError
from aeromap_fg.io.covariance import check_covariance
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.plugins import ESTIMATORS
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement

ENTRY_POINT_GROUP = ESTIMATORS.group
TIME_TOL = 1e-6

def register_estimator(name: str) -> Callable[[type["Estimator"]], type["Estimator"]]:
    """Class decorator: make an Estimator subclass available to ``make_estimator(name)``."""
    return ESTIMATORS.register(name)


def available_estimators() -> list[str]:
    """Names accepted by ``make_estimator`` (built-ins and entry points)."""
    return ESTIMATORS.names()


def make_estimator(name: str, config: BackendConfig | dict | None = None) -> "Estimator":
    """Build the estimator registered under ``name`` with ``config`` (defaults if None)."""
    return ESTIMATORS.get(name)(as_config(config))


def _validate_pose(T: np.ndarray, where: str) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"{where}: pose must be a finite 4x4 matrix")
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - _I3).max())
    if err > 1e-5 or np.linalg.det(R) < 0 or float(np.abs(T[3] - _LAST_ROW).max()) > 1e-9:
        raise InputError(f"{where}: pose is not a rigid transform (rotation not orthonormal)")
    return T if err < 1e-12 else lie.orthonormalize(T)


def _validate_cov(cov: np.ndarray, where: str, allow_psd: bool = False) -> np.ndarray:
    # the package's one covariance check (aeromap_fg.io.covariance), so the back end accepts what the readers accept
    return check_covariance(cov, where, semidefinite=allow_psd)


_I3 = np.eye(3)
_UPPER = np.triu_indices(6, 1)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def _rigid(D: np.ndarray) -> np.ndarray:
    """``D`` re-orthonormalised only where a chain of products has drifted (> 1e-12)."""
    R = D[:3, :3]
    return D if float(np.abs(R.T @ R - _I3).max()) < 1e-12 else lie.orthonormalize(D)


class OdometryBlock:
    """Odometry steps as arrays (``t_from``, ``t_to`` (m,), ``T`` (m,4,4), ``cov`` (m,6,6)):
    the input of ``Estimator.add_odometry_block``, validated in a few array operations."""

    def __init__(self, t_from: np.ndarray, t_to: np.ndarray, T: np.ndarray, cov: np.ndarray,
                 names: Callable[[int], str] | None = None, checked_after: float | None = None,
                 copy: bool = True):
        self.t_from = np.asarray(t_from, dtype=float)
        self.t_to = np.asarray(t_to, dtype=float)
        # a slice of a block already validated (``checked_after``: the time it continues) is
        # used as it is; anything else is copied, since validation normalises in place,
        # unless the caller gives its arrays away (``copy=False``: 100 MB on a long flight)
        keep = checked_after is not None or not copy
        self.T = np.asarray(T, dtype=float) if keep else np.array(T, dtype=float)
        self.cov = np.asarray(cov, dtype=float) if keep else np.array(cov, dtype=float)
        self._names = names
        self._checked_after = checked_after

    @classmethod
    def from_steps(cls, steps: list[OdometryStep], offset: int = 0) -> "OdometryBlock":
        """From ``OdometryStep``s; ``offset``: index of the first in the caller's list (for messages)."""
        return cls([s.t_from for s in steps], [s.t_to for s in steps], [s.T_from_to for s in steps],
                   [s.cov_xi for s in steps], lambda i: f"odometry step {offset + i} (t_to={steps[i].t_to})")

    def __len__(self) -> int:
        return len(self.t_to)

    def step(self, i: int) -> OdometryStep:
        return OdometryStep(float(self.t_from[i]), float(self.t_to[i]), self.T[i], self.cov[i])

    def where(self, i: int) -> str | None:
        return self._names(i) if self._names else None

    def valid(self, t_new: float) -> bool:
        """What ``add_odometry`` checks, for every step; rotations within 1e-12 of orthonormal
        kept, others re-orthonormalised, covariances symmetrised (as ``add_odometry`` does)."""
        m = len(self.t_to)
        if self._checked_after is not None and self._checked_after == t_new:
            return True
        if self.T.shape != (m, 4, 4) or self.cov.shape != (m, 6, 6) or self.t_from.shape != (m,):
            return False
        tf, tt = self.t_from, self.t_to
        if not (np.isfinite(tf).all() and np.isfinite(tt).all() and (tt > tf).all()):
            return False
        prev = np.r_[t_new, tt[:-1]]
        if (np.abs(tf - prev) > TIME_TOL * np.maximum(1.0, np.abs(prev))).any():
            return False
        if not self.cov.flags.writeable:  # symmetrised in place below
            self.cov = self.cov.copy()
        # chunk by chunk: the temporaries stay small (reused by the allocator), where whole
        # arrays of a long flight would be fresh memory on each call (system time)
        for s in range(0, m, VALID_CHUNK):
            if not _valid_steps(self.T[s:s + VALID_CHUNK], self.cov[s:s + VALID_CHUNK]):
                return False
        return True


#: steps ``OdometryBlock.valid`` checks at once (temporaries of ~1 MB)
VALID_CHUNK = 4096


def _valid_steps(T: np.ndarray, C: np.ndarray) -> bool:
    """``OdometryBlock.valid``'s checks of poses ``T`` (m,4,4) and covariances ``C`` (m,6,6),
    normalising both in place (rotations off orthonormal by 1e-12 or more re-orthonormalised,
    covariances not exactly symmetric averaged with their transpose)."""
    if not np.isfinite(T).all() or np.abs(T[:, 3] - _LAST_ROW).max() > 1e-9:
        return False
    R = T[:, :3, :3]
    err = np.abs(R.swapaxes(1, 2) @ R - _I3).max(axis=(1, 2))
    if (err > 1e-5).any() or (np.linalg.det(R) < 0).any():
        return False
    for i in np.flatnonzero(err >= 1e-12):
        T[i] = lie.orthonormalize(T[i])
    if not np.isfinite(C).all():
        return False
    # symmetric: compared above against below the diagonal; exactly symmetric needs no averaging
    up, low = C[:, _UPPER[0], _UPPER[1]], C[:, _UPPER[1], _UPPER[0]]
    if not np.array_equal(up, low):
        scale = np.maximum(np.abs(C).max(axis=(1, 2)), 1e-300)
        if (np.abs(up - low).max(axis=1) > 1e-6 * scale).any():
            return False
        C[...] = 0.5 * (C + C.swapaxes(1, 2))
    try:
        np.linalg.cholesky(C)
    except np.linalg.LinAlgError:  # some only semi-definite: the one check decides each
        for i in range(len(C)):
            try:
                np.linalg.cholesky(C[i])
            except np.linalg.LinAlgError:
                try:
                    C[i] = _validate_cov(C[i], "odometry", allow_psd=True)
                except InputError:
                    return False
    return True


def _is_float_array(a) -> bool:
    return isinstance(a, np.ndarray) and a.dtype == np.float64


def valid_as_given(measurements: list[PoseMeasurement]) -> np.ndarray:
    """Which measurements ``add_pose`` would accept unchanged, checked as arrays: status
    ``ok``, finite capture time, a rotation within 1e-12 of orthonormal (det > 0, last row
    [0 0 0 1]) and an exactly symmetric positive definite covariance.  The others are
    for ``add_pose`` itself (it normalises them, or names what is wrong)."""
    n = len(measurements)
    ok = np.zeros(n, dtype=bool)
    if n == 0:
        return ok
    try:
        T = np.asarray([m.T_world_body for m in measurements], dtype=float)
        C = np.asarray([m.cov_xi for m in measurements], dtype=float)
    except (ValueError, TypeError):  # ragged or not numeric: one by one
        return ok
    if T.shape != (n, 4, 4) or C.shape != (n, 6, 6):
        return ok
    t = np.fromiter((m.t_capture for m in measurements), float, n)
    ok = np.fromiter((m.status == "ok" and _is_float_array(m.T_world_body) and _is_float_array(m.cov_xi)
                      for m in measurements), bool, n) & np.isfinite(t)
    ok &= np.isfinite(T).all(axis=(1, 2)) & np.isfinite(C).all(axis=(1, 2))
    T, C = np.where(ok[:, None, None], T, np.eye(4)), np.where(ok[:, None, None], C, np.eye(6))
    R = T[:, :3, :3]
    ok &= np.abs(R.swapaxes(1, 2) @ R - _I3).max(axis=(1, 2)) < 1e-12
    ok &= (np.abs(T[:, 3] - _LAST_ROW).max(axis=1) <= 1e-9) & (np.linalg.det(R) > 0)
    ok &= (C == C.swapaxes(1, 2)).all(axis=(1, 2))
    # positive definite: Cholesky of the lot, or where that fails, one by one
    try:
        np.linalg.cholesky(np.where(ok[:, None, None], C, np.eye(6)))
    except np.linalg.LinAlgError:
        for i in np.flatnonzero(ok):
            try:
                np.linalg.cholesky(C[i])
            except np.linalg.LinAlgError:
                ok[i] = False
    return ok


class _Grow:
    """Append-only array with amortised O(1) growth (the odometry timeline is long).

    ``adopt`` lends it the rows it is about to be given (the odometry of a whole flight,
    100 MB): appending exactly those rows, in order, then copies nothing; anything else
    first copies what it holds into storage of its own."""

    def __init__(self, shape: tuple[int, ...], capacity: int = 1024):
        self._data = np.empty((capacity, *shape))
        self._lent = False  # _data is an adopted array (never written here)
        self.n = 0

    def reserve(self, capacity: int) -> None:
        if capacity > len(self._data) and not self._lent:
            self._own(capacity)

    def _own(self, capacity: int) -> None:
        data = np.empty((max(capacity, self.n), *self._data.shape[1:]))
        data[: self.n] = self._data[: self.n]
        self._data, self._lent = data, False

    def adopt(self, rows: np.ndarray) -> None:
        """Take ``rows`` as the storage of the next ``len(rows)`` entries (only while empty,
        of the same row shape and dtype; otherwise a no-op)."""
        if self.n == 0 and rows.shape[1:] == self._data.shape[1:] and rows.dtype == self._data.dtype:
            self._data, self._lent = rows, True

    def _is_next(self, values: np.ndarray, rows: bool = True) -> bool:
        """Whether ``values`` are the adopted rows from ``n`` on (``rows=False``: the one row
        ``n``), in place."""
        d = self._data
        lead = 1 if rows else 0
        return (isinstance(values, np.ndarray) and values.dtype == d.dtype
                and values.strides[lead:] == d.strides[1:] and values.shape[lead:] == d.shape[1:]
                and (not rows or values.strides[0] == d.strides[0])
                and (len(values) if rows else 1) <= len(d) - self.n
                and values.ctypes.data == d.ctypes.data + self.n * d.strides[0])

    def append(self, value: np.ndarray) -> None:
        if self._lent:
            if self._is_next(value, rows=False):
                self.n += 1
                return
            self._own(2 * self.n + 1)
        if self.n == len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self.n] = value
        self.n += 1

    def extend(self, values: np.ndarray) -> None:
        m = len(values)
        if self._lent:
            if self._is_next(values):
                self.n += m
                return
            self._own(max(2 * self.n, self.n + m))
        if self.n + m > len(self._data):
            self.reserve(max(2 * len(self._data), self.n + m))
        self._data[self.n:self.n + m] = values
        self.n += m

    def __getitem__(self, i):
        if isinstance(i, (int, np.integer)):
            # normalised over the rows held: on adopted storage a negative index would
            # otherwise count from the end of rows not yet appended
            i = range(self.n)[i]  # IndexError out of range
            return self._data[i]
        return self.view[i]

    def __setitem__(self, i, value):
        if self._lent:
            self._own(len(self._data))
        self.view[i] = value

    @property
    def view(self) -> np.ndarray:
        return self._data[: self.n]


class Estimator:
    """Base class: see the module docstring for what it does and what subclasses add."""

    name = "base"
    #: smoothers may add gate-refused measurements with a robust kernel
    can_use_refused = False
    #: clock of the per-update timings (wall clock; a benchmark on a shared machine may
    #: set ``time.process_time`` to time CPU only)
    timer = staticmethod(time.perf_counter)

    def __init__(self, config: BackendConfig):
        self.config = config
        self.times = _Grow(())
        # the odometry timeline: times[i] for i = 0 .. n; increments[i] / inc_covs[i] are
        # the step from index i to i + 1 (i = 0 .. n-1)
        self.increments = _Grow((4, 4))
        self.inc_covs = _Grow((6, 6))
        self.causal_poses = _Grow((4, 4))
        self.causal_cov_index: list[int] = []
        self.causal_covs: list[np.ndarray] = []
        self._pending: list[PoseMeasurement] = []
        self._initialized = False
        self._t_last_accept = -math.inf  # capture time of the newest accepted measurement
        self._candidates: list[dict] = []  # measurements held while lost (see _reacquire)
        self._cand_index = 0  # the odometry index all candidates are moved to
        self._lost_since: float | None = None
        self._last_cov_record_t = -math.inf
        self.gammas: list[float] = []
        self.counts = {"received": 0, "accepted": 0, "rejected": 0, "held": 0, "dropped_late": 0,
                       "dropped_before_start": 0, "deferred": 0, "lost_episodes": 0, "reanchors": 0,
                       "reanchor_widenings": 0, "refused_added_robust": 0}
        self.reanchors: list[dict] = []  # per re-anchoring: time, fixes used, span, time lost
        self._max_assoc_offset = 0.0
        self._update_s: list[float] = []
        self._odom_s: list[float] = []
        self.events: list[UpdateEvent] = []  # one per measurement offered, in arrival order

    # ------------------------------------------------------------------ public API
    def initialize(self, initial: Estimate) -> None:
        """Set the first pose (time, pose, covariance; config sigmas when cov is None)."""
        if self._initialized:
            raise InputError("estimator already initialized")
        T0 = _validate_pose(initial.T_world_body, "initial estimate")
        if initial.cov_xi is None:
            c = self.config
            sig = np.r_[[math.radians(c.initial_sigma_rot_deg)] * 3, [c.initial_sigma_pos_m] * 3]
            P0 = np.diag(sig**2)
        else:
            P0 = _validate_cov(initial.cov_xi, "initial estimate")
        if not math.isfinite(initial.t):
            raise InputError("initial estimate: non-finite time")
        self.times.append(float(initial.t))
        self._t_last_accept = float(initial.t)
        self._on_initialize(T0, P0)
        self._initialized = True
        self._record_causal(force_cov=True)

    def add_odometry(self, step: OdometryStep, where: str | None = None) -> None:
        """Append the increment from the newest time ``t_from`` to ``t_to``."""
        self._require_init()
        where = where or f"odometry step t_from={step.t_from}"
        t_new = self.times[self.times.n - 1]
        if not (math.isfinite(step.t_from) and math.isfinite(step.t_to)):
            raise InputError(f"{where}: non-finite time")
        if abs(step.t_from - t_new) > TIME_TOL * max(1.0, abs(t_new)):
            raise InputError(f"{where}: t_from {step.t_from} does not continue the newest time {t_new}")
        if step.t_to <= step.t_from:
            raise InputError(f"{where}: t_to {step.t_to} is not after t_from {step.t_from}")
        inc = _validate_pose(step.T_from_to, where)
        Q = _validate_cov(step.cov_xi, where, allow_psd=True)
        self._add_checked(float(step.t_to), inc, Q)

    def _add_checked(self, t_to: float, inc: np.ndarray, Q: np.ndarray) -> None:
        """One validated step: append, run the estimator, handle what became ready, record."""
        step_t_to = t_to
        t0 = self.timer()
        self.times.append(t_to)
        self.increments.append(inc)
        self.inc_covs.append(Q)
        self._on_odometry(self.times.n - 1)
        self._odom_s.append(self.timer() - t0)
        if self._pending and self._pending[0].t_capture <= step_t_to + TIME_TOL:
            ready = [m for m in self._pending if m.t_capture <= step_t_to + TIME_TOL]
            self._pending = [m for m in self._pending if m.t_capture > step_t_to + TIME_TOL]
            for m in ready:
                self._handle(m)
        self._record_causal()

    def add_odometry_block(self, steps: "OdometryBlock") -> None:
        """Append many steps at once: the same result as ``add_odometry`` one by one.

        The block is validated as arrays; a block with any bad step is replayed step by
        step, so that the error names the step and the good steps before it are kept,
        as with ``add_odometry``.  Steps are handed to ``_on_odometry_block`` in chunks
        that end where a deferred measurement becomes ready (it is then handled exactly
        as ``add_odometry`` would, before the causal record of that step).
        """
        self._require_init()
        m = len(steps.t_to)
        if m == 0:
            return
        t_new = self.times[self.times.n - 1]
        if not steps.valid(t_new):
            for i in range(m):
                self.add_odometry(steps.step(i), where=steps.where(i))
            return
        i = 0
        while i < m:
            if self._pending:
                tc = self._pending[0].t_capture - TIME_TOL
                j = int(np.searchsorted(steps.t_to[i:], tc, side="left")) + i  # first step that makes it ready
            else:
                j = m
            if j > i:  # steps i .. j-1: nothing becomes ready
                t0 = self.timer()
                self._on_odometry_block(steps.t_to[i:j], steps.T[i:j], steps.cov[i:j])
                dt = (self.timer() - t0) / (j - i)
                self._odom_s.extend([dt] * (j - i))
            if j < m:  # step j: a deferred measurement is ready after it
                self._add_checked(float(steps.t_to[j]), steps.T[j], steps.cov[j])
            i = j + 1

    def _on_odometry_block(self, t_to: np.ndarray, T: np.ndarray, cov: np.ndarray) -> None:
        """Hook: append validated steps, run them and record the causal estimate of each (no
        measurement becomes ready in between).  This default does it step by step (hooks
        see the newest step as ``times.n - 1``); estimators override it with array code
        that starts with ``_append_block``."""
        for i in range(len(t_to)):
            self.times.append(float(t_to[i]))
            self.increments.append(T[i])
            self.inc_covs.append(cov[i])
            self._on_odometry(self.times.n - 1)
            self._record_causal()

    def _append_block(self, t_to: np.ndarray, T: np.ndarray, cov: np.ndarray) -> tuple[int, int]:
        """Append the steps to the timeline at once; their index range (n0, n1)."""
        n0 = self.times.n
        self.times.extend(t_to)
        self.increments.extend(T)
        self.inc_covs.extend(cov)
        return n0, self.times.n

    def _causal_cov_due(self, n0: int, n1: int) -> list[int]:
        """Indices in n0 .. n1-1 at which ``_record_causal`` would record a covariance."""
        rec = self.config.covariance_record_s
        times = self.times.view
        out = []
        last = self._last_cov_record_t
        i = n0
        while i < n1:
            i = int(np.searchsorted(times[i:n1], last + rec - TIME_TOL, side="left")) + i
            if i >= n1:
                break
            out.append(i)
            last = times[i]
            i += 1
        return out

    def _record_causal_block(self, n0: int, poses: np.ndarray, covs: dict[int, np.ndarray]) -> None:
        """Causal record of steps n0 .. n0+len(poses)-1 (none of them already recorded);
        ``covs``: the covariances at the indices ``_causal_cov_due`` named."""
        self.causal_poses.extend(poses)
        for i in sorted(covs):
            self.causal_cov_index.append(i)
            self.causal_covs.append(covs[i])
            self._last_cov_record_t = self.times[i]

    def add_pose(self, measurement: PoseMeasurement, where: str | None = None) -> bool:
        """Offer an absolute pose measurement; returns whether it was accepted by the gate.

        A measurement captured after the newest odometry time is held until the
        odometry reaches its capture time (``False`` now; its outcome is in ``stats()``).
        """
        self._require_init()
        m = measurement
        where = where or f"measurement t_capture={m.t_capture}"
        if m.status != "ok":
            return False
        if not math.isfinite(m.t_capture):
            raise InputError(f"{where}: non-finite capture time")
        T = _validate_pose(m.T_world_body, where)
        cov = _validate_cov(m.cov_xi, where)
        return self.add_checked_pose(PoseMeasurement(m.t_capture, T, cov, m.t_arrival, m.status, m.extras))

    def add_checked_pose(self, m: PoseMeasurement) -> bool:
        """``add_pose`` without its checks, for a measurement that passed them: normalised by
        ``add_pose`` itself, or one ``valid_as_given`` found the checks would leave unchanged
        (status ``ok``, rigid to 1e-12, exactly symmetric positive definite covariance).

        ``fuse`` calls it for the latter only where ``add_pose`` is this class's: an
        estimator that overrides ``add_pose`` gets every measurement through its own."""
        self.counts["received"] += 1
        if m.t_capture > self.times[self.times.n - 1] + TIME_TOL:
            self.counts["deferred"] += 1
            self._pending.append(m)
            self._pending.sort(key=lambda x: x.t_capture)
            return False
        accepted = self._handle(m)
        self._record_causal()
        return accepted

    def current(self) -> Estimate:
        """The causal estimate at the newest odometry time, with its marginal covariance."""
        self._require_init()
        T, P = self._current(with_cov=True)
        return Estimate(float(self.times[self.times.n - 1]), T, P)

    def trajectory(self, output: str = "causal", copy: bool = True) -> Trajectory:
        """``causal``: each odometry time's estimate when it was newest; ``smoothed``: final.

        ``copy=False``: the arrays may be the estimator's own record (no copy of a long
        flight's poses), for a caller done with the estimator (``fuse``, after ``finish``)."""
        self._require_init()
        times = self.times.view.copy() if copy else self.times.view
        if output == "causal":
            self._complete_causal()
            return Trajectory(times, self.causal_poses.view.copy() if copy else self.causal_poses.view)
        if output == "smoothed":
            poses = self._smoothed_poses()
            if copy and np.may_share_memory(poses, self.causal_poses.view):  # a filter's: its causal record
                poses = poses.copy()
            return Trajectory(times, poses)
        raise InputError(f"trajectory output must be 'causal' or 'smoothed', not {output!r}")

    def reserve(self, n_odometry: int) -> None:
        """Pre-allocate the timeline for ``n_odometry`` steps (avoids growth pauses online)."""
        for arr in (self.times, self.causal_poses):
            arr.reserve(n_odometry + 1)
        for arr in (self.increments, self.inc_covs):
            arr.reserve(n_odometry)

    def adopt_odometry(self, T: np.ndarray, cov: np.ndarray) -> None:
        """Lend the timeline the validated steps it is about to be given (``T`` (m,4,4),
        ``cov`` (m,6,6), in order, from the first step on, as ``add_odometry_block``s of
        slices of these arrays): it keeps them in place instead of copying them (no fresh
        memory for a long flight's 100 MB).  The arrays must not change while the estimator
        is in use; a step given otherwise makes it copy what it holds first."""
        self.increments.adopt(T)
        self.inc_covs.adopt(cov)

    def finish(self) -> None:
        """End of the flight: fixes still kept as evidence are refused (a smoother may add
        them robustly), then a smoother converges its final estimate (``_on_finish``).

        Does not change the causal record."""
        self._discard_candidates(lambda c: True)
        self._on_finish()

    def _on_finish(self) -> None:
        """Hook: converge the final estimate (no-op for filters)."""

    def _complete_causal(self) -> None:
        """Hook: an estimator that defers composing its causal record (the graph smoothers)
        completes ``causal_poses`` / ``causal_covs`` here, before they are read."""

    def causal_covariances(self) -> tuple[np.ndarray, np.ndarray]:
        """(times, (M,6,6)) marginal covariances of the causal estimate, every covariance_record_s."""
        self._complete_causal()
        idx = np.asarray(self.causal_cov_index, dtype=int)
        return self.times.view[idx].copy(), np.asarray(self.causal_covs).reshape(-1, 6, 6)

    def smoothed_covariances(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(times, covs) of the smoothed output where the estimator provides them."""
        return None

    def stats(self) -> dict:
        """Counts, gate statistics, timings (ms) and estimator-specific details (``FuseStats``, as a dict)."""
        return self.fuse_stats().to_dict()

    def fuse_stats(self) -> FuseStats:
        """The run's statistics as a record."""
        g = np.asarray(self.gammas) if self.gammas else np.zeros(0)
        finite = g[np.isfinite(g)]
        return FuseStats(
            estimator=self.name, n_odometry=int(self.times.n - 1),
            duration_s=float(self.times[self.times.n - 1] - self.times[0]) if self.times.n else 0.0,
            counts=dict(self.counts), pending=len(self._pending),
            gate={"chi2": self.config.gate.chi2, "gamma_median": float(np.median(finite)) if finite.size else None,
                  "gamma_p95": float(np.percentile(finite, 95)) if finite.size else None,
                  "accept_rate": (self.counts["accepted"] / max(1, self.counts["accepted"] + self.counts["rejected"]))},
            reacquire={"lost_sigma_m": self.config.reacquire.lost_sigma_m,
                       "lost_after_s": self.config.reacquire.lost_after_s, "log": list(self.reanchors)},
            max_association_offset_s=self._max_assoc_offset,
            update_ms=TimingSummary.of(self._update_s), odometry_ms=TimingSummary.of(self._odom_s),
            extra=self._extra_stats())

    def update_times(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-call wall times in seconds: (pose updates, odometry steps)."""
        return np.asarray(self._update_s), np.asarray(self._odom_s)

    # ------------------------------------------------------------------ shared logic
    def _require_init(self) -> None:
        if not self._initialized:
            raise InputError("estimator not initialized: call initialize(Estimate) first")

    def _effective_R(self, cov: np.ndarray) -> np.ndarray:
        return self.config.measurement.apply(cov)

    def _associate(self, m: PoseMeasurement) -> tuple[int, np.ndarray, np.ndarray] | None:
        """(index, Z moved to that odometry time, its covariance), None before the start."""
        times = self.times.view
        t = m.t_capture
        if t < times[0] - TIME_TOL:
            return None
        j = bisect.bisect_left(times, t)  # times[j-1] < t <= times[j]
        if j >= len(times):
            j = len(times) - 1
        k = j if (j == 0 or abs(times[j] - t) <= abs(t - times[j - 1])) else j - 1
        Z = m.T_world_body
        R = self._effective_R(m.cov_xi)
        dt = times[k] - t
        self._max_assoc_offset = max(self._max_assoc_offset, abs(dt))
        if abs(dt) <= TIME_TOL:
            return k, Z, R
        if dt > 0:  # capture inside step k (t_{k-1} -> t_k): move forward by the rest of it
            s = dt / (times[k] - times[k - 1])
            D = lie.exp_se3(s * lie.log_se3(self.increments[k - 1]))
            Q = s * self.inc_covs[k - 1]
            return k, Z @ D, lie.propagate_cov(R, D, Q)
        if k + 1 >= len(times):  # cannot happen: capture after the newest time is deferred
            return k, Z, R
        s = -dt / (times[k + 1] - times[k])  # capture inside step k+1: move back
        D_inv = lie.inv_T(lie.exp_se3(s * lie.log_se3(self.increments[k])))
        Q = s * self.inc_covs[k]
        return k, Z @ D_inv, lie.propagate_cov(R, D_inv, Q)

    @staticmethod
    def _gate_stat(T: np.ndarray, P: np.ndarray, Z: np.ndarray, R: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        e, H = lie.logmap_with_jacobian(lie.inv_T(Z) @ T)
        S = H @ P @ H.T + R
        try:
            gamma = float(e @ np.linalg.solve(S, e))
        except np.linalg.LinAlgError:
            gamma = math.inf
        return gamma, e, H

    def _robust_weight(self, gamma: float) -> float:
        rc = self.config.robust
        d = math.sqrt(max(gamma, 0.0))
        if rc.kernel == "huber":
            return 1.0 if d <= rc.k else rc.k / d
        if rc.kernel == "cauchy":
            return 1.0 / (1.0 + (d / rc.k) ** 2)
        return 1.0

    def _handle(self, m: PoseMeasurement) -> bool:
        t0 = self.timer()
        event = UpdateEvent(float(m.t_capture), float(m.arrival))
        assoc = self._associate(m)
        if assoc is None:
            self.counts["dropped_before_start"] += 1
            event.outcome = "before_start"
            self.events.append(event)
            return False
        k, Z, R = assoc
        event.index = k
        if k < self._oldest_index():
            self.counts["dropped_late"] += 1
            event.outcome = "dropped_late"
            self.events.append(event)
            self._update_s.append(self.timer() - t0)
            return False
        gate = self.config.gate
        T_k, P_k = self._predict(k)
        gamma, _, _ = self._gate_stat(T_k, P_k, Z, R)
        self.gammas.append(gamma)
        event.gamma = gamma
        self.events.append(event)
        passes = gate.chi2 <= 0 or gamma < gate.chi2
        fix = {"t": float(m.t_capture), "k": k, "Z": Z, "R": R, "gamma": gamma, "event": event}
        accepted = False
        if not self.reacquires:
            if passes:
                self._accept(fix)
                accepted = True
            else:
                self._refuse(fix)
        elif self._is_lost(fix["t"], T_k, P_k, passes):
            accepted = self._reacquire(fix)
        elif passes:
            self._accept(fix)
            accepted = True
            self._discard_candidates(lambda c: True)  # the run of refusals is broken
        else:
            self._refuse(fix)
            self._add_candidate(fix)  # evidence, should the estimate turn out to be lost
        self._update_s.append(self.timer() - t0)
        return accepted

    def _accept(self, fix: dict) -> None:
        self.counts["accepted"] += 1
        self._t_last_accept = max(self._t_last_accept, fix["t"])
        self._lost_since = None
        fix["event"].outcome = "accepted"
        self._apply(fix["k"], fix["Z"], fix["R"], fix["gamma"], accepted=True)

    def _refuse(self, fix: dict) -> None:
        self.counts["rejected"] += 1
        fix["counted"] = "rejected"
        fix["event"].outcome = "rejected"

    def _add_refused_robust(self, fix: dict) -> None:
        """Smoothers may keep a refused fix under a robust kernel (once it is no candidate)."""
        if self.can_use_refused and self.config.robust.refused_to_smoother and self.config.robust.kernel != "none" \
                and fix["k"] >= self._oldest_index():
            self.counts["refused_added_robust"] += 1
            self._apply(fix["k"], fix["Z"], fix["R"], fix["gamma"], accepted=False)

    # ------------------------------------------------------------------ re-acquisition
    @staticmethod
    def horizontal_sigma(T: np.ndarray, P: np.ndarray) -> float:
        """Largest 1-sigma of the world-frame horizontal position under ``P`` (right errors)."""
        Rw = T[:3, :3]
        C = Rw @ P[3:, 3:] @ Rw.T  # position error in the world frame is R @ d_t
        a, b, c = float(C[0, 0]), 0.5 * float(C[0, 1] + C[1, 0]), float(C[1, 1])
        top = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)  # larger eigenvalue of the 2x2 block
        return math.sqrt(max(top, 0.0))

    @property
    def reacquires(self) -> bool:
        """Whether ``add_pose`` re-acquires a lost estimate (``reacquire.enabled`` and the gate
        on): otherwise every fix that passes the gate, or every fix without one, goes in."""
        return bool(self.config.reacquire.enabled and self.config.gate.chi2 > 0)

    def is_lost(self, t: float, T: np.ndarray, P: np.ndarray) -> bool:
        """Whether a frame captured at ``t`` without a fix that passes the gate finds the
        estimator lost at its prediction ``T``, ``P`` (the rule of ``add_pose``'s
        re-acquisition, docs/reacquisition.md); changes no state."""
        return self._lost_rule(t, T, P, passes=False)

    def _lost_rule(self, t: float, T_k: np.ndarray, P_k: np.ndarray, passes: bool) -> bool:
        rc = self.config.reacquire
        # A wide prediction opens the gate to outliers: then only agreeing fixes count.  A
        # tight one that passes the gate is the gate's business (it ends a lost episode);
        # a refusal counts once refusals have lasted lost_after_s (or the episode began).
        wide = self.horizontal_sigma(T_k, P_k) > rc.lost_sigma_m
        return bool(wide or (not passes and (self._lost_since is not None
                                             or t - self._t_last_accept >= rc.lost_after_s - TIME_TOL)))

    def _is_lost(self, t: float, T_k: np.ndarray, P_k: np.ndarray, passes: bool) -> bool:
        """``_lost_rule``, opening a lost episode where it begins."""
        lost = self._lost_rule(t, T_k, P_k, passes)
        if lost and self._lost_since is None:
            self._lost_since = t
            self.counts["lost_episodes"] += 1
        return bool(lost)

    def _add_candidate(self, fix: dict) -> list[dict]:
        """Keep ``fix`` as evidence; return the kept fixes that agree with it.

        Every kept fix is moved along the odometry to one common index (``_cand_index``,
        the newest one's), its covariance widened by the odometry's, so that each
        agreement test is a chi2 test between two poses at the same time.
        """
        rc = self.config.reacquire
        self._discard_candidates(lambda c: c["t"] < fix["t"] - rc.window_s)
        k, Z, R = fix["k"], fix["Z"], fix["R"]
        q = rc.agree_odometry_scale
        if not self._candidates:
            self._cand_index = k
            fix["Zm"], fix["Rm"] = Z, R
        elif k >= self._cand_index:
            D, C = self._segment(self._cand_index, k)
            C = q * C
            for c in self._candidates:
                c["Zm"], c["Rm"] = c["Zm"] @ D, lie.propagate_cov(c["Rm"], D, C)
            self._cand_index = k
            fix["Zm"], fix["Rm"] = Z, R
        else:  # captured before the newest kept fix (latencies vary): move it forward
            D, C = self._segment(k, self._cand_index)
            fix["Zm"], fix["Rm"] = Z @ D, lie.propagate_cov(R, D, q * C)
        # a fix whose odometry to the common index is too uncertain agrees with anything:
        # it is no evidence (the odometry, not the fixes, would be doing the agreeing)
        def usable(c: dict) -> bool:
            return self.horizontal_sigma(c["Zm"], c["Rm"]) <= rc.agree_max_sigma_m

        scored = sorted((self._gate_stat(c["Zm"], c["Rm"], fix["Zm"], fix["Rm"])[0], i)
                        for i, c in enumerate(self._candidates) if usable(c)) if usable(fix) else []
        # the agreeing set must agree pairwise, not only with the newest fix (greedy, best first)
        agree: list[dict] = []
        for g, i in scored:
            if g >= rc.agree_chi2:
                break
            c = self._candidates[i]
            if all(self._gate_stat(a["Zm"], a["Rm"], c["Zm"], c["Rm"])[0] < rc.agree_chi2 for a in agree):
                agree.append(c)
        self._candidates.append(fix)
        return agree

    def _discard_candidates(self, which: Callable[[dict], bool]) -> None:
        """Drop kept fixes: a held one becomes refused; both may go to a smoother robustly."""
        keep = []
        for c in self._candidates:
            if not which(c):
                keep.append(c)
                continue
            if c["counted"] == "held":
                self.counts["held"] -= 1
                self._refuse(c)
            self._add_refused_robust(c)
        self._candidates = keep

    def _reacquire(self, fix: dict) -> bool:
        """Lost: hold the fix; re-anchor once enough kept fixes agree through the odometry."""
        rc = self.config.reacquire
        agree = self._add_candidate(fix)
        fix["counted"] = "held"
        fix["event"].outcome = "held"
        self.counts["held"] += 1
        cluster = sorted([*agree, fix], key=lambda c: c["t"])
        span = cluster[-1]["t"] - cluster[0]["t"]
        if len(cluster) < rc.min_fixes or span < rc.min_span_s - TIME_TOL:
            return False
        self._reanchor(cluster)
        return True

    def _reanchor(self, cluster: list[dict]) -> None:
        """Widen the covariance at the oldest usable agreeing fix until it passes the gate,
        then apply every usable agreeing fix in time order (the others were only evidence)."""
        chi2 = self.config.gate.chi2
        oldest = self._oldest_index()
        usable = sorted((c for c in cluster if c["k"] >= oldest), key=lambda c: (c["k"], c["t"]))
        anchor = None
        for c in usable:
            T_k, P_k = self._predict(c["k"])
            gamma, e, _ = self._gate_stat(T_k, P_k, c["Z"], c["R"])
            tries = 0
            while gamma >= chi2 and tries < 3:
                # widen by the residual itself, axis by axis (rotation apart from translation:
                # the odometry's correlations would otherwise explain a position offset by a
                # turn), twice over so that the fix lands well inside the gate
                r = max(float(np.linalg.norm(e[:3])), 1e-3) * 2.0 ** (tries + 1)
                p = max(float(np.linalg.norm(e[3:])), 1.0) * 2.0 ** (tries + 1)
                if not self._widen(c["k"], np.diag([r * r] * 3 + [p * p] * 3)):
                    break
                self.counts["reanchor_widenings"] += 1
                T_k, P_k = self._predict(c["k"])
                gamma, e, _ = self._gate_stat(T_k, P_k, c["Z"], c["R"])
                tries += 1
            if gamma < chi2:
                anchor = c
                break
        lost_since = self._lost_since if self._lost_since is not None else cluster[0]["t"]
        record = {"t": float(cluster[-1]["t"]), "fixes": len(cluster), "applied": 0,
                  "span_s": float(cluster[-1]["t"] - cluster[0]["t"]),
                  "refused_s": float(cluster[-1]["t"] - max(self._t_last_accept, -1e300)),
                  "lost_s": float(cluster[-1]["t"] - lost_since)}
        applied = set()
        if anchor is not None:
            for c in usable[usable.index(anchor):]:
                self.counts[c["counted"]] -= 1
                self._accept(c)
                c["event"].reanchored = True
                applied.add(id(c))
                record["applied"] += 1
        for c in cluster:  # evidence only (too old for the estimator to use)
            if id(c) not in applied and c["counted"] == "held":
                self.counts["held"] -= 1
                self._refuse(c)
            if id(c) not in applied:
                c["event"].evidence = True  # refused, but counted towards the re-anchoring
        used = {id(c) for c in cluster}
        self._discard_candidates(lambda c: id(c) not in used)  # those that disagreed: refused
        self._candidates = []
        self._t_last_accept = max(self._t_last_accept, cluster[-1]["t"])
        self._lost_since = None
        self.counts["reanchors"] += 1
        self.reanchors.append(record)

    def _cov_record_due(self, force_cov: bool = False) -> bool:
        """Whether the causal record of the newest step keeps a covariance (every
        ``covariance_record_s``)."""
        t = self.times[self.times.n - 1]
        return force_cov or t - self._last_cov_record_t >= self.config.covariance_record_s - TIME_TOL

    def _record_causal(self, force_cov: bool = False) -> None:
        """Record the newest step's causal estimate (replacing its earlier record, if any)."""
        n = self.times.n - 1
        t = self.times[n]
        want_cov = self._cov_record_due(force_cov)
        T, P = self._current(with_cov=want_cov)
        if self.causal_poses.n == n + 1:
            self.causal_poses[n] = T
        else:
            self.causal_poses.append(T)
        if want_cov:
            if self.causal_cov_index and self.causal_cov_index[-1] == n:
                self.causal_covs[-1] = P
            else:
                self.causal_cov_index.append(n)
                self.causal_covs.append(P)
                self._last_cov_record_t = t

    def _segment(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Composed increment and covariance from odometry index a to b (a <= b)."""
        if b <= a:
            return np.eye(4), np.zeros((6, 6))
        D, C = compose(self.increments.view[a:b], self.inc_covs.view[a:b])
        return _rigid(D), C

    # ------------------------------------------------------------------ hooks
    def _on_initialize(self, T0: np.ndarray, P0: np.ndarray) -> None:
        raise NotImplementedError

    def _on_odometry(self, n: int) -> None:
        """Hook: odometry index ``n`` was appended (``times[n]``); its step from ``n - 1`` is
        ``increments[n - 1]`` / ``inc_covs[n - 1]`` (``increments[i]`` is the step out of index i)."""
        raise NotImplementedError

    def _predict(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Current estimate and marginal covariance at odometry index k (k >= oldest)."""
        raise NotImplementedError

    def _apply(self, k: int, Z: np.ndarray, R: np.ndarray, gamma: float, accepted: bool) -> None:
        raise NotImplementedError

    def _widen(self, k: int, extra: np.ndarray) -> bool:
        """Add ``extra`` (6x6) to the covariance at index k (re-anchoring); False if impossible there."""
        raise NotImplementedError

    def _current(self, with_cov: bool) -> tuple[np.ndarray, np.ndarray | None]:
        raise NotImplementedError

    def _oldest_index(self) -> int:
        raise NotImplementedError

    def _smoothed_poses(self) -> np.ndarray:
        """The smoothed poses at every odometry time (may be the causal record itself)."""
        raise NotImplementedError

    def _extra_stats(self) -> dict:
        return {}
