"""One method's evaluation summary: the record behind each ``metrics.json`` ``methods`` entry.

A flight's summary (:func:`~aeromap_fg.evaluation.evaluator.evaluate_detailed`) and one
pooled over many flights (:func:`~aeromap_fg.evaluation.report.aggregate`, ``n_flights``
set) are the same record; :meth:`MethodSummary.to_dict` writes the JSON keys, in the order
docs/formats.md ("Evaluation outputs") shows them.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class MethodSummary:
    """ATE / success / RPE / drift / NEES of one method, on one flight or pooled over flights."""

    n_matched: int  # associated pose pairs
    duration_s: float  # reference time between the first and last associated pose (pooled: summed)
    path_length_m: float  # reference distance flown over them (pooled: summed)
    align: str  # none | se3 | sim3
    success: dict  # success_statistics(): success_m, n_success, success_rate, ape, ape_successful
    rpe: dict  # {"100": statistics | None, ...} translation RPE per segment length
    rpe_notes: dict  # {"5000": reason, ...} why an RPE entry is None
    kitti_drift: dict | None  # KITTI t_err / r_err over 100..800 m segments; None when no segment fits
    nees: dict | None  # 6-DoF NEES statistics; None without covariances
    # one flight only
    n_gt: int | None = None  # reference poses
    n_est: int | None = None  # estimate poses
    alignment: dict | None = None  # the Umeyama rotation, translation and scale (None for align none)
    rpe_settings: dict | None = None  # evo's RPE options as used
    coverage: float | None = None  # share of the reference's time span covered, 0..1
    warnings: list[str] = field(default_factory=list)
    kitti_drift_note: str | None = None  # why kitti_drift is None
    nees_note: str | None = None  # why nees is None
    # pooled only
    n_flights: int | None = None

    @property
    def pooled(self) -> bool:
        """Whether this summary pools several flights."""
        return self.n_flights is not None

    def to_dict(self) -> dict:
        """The ``metrics.json`` entry (a flight's keys, or a pooled summary's)."""
        head = {"n_flights": self.n_flights} if self.pooled else {"n_gt": self.n_gt, "n_est": self.n_est}
        out = {**head, "n_matched": self.n_matched, "duration_s": self.duration_s, "path_length_m": self.path_length_m,
               "align": self.align}
        if not self.pooled:
            out["alignment"] = self.alignment
        out.update(self.success)
        out.update(rpe=self.rpe, rpe_notes=self.rpe_notes)
        if not self.pooled:
            out["rpe_settings"] = self.rpe_settings
        out.update(kitti_drift=self.kitti_drift, nees=self.nees)
        if self.pooled:
            return out
        out.update(coverage=self.coverage, warnings=list(self.warnings))
        for key in ("kitti_drift_note", "nees_note"):
            if getattr(self, key):
                out[key] = getattr(self, key)
        return out
