"""Typed configuration of the back-end estimators (YAML presets in ``configs/backend/``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from aeromap_fg.config import from_dict, load_yaml, merge, resolve_preset, to_dict
from aeromap_fg.errors import ConfigError


@dataclass
class MeasurementNoise:
    """Effective pose-prior covariance ``R = cov_scale * cov_pnp + diag(floor)``."""

    cov_scale: float = 1.0
    floor_rot_deg: float = 0.0
    floor_pos_m: float = 0.0


@dataclass
class GateConfig:
    """Mahalanobis gate on the innovation and gate lock-out recovery.

    ``chi2``: threshold on ``gamma = e^T S^-1 e`` (chi2(6, 0.95) = 12.59); 0 disables.
    ``lockout_after``: after this many consecutive refusals the estimate is presumed
    lost; the covariance at the measurement is multiplied by ``lockout_inflate`` (again
    for each further refusal) and the measurement gated again.  0 disables recovery.
    """

    chi2: float = 12.59
    lockout_after: int = 5
    lockout_inflate: float = 10.0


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


@dataclass
class Isam2Config:
    """``gtsam.ISAM2`` relinearisation settings."""

    relinearize_threshold: float = 0.01
    relinearize_skip: int = 1
    factorization: str = "CHOLESKY"
    partial_relinearization_check: bool = True
    extra_updates: int = 0
    final_iterations: int = 20
    smoothed_nees_samples: int = 200


@dataclass
class BackendConfig:
    """Everything an estimator needs; shared keys apply to all three estimators.

    ``keyframe_interval_s``: the smoothers keep one graph variable every this many
    seconds (plus one at every measurement's capture time) and pre-integrate the
    odometry in between; outputs stay at the odometry rate.  0 = a key per step.
    ``initial_sigma_rot_deg`` / ``initial_sigma_pos_m``: prior on the first pose when
    the initial Estimate carries no covariance.
    ``covariance_record_s``: how often the causal marginal covariance is recorded
    (for NEES); 0 = at every odometry step.
    """

    measurement: MeasurementNoise = field(default_factory=MeasurementNoise)
    gate: GateConfig = field(default_factory=GateConfig)
    robust: RobustConfig = field(default_factory=RobustConfig)
    ekf: EkfConfig = field(default_factory=EkfConfig)
    fixed_lag: FixedLagConfig = field(default_factory=FixedLagConfig)
    isam2: Isam2Config = field(default_factory=Isam2Config)
    keyframe_interval_s: float = 1.0
    initial_sigma_rot_deg: float = 1.0
    initial_sigma_pos_m: float = 1.0
    covariance_record_s: float = 1.0

    def validate(self) -> "BackendConfig":
        if self.robust.kernel not in ("none", "huber", "cauchy"):
            raise ConfigError(f"robust.kernel must be none, huber or cauchy, not {self.robust.kernel!r}")
        if self.fixed_lag.method not in ("incremental", "batch"):
            raise ConfigError(f"fixed_lag.method must be incremental or batch, not {self.fixed_lag.method!r}")
        if self.isam2.factorization not in ("CHOLESKY", "QR"):
            raise ConfigError("isam2.factorization must be CHOLESKY or QR")
        if self.gate.chi2 < 0 or self.gate.lockout_inflate < 1 or self.gate.lockout_after < 0:
            raise ConfigError("gate: chi2 >= 0, lockout_after >= 0 and lockout_inflate >= 1 required")
        if self.measurement.cov_scale <= 0 or self.measurement.floor_pos_m < 0 or self.measurement.floor_rot_deg < 0:
            raise ConfigError("measurement: cov_scale > 0 and non-negative floors required")
        if self.fixed_lag.lag_s < 0 or self.keyframe_interval_s < 0 or self.ekf.buffer_s <= 0:
            raise ConfigError("lag_s >= 0, keyframe_interval_s >= 0 and ekf.buffer_s > 0 required")
        return self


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
    "RobustConfig", "as_config", "load_backend_config", "to_dict",
]
