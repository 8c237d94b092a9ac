"""Typed records of a fusion run: each measurement's fate (:class:`UpdateEvent`) and the
run's statistics (:class:`FuseStats`, written as ``stats.json``: docs/formats.md)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: what became of a measurement (``UpdateEvent.outcome``)
OUTCOMES = ("accepted", "rejected", "held", "dropped_late", "before_start")


@dataclass
class UpdateEvent:
    """One offered measurement: capture and arrival time, the odometry index it was moved
    to, its gate statistic and its outcome (one of ``OUTCOMES``; ``held`` while lost and
    undecided).  ``reanchored``: applied by a re-anchoring; ``evidence``: refused, but
    counted towards one."""

    t_capture: float
    t_arrival: float
    index: int | None = None
    gamma: float | None = None
    outcome: str | None = None
    reanchored: bool = False
    evidence: bool = False

    # read access by name, as when events were dicts (``ev["outcome"]``, ``ev.get("outcome")``)
    def __getitem__(self, key: str) -> Any:
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        return getattr(self, key) if key in self.__dataclass_fields__ else default


@dataclass
class TimingSummary:
    """Per-call times in ms (``total_s`` in seconds); None where there were none."""

    n: int = 0
    mean: float | None = None
    p50: float | None = None
    p95: float | None = None
    max: float | None = None
    total_s: float = 0.0

    @classmethod
    def of(cls, samples_s: list[float]) -> "TimingSummary":
        if not samples_s:
            return cls()
        a = np.asarray(samples_s) * 1e3
        return cls(int(a.size), float(a.mean()), float(np.median(a)), float(np.percentile(a, 95)), float(a.max()),
                   float(a.sum() / 1e3))


@dataclass
class FuseStats:
    """What ``Estimator.stats()`` reports; :meth:`to_dict` is the ``stats.json`` layout
    (the counts flat at the top level, the estimator's own details last)."""

    estimator: str
    n_odometry: int
    duration_s: float
    counts: dict[str, int]
    pending: int
    gate: dict[str, Any]
    reacquire: dict[str, Any]
    max_association_offset_s: float
    update_ms: TimingSummary
    odometry_ms: TimingSummary
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"estimator": self.estimator, "n_odometry": self.n_odometry, "duration_s": self.duration_s,
                **self.counts, "pending": self.pending, "gate": self.gate, "reacquire": self.reacquire,
                "max_association_offset_s": self.max_association_offset_s,
                "update_ms": asdict(self.update_ms), "odometry_ms": asdict(self.odometry_ms), **self.extra}
