"""Odometry on disk: a dead-reckoned TUM trajectory plus a covariance sidecar CSV.

``odom.tum`` holds the poses obtained by composing the increments from the first pose
(so any trajectory tool reads it); ``odom.cov.csv`` (same stem) holds one row per
increment: ``t_from, t_to, cov_00 ... cov_55`` (row-major, GTSAM tangent order
[rx, ry, rz, tx, ty, tz], for ``T_from_to`` of consecutive poses).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.measurements import COV_COLUMNS
from aeromap_fg.io.trajectory import write_tum
from aeromap_fg.types import OdometryStep


def sidecar_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".cov.csv")


def dead_reckon(steps: Sequence[OdometryStep], T0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(times, poses) composing the increments from ``T0``."""
    times = [steps[0].t_from] + [s.t_to for s in steps]
    poses = [np.asarray(T0, dtype=float)]
    for s in steps:
        poses.append(poses[-1] @ s.T_from_to)
    return np.asarray(times), np.asarray(poses)


def write_odometry(path: str | Path, steps: Sequence[OdometryStep], T0: np.ndarray, header: str | None = None) -> tuple[Path, Path]:
    """Write ``path`` (TUM, dead-reckoned from ``T0``) and its covariance sidecar."""
    if not steps:
        raise InputError("no odometry steps to write")
    times, poses = dead_reckon(steps, T0)
    tum = write_tum(path, times, poses, header=header)
    side = sidecar_path(path)
    with side.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_from", "t_to", *COV_COLUMNS])
        for s in steps:
            w.writerow([repr(float(s.t_from)), repr(float(s.t_to)), *[repr(float(v)) for v in np.asarray(s.cov_xi).reshape(36)]])
    return tum, side


def read_covariance_sidecar(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_from, t_to, covs (N,6,6)) from a sidecar CSV; InputError naming the line on bad rows."""
    path = Path(path)
    rows_t, rows_c = [], []
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or header[:2] != ["t_from", "t_to"] or len(header) < 38:
            raise InputError(f"{path}: not an odometry covariance sidecar (header t_from,t_to,cov_00..cov_55)")
        for lineno, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                vals = np.array([float(x) for x in row[:38]])
            except ValueError:
                raise InputError(f"{path}:{lineno}: non-numeric value") from None
            if len(vals) != 38 or not np.all(np.isfinite(vals)):
                raise InputError(f"{path}:{lineno}: expected 38 finite values")
            C = vals[2:].reshape(6, 6)
            if np.max(np.abs(C - C.T)) > 1e-9 * max(1e-300, np.abs(C).max()) or np.linalg.eigvalsh(0.5 * (C + C.T)).min() < 0:
                raise InputError(f"{path}:{lineno}: covariance is not symmetric positive semi-definite")
            rows_t.append(vals[:2])
            rows_c.append(0.5 * (C + C.T))
    if not rows_t:
        raise InputError(f"{path}: no rows")
    t = np.asarray(rows_t)
    return t[:, 0], t[:, 1], np.asarray(rows_c)
