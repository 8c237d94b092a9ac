"""Typed configuration of the back-end estimators (YAML presets in ``configs/backend/``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aeromap_fg.config import from_dict, load_yaml, merge, resolve_preset, to_dict
from aeromap_fg.errors import ConfigError


@dataclass
class MeasurementNoise:
    """Effective pose-prior covariance ``R = cov_scale * cov_pnp + diag(floor)``.

    The one place this formula lives: the estimators (``backend.base``) and the
    calibration (``backend.consistency.fit_covariance_scale``) both call ``apply``.
    """

    cov_scale: float = 1.0
    floor_rot_deg: float = 0.0
    floor_pos_m: float = 0.0

    def floor(self) -> np.ndarray:
        """The 6x6 floor ``diag(rot^2 x3, pos^2 x3)`` (tangent order [rx, ry, rz, tx, ty, tz])."""
        r, p = math.radians(self.floor_rot_deg) ** 2, self.floor_pos_m**2
        return np.diag([r, r, r, p, p, p])  # (called per measurement: no np.r_)

    def apply(self, cov: np.ndarray) -> np.ndarray:
        """``cov_scale * cov + floor`` for one 6x6 covariance or a stack (..., 6, 6)."""
        return self.cov_scale * np.asarray(cov, dtype=float) + self.floor()


@dataclass
class GateConfig:
    """Mahalanobis gate on the innovation.

    ``chi2``: threshold on ``gamma = e^T S^-1 e`` (chi2(6, 0.95) = 12.59); 0 disables
    the gate (and with it re-acquisition: every measurement is accepted).
    """

    chi2: float = 12.59


@dataclass
class ReacquireConfig:
    """When the estimate counts as lost, and the evidence that re-anchors it.

    *Lost* (checked at each measurement, against the prediction at its capture time):
    the horizontal 1-sigma of the predicted position exceeds ``lost_sigma_m`` (the gate
    is then so wide that a single outlier could pass it), or the measurement fails the
    gate and the last accepted one was captured at least ``lost_after_s`` seconds
    earlier (refusals and front-end failures in a row, counted in time, not in
    measurements).  While the prediction is tight, a fix that passes the gate is
    accepted as usual and ends the episode.

    Refused fixes, and every fix while lost, are kept as evidence for ``window_s``
    seconds.  A lost estimate is re-anchored when at least ``min_fixes`` kept fixes,
    spanning at least ``min_span_s`` seconds of capture time, agree pairwise through
    the odometry between them: each moved along the odometry to one common time, its
    covariance widened by the odometry's (times ``agree_odometry_scale``), the pairs
    pass ``agree_chi2``.  Then the covariance at the oldest usable agreeing fix is
    widened by the residual until that fix passes the gate, and every usable agreeing
    fix is applied in time order.  Outliers in random directions do not agree with each
    other, so a burst of them is refused however long it lasts.  A consistent offset
    cannot be told from a real drift: it is accepted once it has been refused for
    ``lost_after_s`` and ``min_fixes`` fixes over ``min_span_s`` agree on it
    (docs/reacquisition.md).  ``enabled: false``: a refused fix is refused for good
    (the gate can lock out).

    ``agree_odometry_scale``: odometry covariances are often optimistic (the demo's
    odometry-only ANEES is 19, about 3x the variance claimed); a few seconds of
    odometry are still far more certain than an outlier's 100 m.
    ``agree_max_sigma_m``: a kept fix takes part in agreement tests only while its
    horizontal 1-sigma, moved along the scaled odometry, stays below this: over long
    spans the odometry alone would make random outliers agree.
    """

    enabled: bool = True
    lost_sigma_m: float = 30.0
    lost_after_s: float = 5.0
    min_fixes: int = 3
    min_span_s: float = 2.0
    window_s: float = 30.0
    agree_chi2: float = 12.59
    agree_odometry_scale: float = 4.0
    agree_max_sigma_m: float = 15.0


@dataclass
class RobustConfig:
    """Optional robust kernel on the pose priors (``none``, ``huber``, ``cauchy``).

    Smoothers wrap the prior's Gaussian in ``gtsam.noiseModel.Robust``; the EKF, which
    cannot iterate, re-weights R by the kernel's weight at the Mahalanobis distance.
    ``refused_to_smoother``: smoothers also add gate-refused measurements (with the
    kernel), so that in hindsight they can use a good measurement the causal gate refused.
    """

    kernel: str = "none"
    k: float = 3.0
    refused_to_smoother: bool = False


@dataclass
class EkfConfig:
    """Delayed-state buffer: states and increments kept this many seconds back."""

    buffer_s: float = 30.0


@dataclass
class FixedLagConfig:
    """``gtsam.IncrementalFixedLagSmoother`` (``incremental``) or ``BatchFixedLagSmoother``."""

    lag_s: float = 5.0
    method: str = "incremental"
    relinearize_threshold: float = 0.01
    relinearize_skip: int = 1
    #: how often (s of flight) a key's marginal is kept as it leaves the window, for the
    #: smoothed output's covariances (NEES, ``smoothed_cov.csv``); each is a GTSAM marginal
    #: (docs/backend_speed.md).  0 = every key
    smoothed_cov_record_s: float = 10.0


@dataclass
class Isam2Config:
    """``gtsam.ISAM2`` relinearisation settings.

    ``find_unused_factor_slots``: GTSAM then searches the factor vector from its start for a
    free slot at every update, a cost that grows with the flight (docs/backend_speed.md);
    iSAM2 frees a slot only when a late measurement splits a segment, so it is off."""

    relinearize_threshold: float = 0.01
    #: the windowed causal pass's threshold for the translation components (m),
    #: ``relinearize_threshold`` then being the rotation's (rad); ``None``:
    #: ``relinearize_threshold`` for all six.  Well below a measurement's metres of noise,
    #: so that a correction no longer relinearises the whole window (measured, with the gate
    #: decisions it keeps: docs/backend_speed.md).  The final solve (and the whole-tree
    #: pass) keep ``relinearize_threshold`` for all six
    causal_relinearize_threshold_pos_m: float | None = 0.1
    relinearize_skip: int = 1
    factorization: str = "CHOLESKY"
    partial_relinearization_check: bool = True
    find_unused_factor_slots: bool = False
    extra_updates: int = 0
    final_iterations: int = 20
    smoothed_nees_samples: int = 200
    #: the causal pass on a window of this many seconds (``IncrementalFixedLagSmoother``,
    #: flat cost; older keys' linearisation fixed as they leave it), the whole flight's
    #: graph solved once at the end; ``None``: the causal pass on the whole-flight
    #: ``ISAM2`` (cost grows with the flight).  60 s: twice ``reacquire.window_s``, so
    #: every fix kept as re-acquisition evidence can still be applied, and far more than
    #: a front end's latency (docs/backend_speed.md)
    causal_window_s: float | None = 60.0


@dataclass
class BackendConfig:
    """Everything an estimator needs: one section per concern, shared keys apply to all three.

    Each section is its own record (documented there); the scalar keys are documented at
    the field.  YAML presets in ``configs/backend/`` use the same names, nested alike.
    """

    #: ``R = cov_scale * cov + diag(floor)`` of every pose measurement
    measurement: MeasurementNoise = field(default_factory=MeasurementNoise)
    #: the chi2 gate on each measurement's innovation
    gate: GateConfig = field(default_factory=GateConfig)
    #: when the estimate counts as lost and what re-anchors it
    reacquire: ReacquireConfig = field(default_factory=ReacquireConfig)
    #: robust kernel on the pose priors (smoothers) / re-weighting (EKF)
    robust: RobustConfig = field(default_factory=RobustConfig)
    #: ``ekf`` only: the delayed-state buffer
    ekf: EkfConfig = field(default_factory=EkfConfig)
    #: ``fixed-lag`` only: window and solver
    fixed_lag: FixedLagConfig = field(default_factory=FixedLagConfig)
    #: ``isam2`` only: relinearisation and the final iterations
    isam2: Isam2Config = field(default_factory=Isam2Config)
    #: smoothers: a graph variable at every applied measurement's capture time and at least
    #: one every this many seconds of odometry (in an outage), the odometry in between
    #: pre-integrated; outputs stay at the odometry rate.  0 = a key per step.  10 s: one key
    #: per measurement epoch at the usual 1 Hz (a key with only odometry on it changes no
    #: other estimate, and each costs a solver update: docs/backend_speed.md)
    keyframe_interval_s: float = 10.0
    #: prior on the first pose (1 sigma, degrees) when the initial Estimate has no covariance
    initial_sigma_rot_deg: float = 1.0
    #: prior on the first pose (1 sigma, metres) when the initial Estimate has no covariance
    initial_sigma_pos_m: float = 1.0
    #: how often the causal marginal covariance is recorded (for NEES), s; 0 = every step
    covariance_record_s: float = 1.0

    def validate(self) -> "BackendConfig":
        if not math.isfinite(self.fixed_lag.lag_s):
            raise ConfigError(f"fixed_lag.lag_s (--lag) must be a finite number of seconds >= 0, not {self.fixed_lag.lag_s}")
        # NaN passes every "< 0" test below and then lands in stats.json: refuse it by name
        for key, value in _numbers(self):
            if isinstance(value, float) and math.isnan(value):
                raise ConfigError(f"{key} must be a number, not nan")
        if self.robust.kernel not in ("none", "huber", "cauchy"):
            raise ConfigError(f"robust.kernel must be none, huber or cauchy, not {self.robust.kernel!r}")
        if self.fixed_lag.method not in ("incremental", "batch"):
            raise ConfigError(f"fixed_lag.method must be incremental or batch, not {self.fixed_lag.method!r}")
        w = self.isam2.causal_window_s
        if w is not None and not (isinstance(w, (int, float)) and math.isfinite(w) and w > 0):
            raise ConfigError(f"isam2.causal_window_s must be a number of seconds > 0 or null, not {w!r}")
        tp = self.isam2.causal_relinearize_threshold_pos_m
        if tp is not None and not (isinstance(tp, (int, float)) and math.isfinite(tp) and tp >= 0):
            raise ConfigError(f"isam2.causal_relinearize_threshold_pos_m must be a number of metres >= 0 or null, not {tp!r}")
        if self.isam2.factorization not in ("CHOLESKY", "QR"):
            raise ConfigError("isam2.factorization must be CHOLESKY or QR")
        if self.gate.chi2 < 0:
            raise ConfigError("gate: chi2 >= 0 required")
        r = self.reacquire
        if (r.lost_sigma_m <= 0 or r.lost_after_s <= 0 or r.min_fixes < 2 or r.min_span_s < 0
                or r.window_s <= r.min_span_s or r.agree_chi2 <= 0 or r.agree_odometry_scale < 1
                or r.agree_max_sigma_m <= 0):
            raise ConfigError("reacquire: lost_sigma_m > 0, lost_after_s > 0, min_fixes >= 2, min_span_s >= 0, "
                              "window_s > min_span_s, agree_chi2 > 0, agree_odometry_scale >= 1 and agree_max_sigma_m > 0 required")
        if self.measurement.cov_scale <= 0 or self.measurement.floor_pos_m < 0 or self.measurement.floor_rot_deg < 0:
            raise ConfigError("measurement: cov_scale > 0 and non-negative floors required")
        if self.fixed_lag.lag_s < 0 or self.keyframe_interval_s < 0 or self.ekf.buffer_s <= 0 \
                or self.fixed_lag.smoothed_cov_record_s < 0:
            raise ConfigError("lag_s >= 0, keyframe_interval_s >= 0, fixed_lag.smoothed_cov_record_s >= 0 "
                              "and ekf.buffer_s > 0 required")
        return self


def _numbers(config: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted key, value) of every leaf of a (nested) config dataclass."""
    from dataclasses import fields, is_dataclass

    out: list[tuple[str, Any]] = []
    for f in fields(config):
        value = getattr(config, f.name)
        key = f"{prefix}{f.name}"
        out.extend(_numbers(value, key + ".") if is_dataclass(value) else [(key, value)])
    return out


def load_backend_config(preset: str | None = None, overrides: dict[str, Any] | None = None) -> BackendConfig:
    """Defaults, then the preset (name in ``configs/backend/`` or a YAML path), then overrides."""
    data: dict[str, Any] = {}
    where = "backend config"
    if preset:
        path = resolve_preset(preset, "backend")
        data = load_yaml(path)
        where = str(path)
    data = merge(data, overrides or {})
    return from_dict(BackendConfig, data, where).validate()


def as_config(config: BackendConfig | dict | None) -> BackendConfig:
    """Accept a BackendConfig, a (nested) mapping of overrides, or None (defaults)."""
    if config is None:
        return BackendConfig().validate()
    if isinstance(config, BackendConfig):
        return config.validate()
    if isinstance(config, dict):
        return from_dict(BackendConfig, config).validate()
    raise ConfigError(f"backend config must be a BackendConfig or a mapping, not {type(config).__name__}")


__all__ = [
    "BackendConfig", "EkfConfig", "FixedLagConfig", "GateConfig", "Isam2Config", "MeasurementNoise",
    "ReacquireConfig", "RobustConfig", "as_config", "load_backend_config", "to_dict",
]
