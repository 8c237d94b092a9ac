"""Gate calibration: choose an adapter's confidence gate on calibration reports, and compose the
gated rows of a held-out report exactly from its own ``none`` and adapter rows (package docstring)."""

from __future__ import annotations

import math

import numpy as np

from aeromap_fg.frontend.localizer import adapter_estimate_usable

from .summary import agl_bin_spec, naip_bin_spec, summarize


def _row_usable(r: dict, threshold: float) -> bool:
    """Whether a report row's adapter estimate passes ``threshold`` (the localizer's test)."""
    return adapter_estimate_usable(r["adapter_scale"] if r["adapter_scale"] is not None else float("nan"),
                                   math.radians(r["adapter_yaw_deg"]) if r["adapter_yaw_deg"] is not None else float("nan"),
                                   r["confidence"] if r["confidence"] is not None else -1.0, threshold)


def gated_success(none_rows: list[dict], adapter_rows: list[dict], threshold: float) -> np.ndarray:
    """Per-pair success of ``adapter@threshold`` composed from the ``none`` and adapter rows of the same pairs."""
    by_pair = {r["pair"]: r for r in none_rows}
    return np.array([bool(r["success"]) if _row_usable(r, threshold) else bool(by_pair[r["pair"]]["success"]) for r in adapter_rows], bool)


_MATCH_FIELDS = ("success", "centre_error_m", "n_matches", "n_inliers", "ms_match", "ms_other")


def compose_gated_rows(none_rows: list[dict], adapter_rows: list[dict], threshold: float) -> list[dict]:
    """The rows a run of ``adapter@threshold`` produces, from the same run's ``none`` and adapter rows.

    Exact: a gated pair above the threshold matches the adapter's tile, one below matches
    the ``none`` tile (``evaluate_pair`` re-uses those very matches in a run)."""
    by_pair = {r["pair"]: r for r in none_rows}
    out = []
    for r in adapter_rows:
        row = dict(r, fallback=False)
        if not _row_usable(r, threshold):
            n = by_pair[r["pair"]]
            row.update({k: n[k] for k in _MATCH_FIELDS if k in n})
            row.update(fallback=True, scale=n["scale"], yaw_deg=n["yaw_deg"], yaw_error_deg=n["yaw_error_deg"], scale_ratio=n["scale_ratio"])
        row["ms_total"] = row.get("ms_adapter", 0.0) + row.get("ms_match", 0.0) + row.get("ms_other", 0.0)
        out.append(row)
    return out


def apply_gate(report: dict, adapter: str, thresholds: dict[str, float], label: str) -> list[str]:
    """Add ``matcher|adapter@label`` results (per-matcher ``thresholds``) composed from the report's own rows."""
    bins = naip_bin_spec() if report.get("dataset") == "naip" else None
    if bins is None:
        agl = [r["agl_m"] for r in next(iter(report["results"].values()))["rows"]]
        bins = agl_bin_spec(agl)
    added = []
    for matcher, t in thresholds.items():
        nk, ak = f"{matcher}|none", f"{matcher}|{adapter}"
        if nk not in report["results"] or ak not in report["results"]:
            continue
        rows = compose_gated_rows(report["results"][nk]["rows"], report["results"][ak]["rows"], t)
        key = f"{matcher}|{adapter}@{label}"
        report["results"][key] = summarize(rows, bins)
        report["results"][key]["threshold"] = t
        added.append(key)
    return added


def calibrate_gate(reports: list[dict], adapter: str) -> dict:
    """Choose the confidence gate of ``adapter`` on calibration reports (module docstring).

    Objective: success rate averaged over every (report, matcher) that has both ``none``
    and ``adapter`` rows; candidates 0 and midpoints of the sorted observed confidences;
    ties go to the lowest threshold.
    """
    groups = []
    confs = []
    for rep in reports:
        res = rep["results"]
        for key in res:
            matcher, mode = key.split("|")
            if mode != adapter or f"{matcher}|none" not in res:
                continue
            rows = res[key]["rows"]
            groups.append((f"{rep.get('map_year', '?')}|{matcher}", res[f"{matcher}|none"]["rows"], rows))
            confs += [r["confidence"] for r in rows if r["confidence"] is not None]
    if not groups:
        raise ValueError(f"no report has both 'none' and {adapter!r} rows to calibrate on")
    c = np.unique(np.round(confs, 6))
    candidates = [0.0] + [float(x) for x in (c[:-1] + c[1:]) / 2] + ([float(c[-1]) + 1e-6] if len(c) else [])
    table = []
    for t in candidates:
        per = {name: float(gated_success(nr, ar, t).mean()) for name, nr, ar in groups}
        table.append({"threshold": t, "mean_success": float(np.mean(list(per.values()))), "per_group": per})
    best = max(table, key=lambda r: (round(r["mean_success"], 9), -r["threshold"]))
    ungated = table[0]
    none_only = {name: float(np.mean([bool(r["success"]) for r in nr])) for name, nr, _ in groups}
    # the same choice per matcher (mean over the calibration reports of that matcher only)
    per_matcher = {}
    for matcher in dict.fromkeys(name.split("|", 1)[1] for name, _, _ in groups):
        names = [name for name, _, _ in groups if name.split("|", 1)[1] == matcher]
        score = lambda r, names=names: float(np.mean([r["per_group"][n] for n in names]))  # noqa: E731
        b = max(table, key=lambda r, score=score: (round(score(r), 9), -r["threshold"]))
        per_matcher[matcher] = {"threshold": b["threshold"], "mean_success": score(b), "ungated_mean_success": score(ungated),
                                "none_mean_success": float(np.mean([none_only[n] for n in names]))}
    return {"adapter": adapter, "threshold": best["threshold"], "mean_success": best["mean_success"], "per_group": best["per_group"],
            "ungated_mean_success": ungated["mean_success"], "ungated_per_group": ungated["per_group"],
            "none_per_group": none_only, "none_mean_success": float(np.mean(list(none_only.values()))), "per_matcher": per_matcher,
            "curve": table}
