"""Pose covariances: the one validity check, and the per-pose covariance CSV.

Covariances are 6x6 in GTSAM's Pose3 tangent order ``[rx, ry, rz, tx, ty, tz]`` (rad, m)
for a right perturbation, stored row-major (docs/formats.md, "Conventions"). The CSV
``t,cov_00,...,cov_55`` holds one covariance per pose time (a run directory's
``causal_cov.csv`` / ``smoothed_cov.csv``, ``aeromap-fg evaluate --cov``).

Every reader and the back end check covariances with :func:`check_covariance`, so a
matrix accepted in one place is accepted everywhere: symmetric to 1e-6 of its largest
entry (text files round to a few ulps; anything larger is a wrong matrix, not rounding),
positive definite, or positive semi-definite down to -1e-12 of its scale where a
singular direction is legitimate (odometry increments with an unobserved axis).
"""

from __future__ import annotations

import csv
import io as _io
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.files import read_text, write_text

COV_COLUMNS = [f"cov_{i}{j}" for i in range(6) for j in range(6)]
COV_HEADER = ["t", *COV_COLUMNS]

#: relative asymmetry tolerated (of the largest entry)
SYMMETRY_RTOL = 1e-6
#: a semi-definite matrix may have eigenvalues down to -this times its largest entry
PSD_RTOL = 1e-12


def check_covariance(cov: np.ndarray, where: str, *, semidefinite: bool = False) -> np.ndarray:
    """The symmetrised covariance; InputError at ``where`` unless finite, 6x6, symmetric, positive (semi-)definite."""
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (6, 6) or not np.all(np.isfinite(cov)):
        raise InputError(f"{where}: covariance must be a finite 6x6 matrix")
    scale = max(float(np.max(np.abs(cov))), 1e-300)
    if float(np.max(np.abs(cov - cov.T))) > SYMMETRY_RTOL * scale:
        raise InputError(f"{where}: covariance is not symmetric")
    cov = 0.5 * (cov + cov.T)
    try:
        np.linalg.cholesky(cov)  # fast path: positive definite
        return cov
    except np.linalg.LinAlgError:
        pass
    eig_min = float(np.min(np.linalg.eigvalsh(cov)))
    if not semidefinite or eig_min < -PSD_RTOL * scale:
        kind = "semi-definite" if semidefinite else "definite"
        raise InputError(f"{where}: covariance is not positive {kind} (min eigenvalue {eig_min:.3g})")
    return cov


def format_float(value: float) -> str:
    """Shortest text that reads back to the same float (every CSV writer of the package uses it)."""
    return repr(float(value))


def read_covariances(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a pose-covariance CSV (header ``t,cov_00,...,cov_55``): (t (N,), cov (N, 6, 6)).

    Further columns are ignored. A missing header, a short, non-numeric or non-finite row,
    or a matrix that is not symmetric positive definite raises InputError naming the line.
    """
    path = Path(path)
    text = read_text(path, "covariance file")
    rows = csv.reader(_io.StringIO(text))
    header = [h.strip() for h in next(rows, [])]
    if header[:37] != COV_HEADER:
        raise InputError(f"{path}: expected a header 't,cov_00,...,cov_55'")
    times, covs = [], []
    for lineno, row in enumerate(rows, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < 37:
            raise InputError(f"{path}:{lineno}: {len(row)} columns, expected 37")
        try:
            values = np.array([float(c) for c in row[:37]])
        except ValueError:
            raise InputError(f"{path}:{lineno}: non-numeric value") from None
        if not np.all(np.isfinite(values)):
            raise InputError(f"{path}:{lineno}: non-finite covariance value")
        times.append(values[0])
        covs.append(check_covariance(values[1:].reshape(6, 6), f"{path}:{lineno}"))
    return np.asarray(times, dtype=float), np.asarray(covs, dtype=float).reshape(-1, 6, 6)


def write_covariances(path: str | Path, timestamps: np.ndarray, covariances: np.ndarray) -> Path:
    """Write per-pose 6x6 covariances as the CSV :func:`read_covariances` reads (full float precision)."""
    path = Path(path)
    timestamps = np.asarray(timestamps, dtype=float).reshape(-1)
    covariances = np.asarray(covariances, dtype=float).reshape(-1, 36)
    if len(timestamps) != len(covariances):
        raise ValueError(f"{len(timestamps)} timestamps for {len(covariances)} covariances")
    # the lines csv.writer would write (no field of a float's repr needs quoting), joined
    # directly: a third less time on a long flight's file
    rows = np.column_stack([timestamps, covariances]).tolist()
    lines = [",".join(COV_HEADER), *(",".join(map(format_float, r)) for r in rows)]
    write_text(path, "\n".join(lines) + "\n")
    return path

