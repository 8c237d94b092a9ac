"""Scale / yaw error statistics shared by training validation, the benchmark and the tests."""

from __future__ import annotations

import numpy as np


def yaw_error_deg(pred_yaw: np.ndarray, true_yaw: np.ndarray) -> np.ndarray:
    """Absolute wrapped angle difference in degrees, in [0, 180]."""
    d = np.angle(np.exp(1j * (np.asarray(pred_yaw, float) - np.asarray(true_yaw, float))))
    return np.abs(np.rad2deg(d))


def scale_yaw_errors(pred_scale, pred_yaw, true_scale, true_yaw) -> dict[str, float]:
    """median |log-scale| error, median yaw error (deg), % yaw within 10 deg, % scale within 10 %."""
    el = np.abs(np.log(np.asarray(pred_scale, float)) - np.log(np.asarray(true_scale, float)))
    ey = yaw_error_deg(pred_yaw, true_yaw)
    return {
        "n": int(el.size),
        "median_abs_log_scale": float(np.median(el)),
        "median_yaw_deg": float(np.median(ey)),
        "yaw_within_10deg_pct": float(100 * np.mean(ey <= 10)),
        "scale_within_10pct_pct": float(100 * np.mean(el <= np.log(1.1))),
        "both_within_pct": float(100 * np.mean((ey <= 10) & (el <= np.log(1.1)))),
    }
