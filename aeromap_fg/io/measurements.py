"""The measurements CSV (front end -> back end): one absolute body pose per camera frame.

Columns (header row required, order of the first 46 fixed, further columns optional):
``t_capture, t_arrival, status, x, y, z, qx, qy, qz, qw, cov_00 ... cov_55`` then any
extras (match counts, per-stage milliseconds): the front end's are the fields of
:class:`~aeromap_fg.types.FrontendExtras` (``EXTRA_COLUMNS``), read back typed; columns it
does not name are kept in its ``other``.  See docs/formats.md.
"""

from __future__ import annotations

import csv
import io as _io
import math
from pathlib import Path
from typing import Iterable

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.covariance import COV_COLUMNS, check_covariance
from aeromap_fg.io.files import os_reason, read_text
from aeromap_fg.lie import make_T, quat_xyzw_to_R, R_to_quat_xyzw
from aeromap_fg.types import EXTRA_COLUMNS, FrontendExtras, PoseMeasurement

POSE_COLUMNS = ["x", "y", "z", "qx", "qy", "qz", "qw"]
CORE_COLUMNS = ["t_capture", "t_arrival", "status", *POSE_COLUMNS, *COV_COLUMNS]


def _fmt(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, (float, np.floating)):  # numpy 2's repr would write "np.float64(...)"
        return "" if math.isnan(value) else repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


def write_measurements(path: str | Path, measurements: Iterable[PoseMeasurement], extra_columns: list[str] | None = None) -> Path:
    """Write measurements; failed ones (status != 'ok') keep their timestamp, empty pose."""
    path = Path(path)
    measurements = list(measurements)
    if extra_columns is None:  # the extras any row has: the record's fields in their order, then the others as first seen
        seen = list(dict.fromkeys(key for m in measurements for key in m.extras))
        order = {name: i for i, name in enumerate(EXTRA_COLUMNS)}
        extra_columns = sorted(seen, key=lambda key: (order.get(key, len(order)), seen.index(key)))
    fh = _io.StringIO(newline="")
    writer = csv.writer(fh)
    writer.writerow(CORE_COLUMNS + extra_columns)
    for m in measurements:
        row: list[str] = [repr(float(m.t_capture)), _fmt(None if m.t_arrival is None else float(m.t_arrival)), m.status]
        if m.status == "ok":
            T = np.asarray(m.T_world_body, dtype=float)
            row += [repr(float(v)) for v in T[:3, 3]]
            row += [repr(float(v)) for v in R_to_quat_xyzw(T[:3, :3])]
            row += [repr(float(v)) for v in np.asarray(m.cov_xi, dtype=float).reshape(36)]
        else:
            row += [""] * (len(POSE_COLUMNS) + len(COV_COLUMNS))
        row += [_fmt(m.extras.get(key)) for key in extra_columns]
        writer.writerow(row)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as out:
            out.write(fh.getvalue())
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_reason(exc)}") from None
    return path


def _parse_float(text: str, path: Path, lineno: int, column: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{path}:{lineno}: column {column!r} is not a number: {text!r}") from None


def read_measurements(path: str | Path, include_failed: bool = False) -> list[PoseMeasurement]:
    """Read a measurements CSV.

    Rows whose status is not ``ok`` are skipped unless ``include_failed``.  Non-finite
    values, a non-symmetric or non-positive-definite covariance, or a missing column
    raise InputError naming the file and line.
    """
    path = Path(path)
    text = read_text(path, "measurements file")
    reader = csv.reader(_io.StringIO(text, newline=""))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InputError(f"{path}: empty measurements file") from None
    missing = [c for c in CORE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing columns {missing[:4]}{'...' if len(missing) > 4 else ''}")
    index = {name: i for i, name in enumerate(header)}
    extra_names = [h for h in header if h not in CORE_COLUMNS]
    out: list[PoseMeasurement] = []
    last_t = -math.inf
    for lineno, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < len(header):
            raise InputError(f"{path}:{lineno}: {len(row)} columns, header has {len(header)}")
        t_capture = _parse_float(row[index["t_capture"]], path, lineno, "t_capture")
        if not math.isfinite(t_capture):
            raise InputError(f"{path}:{lineno}: non-finite t_capture")
        if t_capture < last_t:
            raise InputError(f"{path}:{lineno}: t_capture {t_capture} goes back in time (previous {last_t})")
        last_t = t_capture
        arrival_text = row[index["t_arrival"]].strip()
        t_arrival = None if arrival_text == "" else _parse_float(arrival_text, path, lineno, "t_arrival")
        if t_arrival is not None and (not math.isfinite(t_arrival) or t_arrival < t_capture):
            raise InputError(f"{path}:{lineno}: t_arrival {t_arrival} is before t_capture {t_capture} or not finite")
        status = row[index["status"]].strip()
        try:
            extras = FrontendExtras.from_columns({name: row[index[name]] for name in extra_names})
        except (ValueError, OverflowError) as exc:
            raise InputError(f"{path}:{lineno}: an extras column is not a number of its kind ({exc})") from None
        if status != "ok":
            if include_failed:
                out.append(PoseMeasurement(t_capture, np.full((4, 4), np.nan), np.full((6, 6), np.nan), t_arrival, status or "failed", extras))
            continue
        pose = np.array([_parse_float(row[index[c]], path, lineno, c) for c in POSE_COLUMNS])
        cov = np.array([_parse_float(row[index[c]], path, lineno, c) for c in COV_COLUMNS]).reshape(6, 6)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(cov))):
            raise InputError(f"{path}:{lineno}: non-finite pose or covariance")
        q_norm = np.linalg.norm(pose[3:])
        if q_norm < 1e-6:
            raise InputError(f"{path}:{lineno}: zero quaternion")
        check_covariance(cov, f"{path}:{lineno}")
        T = make_T(quat_xyzw_to_R(pose[3:] / q_norm), pose[:3])
        out.append(PoseMeasurement(t_capture, T, cov, t_arrival, "ok", extras))
    return out


__all__ = ["CORE_COLUMNS", "COV_COLUMNS", "EXTRA_COLUMNS", "POSE_COLUMNS", "check_covariance", "read_measurements", "write_measurements"]

