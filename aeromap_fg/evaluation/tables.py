"""Result tables in Markdown, CSV and JSON: one row per method, optionally per flight.

Columns (see docs/formats.md, "Evaluation outputs"): ``flight`` (per-flight tables only),
``method``, ``n``, ``success_pct``, ``mean_3d_m`` / ``median_3d_m`` / ``p95_3d_m`` /
``max_3d_m`` over successful poses (the paper's convention), ``rmse_3d_m`` and
``mean_3d_all_m`` over all poses, ``rpe_<L>m`` (mean translation RPE at each length, m),
``kitti_t_pct``, ``kitti_r_deg100m`` and ``nees``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path


def _get(d: dict | None, *keys):
    for k in keys:
        if d is None:
            return None
        d = d.get(k)
    return d


def summary_rows(methods: dict[str, dict], lengths, flight: str | None = None) -> list[dict]:
    """Flatten ``{method: summary}`` into table rows (None where a value is undefined)."""
    from aeromap_fg.evaluation.evaluator import length_key

    rows = []
    for name, s in methods.items():
        row = {} if flight is None else {"flight": flight}
        ok = s.get("ape_successful")
        row.update({
            "method": name,
            "n": s.get("n_matched"),
            "success_pct": None if s.get("success_rate") is None else 100.0 * s["success_rate"],
            "mean_3d_m": _get(ok, "mean"),
            "median_3d_m": _get(ok, "median"),
            "p95_3d_m": _get(ok, "p95"),
            "max_3d_m": _get(ok, "max"),
            "rmse_3d_m": _get(s, "ape", "rmse"),
            "mean_3d_all_m": _get(s, "ape", "mean"),
        })
        for length in lengths:
            row[f"rpe_{length_key(length)}m"] = _get(s, "rpe", length_key(length), "mean")
        row["kitti_t_pct"] = _get(s, "kitti_drift", "t_err_pct")
        row["kitti_r_deg100m"] = _get(s, "kitti_drift", "r_err_deg_per_100m")
        row["nees"] = _get(s, "nees", "mean")
        rows.append(row)
    return rows


HEADERS = {
    "flight": "flight", "method": "method", "n": "poses", "success_pct": "success %",
    "mean_3d_m": "mean 3D (m)", "median_3d_m": "median 3D (m)", "p95_3d_m": "p95 3D (m)",
    "max_3d_m": "max 3D (m)", "rmse_3d_m": "RMSE all (m)", "mean_3d_all_m": "mean all (m)",
    "kitti_t_pct": "KITTI t (%)", "kitti_r_deg100m": "KITTI r (deg/100m)", "nees": "NEES",
}


def _header(key: str) -> str:
    if key.startswith("rpe_"):
        return f"RPE@{key[4:-1]} m (m)"
    return HEADERS.get(key, key)


def _fmt(v, key: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.2f}" if key in ("success_pct",) else f"{v:.3f}" if abs(v) < 100 else f"{v:.1f}"
    return str(v)


def to_markdown(rows: list[dict], title: str | None = None, note: str | None = None) -> str:
    """A GitHub-flavoured Markdown table; '–' marks undefined values."""
    if not rows:
        return ""
    keys = list(rows[0])
    lines = [f"### {title}", ""] if title else []
    lines.append("| " + " | ".join(_header(k) for k in keys) + " |")
    lines.append("|" + "|".join("---" if k in ("method", "flight") else "---:" for k in keys) + "|")
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(k), k) for k in keys) + " |")
    if note:
        lines += ["", note]
    return "\n".join(lines) + "\n"


def write_tables(rows: list[dict], out_stem: str | Path, title: str | None = None, note: str | None = None) -> list[Path]:
    """Write ``<stem>.md``, ``<stem>.csv`` and ``<stem>.json``; returns the paths."""
    stem = Path(out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    md, cs, js = stem.with_suffix(".md"), stem.with_suffix(".csv"), stem.with_suffix(".json")
    md.write_text(to_markdown(rows, title, note))
    with cs.open("w", newline="") as fh:
        if rows:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            for r in rows:
                writer.writerow({k: "" if v is None else (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    js.write_text(json.dumps(rows, indent=1, allow_nan=False, default=_json_default) + "\n")
    return [md, cs, js]


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dump_json(obj, path: str | Path) -> Path:
    """Write ``obj`` as strict JSON (no NaN); numpy scalars and arrays become plain numbers."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1, allow_nan=False, default=_json_default) + "\n")
    return path
