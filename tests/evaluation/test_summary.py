"""MethodSummary: one record for a flight's and a pooled summary, written with metrics.json's keys and order."""

from aeromap_fg.evaluation.summary import MethodSummary

SUCCESS = {"success_m": 50.0, "n_success": 3, "success_rate": 0.75, "ape": {"mean": 1.0}, "ape_successful": {"mean": 0.5}}


def _summary(**kw) -> MethodSummary:
    return MethodSummary(n_matched=4, duration_s=2.0, path_length_m=30.0, align="none", success=SUCCESS, rpe={"100": None},
                         rpe_notes={"100": "too short"}, kitti_drift=None, nees=None, **kw)


def test_flight_summary_keys_in_metrics_json_order_with_notes_only_when_set():
    d = _summary(n_gt=5, n_est=4, rpe_settings={"all_pairs": True}, coverage=0.8, nees_note="no covariances given").to_dict()
    assert list(d) == ["n_gt", "n_est", "n_matched", "duration_s", "path_length_m", "align", "alignment", "success_m", "n_success",
                       "success_rate", "ape", "ape_successful", "rpe", "rpe_notes", "rpe_settings", "kitti_drift", "nees",
                       "coverage", "warnings", "nees_note"]
    assert d["alignment"] is None and d["warnings"] == []


def test_pooled_summary_has_the_flight_count_and_no_per_flight_keys():
    s = _summary(n_flights=2)
    d = s.to_dict()
    assert s.pooled and list(d) == ["n_flights", "n_matched", "duration_s", "path_length_m", "align", "success_m", "n_success",
                                    "success_rate", "ape", "ape_successful", "rpe", "rpe_notes", "kitti_drift", "nees"]
