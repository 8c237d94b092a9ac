"""Odometry on disk: a dead-reckoned TUM trajectory plus a covariance sidecar CSV.

``odom.tum`` holds the poses obtained by composing the increments from the first pose
(so any trajectory tool reads it); ``odom.cov.csv`` (same stem) holds one row per
increment: ``t_from, t_to, cov_00 ... cov_55`` (row-major, GTSAM tangent order
[rx, ry, rz, tx, ty, tz], for ``T_from_to`` of consecutive poses), symmetric positive
semi-definite (:func:`aeromap_fg.io.covariance.check_covariance`).
"""

from __future__ import annotations

import csv
import io as _io
from pathlib import Path
from typing import Sequence

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.covariance import COV_COLUMNS, check_covariance, format_float
from aeromap_fg.io.files import read_text, write_text
from aeromap_fg.io.trajectory import write_tum
from aeromap_fg.types import OdometryStep


def sidecar_path(path: str | Path) -> Path:
    """``odom.tum`` -> ``odom.cov.csv``."""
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
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")  # csv's default line ending: files stay byte-identical
    w.writerow(["t_from", "t_to", *COV_COLUMNS])
    for s in steps:
        w.writerow([format_float(s.t_from), format_float(s.t_to), *map(format_float, np.asarray(s.cov_xi).reshape(36))])
    write_text(side, buf.getvalue())
    return tum, side


def read_covariance_sidecar(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_from, t_to, covs (N,6,6)) from a sidecar CSV; InputError naming the line on bad rows."""
    path = Path(path)
    rows_t, rows_c = [], []
    reader = csv.reader(_io.StringIO(read_text(path, "covariance sidecar")))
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
        rows_t.append(vals[:2])
        rows_c.append(check_covariance(vals[2:].reshape(6, 6), f"{path}:{lineno}", semidefinite=True))
    if not rows_t:
        raise InputError(f"{path}: no rows")
    t = np.asarray(rows_t)
    return t[:, 0], t[:, 1], np.asarray(rows_c)
