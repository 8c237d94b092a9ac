"""Summaries of a registration run's rows: success overall and per yaw / scale / altitude bin,
the adapters' own accuracy, the swap test and the pairs won and lost against ``none``."""

from __future__ import annotations

import math

import numpy as np

from .pair import wrap_deg

#: |true yaw| bin edges (deg): 0-45, 45-90, 90-135, 135-180.
YAW_EDGES_DEG = (0.0, 45.0, 90.0, 135.0, 180.0)
#: NAIP true-scale bin edges: < 0.9, 0.9-1.1, > 1.1.
SCALE_EDGES = (0.9, 1.1)


def bin_labels(edges, unit: str = "", lo_name: str = "<", hi_name: str = ">") -> list[str]:
    """Labels for ``np.digitize(x, edges)`` bins: ["<e0", "e0-e1", ..., ">ek"]."""
    e = [f"{x:g}" for x in edges]
    return [f"{lo_name}{e[0]}{unit}"] + [f"{a}-{b}{unit}" for a, b in zip(e[:-1], e[1:])] + [f"{hi_name}{e[-1]}{unit}"]


def breakdown(rows: list[dict], value_key: str, inner_edges, labels: list[str]) -> dict:
    """Success per bin of ``row[value_key]`` (bins of ``np.digitize(value, inner_edges)``, left-closed)."""
    if len(labels) != len(inner_edges) + 1:
        raise ValueError("breakdown: need one label more than inner edges")
    idx = np.digitize([r[value_key] for r in rows], inner_edges) if rows else np.array([], int)
    out = {}
    for b, label in enumerate(labels):
        sel = [r for r, i in zip(rows, idx) if i == b]
        k = sum(bool(r["success"]) for r in sel)
        out[label] = {"n": len(sel), "n_success": k, "success_rate": (k / len(sel)) if sel else None}
    return out


def yaw_bins() -> tuple[list[float], list[str]]:
    inner = list(YAW_EDGES_DEG[1:-1])
    labels = [f"{a:g}-{b:g}" for a, b in zip(YAW_EDGES_DEG[:-1], YAW_EDGES_DEG[1:])]
    return inner, labels


def naip_bin_spec() -> dict:
    yi, yl = yaw_bins()
    return {"yaw": ("abs_yaw_deg", yi, yl), "scale": ("true_scale", list(SCALE_EDGES), bin_labels(SCALE_EDGES))}


def agl_bin_spec(agl_values) -> dict:
    """|yaw| bins and AGL terciles of the given altitudes (same cases for every mode)."""
    yi, yl = yaw_bins()
    q = [float(x) for x in np.quantile(np.asarray(agl_values, float), [1 / 3, 2 / 3])]
    lo, hi = float(np.min(agl_values)), float(np.max(agl_values))
    labels = [f"{lo:.0f}-{q[0]:.0f} m", f"{q[0]:.0f}-{q[1]:.0f} m", f"{q[1]:.0f}-{hi:.0f} m"]
    return {"yaw": ("abs_yaw_deg", yi, yl), "agl": ("agl_m", q, labels)}


def adapter_accuracy(rows: list[dict]) -> dict | None:
    """How right the adapter's own (ungated) estimates were on these pairs."""
    est = [r for r in rows if r.get("adapter_scale") is not None and r.get("adapter_yaw_deg") is not None]
    if not est:
        return None
    yaw_err = np.array([abs(wrap_deg(r["adapter_yaw_deg"] - r["true_yaw_deg"])) for r in est])
    log_s = np.array([abs(math.log(r["adapter_scale"] / r["true_scale"])) for r in est])
    conf = np.array([r["confidence"] for r in est], float)
    return {"n": len(est), "yaw_within_10deg": float(np.mean(yaw_err <= 10)), "yaw_flipped_180": float(np.mean(yaw_err >= 170)),
            "scale_within_10pct": float(np.mean(log_s <= math.log(1.1))), "median_abs_log_scale": float(np.median(log_s)),
            "median_yaw_error_deg": float(np.median(yaw_err)), "median_confidence": float(np.median(conf)),
            "fallback_rate": float(np.mean([bool(r["fallback"]) for r in est]))}


def summarize(rows: list[dict], bins: dict | None = None) -> dict:
    """Overall success, per-bin success (``bins``: name -> (row key, inner edges, labels)), costs, and the rows."""
    err = np.array([np.inf if r["centre_error_m"] is None else r["centre_error_m"] for r in rows])
    ok = np.array([r["success"] for r in rows], bool)
    out = {"n": len(rows), "success_rate": float(ok.mean()) if len(ok) else 0.0,
           "median_centre_error_m_success": float(np.median(err[ok])) if ok.any() else None,
           "mean_inliers": float(np.mean([r["n_inliers"] for r in rows])) if rows else 0.0,
           "ms_per_frame": float(np.mean([r["ms_total"] for r in rows])) if rows else 0.0,
           "ms_match": float(np.mean([r["ms_match"] for r in rows])) if rows else 0.0,
           "ms_adapter": float(np.mean([r["ms_adapter"] for r in rows])) if rows else 0.0}
    for name, (key, inner, labels) in (bins or {}).items():
        out[f"by_{name}"] = breakdown(rows, key, inner, labels)
    acc = adapter_accuracy(rows)
    if acc is not None:
        out["adapter"] = acc
    out["rows"] = rows
    return out



def attribute_losses(none_rows: list[dict], adapter_rows: list[dict], rerun) -> dict:
    """Swap test on the pairs the adapter loses against ``none``: re-match with (its scale,
    the true yaw) and with (the true scale, its yaw); ``rerun(pair, scale, yaw) -> success``."""
    none = {r["pair"]: r for r in none_rows}
    pairs = []
    for r in adapter_rows:
        if r["fallback"] or r["success"] or not none[r["pair"]]["success"]:
            continue
        true_yaw = math.radians(r["true_yaw_deg"])
        pairs.append({"pair": r["pair"], "scale_ratio": r["scale_ratio"], "yaw_error_deg": r["yaw_error_deg"],
                      "with_true_yaw": bool(rerun(r["pair"], r["scale"], true_yaw)),
                      "with_true_scale": bool(rerun(r["pair"], r["true_scale"], math.radians(r["yaw_deg"])))})
    return {"lost": len(pairs), "won_with_true_yaw": sum(p["with_true_yaw"] for p in pairs),
            "won_with_true_scale": sum(p["with_true_scale"] for p in pairs), "pairs": pairs}



def gains_and_losses(res: dict) -> list[dict]:
    """Per matcher x adapter: pairs won and lost against ``none``, and what was wrong on the lost ones."""
    out = []
    for key, r in res.items():
        matcher, mode = key.split("|")
        if "adapter" not in r or f"{matcher}|none" not in res:
            continue
        none = {x["pair"]: x for x in res[f"{matcher}|none"]["rows"]}
        lost = [x for x in r["rows"] if none[x["pair"]]["success"] and not x["success"]]
        gained = [x for x in r["rows"] if x["success"] and not none[x["pair"]]["success"]]
        used = [x for x in lost if not x["fallback"]]
        out.append({"matcher": matcher, "rectification": mode, "gained": len(gained), "lost": len(lost),
                    "lost_scale_off_10pct": sum(abs(math.log(x["scale_ratio"])) > math.log(1.1) for x in used),
                    "lost_scale_under_0.75": sum(x["scale_ratio"] < 0.75 for x in used),
                    "lost_yaw_off_10deg": sum(x["yaw_error_deg"] > 10 for x in used),
                    "lost_yaw_flipped_180": sum(x["yaw_error_deg"] >= 170 for x in used),
                    "lost_both_right": sum(abs(math.log(x["scale_ratio"])) <= math.log(1.1) and x["yaw_error_deg"] <= 10 for x in used),
                    "lost_median_confidence": float(np.median([x["confidence"] for x in used])) if used else None})
    return out


