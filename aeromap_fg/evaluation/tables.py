"""Result tables in Markdown, CSV and JSON: one row per method, optionally per flight.

Columns (see docs/formats.md, "Evaluation outputs"): ``flight`` (per-flight tables only),
``method``, ``n``, ``success_pct``, ``mean_3d_m`` / ``median_3d_m`` / ``p95_3d_m`` /
``max_3d_m`` over successful poses (the paper's convention), ``rmse_3d_m`` and
``mean_3d_all_m`` over all poses, ``rpe_<L>m`` (mean translation RPE at each length, m),
``kitti_t_pct``, ``kitti_r_deg100m`` and ``nees``.

:func:`to_latex` writes the paper's table (booktabs, the best value of each column in
bold): success within the threshold, mean and p95 3D error, RPE at chosen lengths.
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


# The paper's columns: (row key, LaTeX header, better: "max" | "min", decimals).
LATEX_COLUMNS = (
    ("success_pct", r"succ.\ (\%)", "max", 1),
    ("mean_3d_m", r"mean (m)", "min", 2),
    ("p95_3d_m", r"p95 (m)", "min", 2),
)


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in a cell."""
    out = str(text)
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("$", r"\$"), ("#", r"\#"),
                 ("_", r"\_"), ("{", r"\{"), ("}", r"\}"), ("~", r"\textasciitilde{}"), ("^", r"\^{}")):
        out = out.replace(a, b)
    return out


def to_latex(rows: list[dict], rpe_lengths=(), *, caption: str | None = None, label: str | None = None,
             success_m: float = 50.0) -> str:
    """A booktabs table of ``rows`` (from :func:`summary_rows`) with the paper's columns.

    Columns: method, success within ``success_m`` (%), mean and p95 3D error over the
    successful poses (m), mean RPE at each of ``rpe_lengths`` (m). The best value of
    each column (highest success, lowest error) is bold; ties are all bold; '--' marks
    an undefined value. Needs ``\\usepackage{booktabs}``.
    """
    from aeromap_fg.evaluation.evaluator import length_key

    cols = list(LATEX_COLUMNS) + [(f"rpe_{length_key(L)}m", f"RPE@{length_key(L)}", "min", 1) for L in rpe_lengths]
    cols = [c for c in cols if any(c[0] in r for r in rows)] if rows else cols
    best = {}
    for key, _, better, nd in cols:
        vals = [round(r[key], nd) for r in rows if isinstance(r.get(key), (int, float)) and math.isfinite(r[key])]
        if vals:
            best[key] = max(vals) if better == "max" else min(vals)
    lines = []
    if caption or label:
        lines += [r"\begin{table}[t]", r"\centering", r"\small"]
        if caption:
            lines.append(r"\caption{" + latex_escape(caption) + "}")
        if label:
            lines.append(r"\label{" + label + "}")
    lines.append(r"\begin{tabular}{l" + "r" * len(cols) + "}")
    lines.append(r"\toprule")
    n_base = sum(1 for k, *_ in cols if not k.startswith("rpe_"))
    n_rpe = len(cols) - n_base
    if n_rpe and n_base:  # group headers over the 3D-error and the RPE columns
        lines.append(" & ".join(["", r"\multicolumn{" + str(n_base) + r"}{c}{3D error, success $<$ " + f"{success_m:g}"
                                + r"\,m}", r"\multicolumn{" + str(n_rpe) + r"}{c}{RPE at length (m)}"]) + r" \\")
        lines.append(r"\cmidrule(lr){2-" + str(1 + n_base) + r"}\cmidrule(lr){" + str(2 + n_base) + "-"
                     + str(1 + n_base + n_rpe) + "}")
    lines.append(" & ".join(["method"] + [h for _, h, _, _ in cols]) + r" \\")
    lines.append(r"\midrule")
    for r in rows:
        cells = [latex_escape(r.get("method", ""))]
        for key, _, _, nd in cols:
            v = r.get(key)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                cells.append("--")
                continue
            text = f"{v:.{nd}f}"
            cells.append(r"\textbf{" + text + "}" if key in best and round(v, nd) == best[key] else text)
        lines.append(" & ".join(cells) + r" \\")
    lines.append(r"\bottomrule")
    lines.append(r"\end{tabular}")
    if caption or label:
        lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def write_latex(rows: list[dict], path: str | Path, rpe_lengths=(), **kwargs) -> Path:
    """Write :func:`to_latex` to ``path`` (``.tex``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_latex(rows, rpe_lengths, **kwargs))
    return path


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
