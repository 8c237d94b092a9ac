"""Trajectory files: TUM, KITTI and EuRoC, read and written in one place (docs/formats.md).

* TUM: ``timestamp x y z qx qy qz qw`` per line, ``#`` comments allowed, strictly increasing
  timestamps (``allow_repeated=True``: repeated ones too, as evo reads estimates).
* KITTI: 12 numbers per line (a row-major 3x4 ``[R | t]``), no timestamps: the frame index,
  a ``times.txt`` (one time per line) or a rate gives them.
* EuRoC: the MAV ``state_groundtruth_estimate0/data.csv`` (ns stamps, ``qw`` first),
  parsed by evo's ``file_interface`` so the numbers are evo's.

Every reader raises :class:`~aeromap_fg.errors.InputError` naming the file (and the line
where there is one) for a missing, unreadable or binary file and for bad content; no
reader returns a non-finite pose or a pose from a zero quaternion.
"""

from __future__ import annotations

import io as _io
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.files import os_reason, read_text, require_text_file
from aeromap_fg.lie import poses_from_tum_rows, tum_rows_from_poses

logger = logging.getLogger(__name__)

#: formats :func:`read_trajectory` reads
FORMATS = ("tum", "kitti", "euroc")


@dataclass(frozen=True)
class Trajectory:
    """Timestamped poses ``T_world_body`` (N, 4, 4) with strictly increasing times."""

    timestamps: np.ndarray
    poses: np.ndarray

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def positions(self) -> np.ndarray:
        return self.poses[:, :3, 3]


def read_tum(path: str | Path, *, allow_repeated: bool = False) -> Trajectory:
    """Read a TUM file; raises InputError naming the file and line on bad content.

    ``allow_repeated``: a timestamp may repeat (with a warning; real estimators write such
    files and evo associates each pose), but never go backwards.
    """
    path = Path(path)
    text = read_text(path, "trajectory file")
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 8:
            raise InputError(f"{path}:{lineno}: expected 8 TUM columns, found {len(parts)}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"{path}:{lineno}: non-numeric value in TUM row") from None
        if not np.all(np.isfinite(values)):
            raise InputError(f"{path}:{lineno}: non-finite value in TUM row")
        if np.linalg.norm(values[4:8]) < 1e-6:
            raise InputError(f"{path}:{lineno}: zero quaternion")
        rows.append(values)
    if not rows:
        raise InputError(f"{path}: no poses in trajectory file")
    data = np.asarray(rows)
    t = data[:, 0]
    dt = np.diff(t)
    back = np.nonzero(dt < 0 if allow_repeated else dt <= 0)[0]
    if back.size:
        what = "go backwards" if allow_repeated else "not strictly increasing"
        raise InputError(f"{path}: timestamps {what} at pose {back[0] + 1} (t={t[back[0] + 1]})")
    if allow_repeated and np.any(dt == 0):
        logger.warning("%s: %d repeated timestamps; each pose is associated as evo does", path, int(np.sum(dt == 0)))
    return Trajectory(timestamps=t, poses=poses_from_tum_rows(data[:, 1:8]))


def write_tum(path: str | Path, timestamps: np.ndarray, poses: np.ndarray, header: str | None = None) -> Path:
    """Write poses (N, 4, 4) with their timestamps as a TUM file (µs times, mm positions, 1e-9 quaternions)."""
    return write_tum_text(path, tum_text(timestamps, poses), header)


def tum_text(timestamps: np.ndarray, poses: np.ndarray) -> bytes:
    """The rows of a TUM file (no header) for poses (N, 4, 4) and their timestamps."""
    timestamps = np.asarray(timestamps, dtype=float).reshape(-1)
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    if len(poses) != len(timestamps):
        raise ValueError("timestamps and poses differ in length")
    # chunk by chunk (quaternions included): small temporaries, reused by the allocator,
    # where a long flight's whole arrays would be fresh memory (system time)
    return b"".join(format_fixed(np.column_stack([timestamps[s:s + _CHUNK], tum_rows_from_poses(poses[s:s + _CHUNK])]),
                                 _TUM_DECIMALS) for s in range(0, len(poses), _CHUNK))


def write_tum_text(path: str | Path, rows: bytes, header: str | None = None) -> Path:
    """Write a TUM file from its rows (``tum_text``) under ``header`` (each line a ``#`` comment)."""
    path = Path(path)
    comment = "" if header is None else "".join(f"# {h}\n" for h in header.splitlines())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as fh:  # the rows as they are (not copied behind the header)
            fh.write(comment.encode())
            fh.write(rows)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_reason(exc)}") from None
    return path


_TUM_DECIMALS = (6, 6, 6, 6, 9, 9, 9, 9)
_CHUNK = 8192  # rows formatted at once
_DIGITS3 = np.array([[48 + i // 100, 48 + i // 10 % 10, 48 + i % 10] for i in range(1000)], dtype=np.uint8).T.copy()


def format_fixed(data: np.ndarray, decimals: tuple[int, ...]) -> bytes:
    """The rows of ``data`` (N, K) as text, column k as ``"%.{decimals[k]}f"``, columns joined
    by spaces, each row ended by a newline: byte for byte what ``%`` formatting writes.

    Vectorised: each value's fraction (exact: ``|x| - floor(|x|)``) is scaled to a count of
    its last decimal, and the digits are laid out in a byte matrix.  The scaling rounds
    once, so it gives the correctly rounded decimal unless the scaled fraction lies within a
    few units in the last place of a halfway point; there, for values of 2^52 or more and
    for non-finite ones, the chunk of rows is written by ``%`` formatting instead, which rounds
    correctly (tests/io/test_tum_writer.py)."""
    data = np.asarray(data, dtype=float)
    line = " ".join(f"%.{d}f" for d in decimals) + "\n"
    if data.ndim != 2 or data.shape[1] != len(decimals):
        return ((line * len(data)) % tuple(data.ravel().tolist())).encode()
    out = []
    for s in range(0, len(data), _CHUNK):  # chunks whose byte matrix stays in cache
        part = data[s:s + _CHUNK]
        fast = _format_fixed_fast(part, decimals)
        out.append(fast if fast is not None else ((line * len(part)) % tuple(part.ravel().tolist())).encode())
    return b"".join(out)


def _format_fixed_fast(data: np.ndarray, decimals: tuple[int, ...]) -> bytes | None:
    """``format_fixed`` in array operations; None where it cannot be sure of a digit."""
    n = len(data)
    if n == 0:
        return b""
    if not np.isfinite(data).all():
        return None
    columns = []  # per column: sign, integer part, its width, the decimals' count
    for k, d in enumerate(decimals):
        x = data[:, k]
        a = np.abs(x)
        if a.max() >= 2.0 ** 52:
            return None
        ip = np.floor(a)
        scaled = (a - ip) * 10.0 ** d  # the fraction is exact; one rounding here, below half an ulp
        whole = np.floor(scaled)
        frac = scaled - whole  # exact
        if (np.abs(frac - 0.5) <= 4.0 * np.spacing(scaled)).any():
            return None  # near a halfway point: the exact value could round either way
        fp = whole.astype(np.int64) + (frac > 0.5)
        ip = ip.astype(np.int64) + (fp == 10 ** d)  # .9999996 -> 1.000000 (the digits are fp mod 10^d)
        columns.append((np.signbit(x), ip, fp, len(str(int(ip.max()))), d))
    # the text as a byte matrix, one row of bytes per character position (transposed at the
    # end), 0 where a line's number is shorter than its column's widest
    total = sum(1 + w + 1 + d + 1 for _, _, _, w, d in columns)
    M = np.zeros((total, n), dtype=np.uint8)
    row = 0
    for k, (neg, ip, fp, width, d) in enumerate(columns):
        rest = ip.copy()
        sign_at = np.full(n, row + width - 1)  # the position before the first digit
        for p in range(width):  # digits right to left; leading zeros left out (but a single 0)
            r = row + width - p
            if p == 0:
                M[r] = 48 + rest % 10
            else:
                some = rest > 0
                M[r] = np.where(some, 48 + rest % 10, 0)
                sign_at -= some
            rest //= 10
        M[sign_at[neg], np.flatnonzero(neg)] = ord("-")
        row += width + 1
        M[row] = ord(".")
        row += 1
        # decimals, left to right, all of them: three at a time from a table of 000 .. 999
        for p in range(d % 3):
            M[row + p] = 48 + (fp // 10 ** (d - 1 - p)) % 10
        for p in range(d % 3, d, 3):
            M[row + p:row + p + 3] = _DIGITS3[:, (fp // 10 ** (d - 3 - p)) % 1000]
        row += d
        M[row] = ord(" ") if k + 1 < len(columns) else ord("\n")
        row += 1
    flat = np.ascontiguousarray(M.T).ravel()
    return flat[flat != 0].tobytes()


def _check_poses(path: Path, poses: np.ndarray) -> None:
    if not np.all(np.isfinite(poses)):
        bad = int(np.nonzero(~np.isfinite(poses).all(axis=(1, 2)))[0][0])
        raise InputError(f"{path}: non-finite value in pose {bad}")


def read_times(path: str | Path) -> np.ndarray:
    """Read a KITTI ``times.txt`` (one timestamp per line, strictly increasing)."""
    path = Path(path)
    text = read_text(path, "timestamps file")
    try:
        stamps = np.loadtxt(_io.StringIO(text), dtype=float, comments="#", ndmin=1)
    except ValueError as exc:
        raise InputError(f"{path}: not a list of timestamps ({exc})") from None
    if stamps.ndim != 1 or not np.all(np.isfinite(stamps)) or np.any(np.diff(stamps) <= 0):
        raise InputError(f"{path}: timestamps must be one finite, strictly increasing value per line")
    return stamps


def _read_with_evo(path: str | Path, reader: str, kind: str):
    """``evo.tools.file_interface.<reader>(path)`` after our own text check; its errors as InputError."""
    from evo.tools import file_interface

    path = require_text_file(path, "trajectory file")
    try:
        return path, getattr(file_interface, reader)(str(path))
    except (file_interface.FileInterfaceException, ValueError) as exc:
        raise InputError(f"{path}: not a {kind} ({exc})") from None


def read_kitti(path: str | Path, times: str | Path | None = None, rate: float | None = None) -> Trajectory:
    """Read a KITTI pose file (12 numbers per line); timestamps: ``times`` file, else ``rate`` (Hz), else the frame index."""
    path, evo_path = _read_with_evo(path, "read_kitti_poses_file", "KITTI pose file")
    poses = np.asarray(evo_path.poses_se3, dtype=float)
    _check_poses(path, poses)
    R = poses[:, :3, :3]
    # KITTI stores R as 9 printed numbers: rounding leaves ~1e-6; more is a wrong file, not a pose
    err = np.abs(R.transpose(0, 2, 1) @ R - np.eye(3)).max(axis=(1, 2))
    bad = np.nonzero((err > 1e-3) | (np.linalg.det(R) < 0))[0]
    if bad.size:
        raise InputError(f"{path}:{bad[0] + 1}: rotation is not orthonormal (|R^T R - I| = {err[bad[0]]:.2g})")
    if times is not None:
        stamps = read_times(times)
        if len(stamps) != len(poses):
            raise InputError(f"{times}: {len(stamps)} timestamps for {len(poses)} poses in {path}")
    elif rate is not None:
        if not (np.isfinite(rate) and rate > 0):
            raise InputError(f"{path}: the rate of a KITTI file must be a positive number of Hz, not {rate}")
        stamps = np.arange(len(poses)) / float(rate)
    else:
        stamps = np.arange(len(poses), dtype=float)
    return Trajectory(timestamps=stamps, poses=poses)


def read_euroc(path: str | Path) -> Trajectory:
    """Read an EuRoC MAV ``state_groundtruth_estimate0/data.csv`` (ns timestamps)."""
    path, evo_traj = _read_with_evo(path, "read_euroc_csv_trajectory", "EuRoC csv trajectory")
    stamps = np.asarray(evo_traj.timestamps, dtype=float)
    poses = np.asarray(evo_traj.poses_se3, dtype=float)
    _check_poses(path, poses)
    bad = np.nonzero(np.diff(stamps) <= 0)[0]
    if bad.size:
        raise InputError(f"{path}: timestamps not strictly increasing at row {bad[0] + 1}")
    return Trajectory(timestamps=stamps, poses=poses)


def detect_format(path: str | Path) -> str:
    """``kitti`` (12 numbers on the first data line), ``euroc`` (a ``.csv`` with 8+ comma-separated values) or ``tum``."""
    path = Path(path)
    text = read_text(path, "trajectory file")
    first = next((ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
    n = len(first.replace(",", " ").split())
    if n == 12:
        return "kitti"
    if "," in first and n >= 8 and path.suffix.lower() == ".csv":
        return "euroc"
    return "tum"


def read_trajectory(path: str | Path, fmt: str = "tum", *, times: str | Path | None = None, rate: float | None = None,
                    allow_repeated: bool = False) -> Trajectory:
    """Read a trajectory of format ``tum``, ``kitti``, ``euroc`` or ``auto`` (:func:`detect_format`).

    ``times`` / ``rate`` give a KITTI file its timestamps; ``allow_repeated`` lets a TUM
    file repeat a timestamp (evaluation of estimates, as evo does).
    """
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt not in FORMATS:
        raise InputError(f"unknown trajectory format {fmt!r} (choose from {', '.join(FORMATS)}, auto)")
    if fmt == "kitti":
        return read_kitti(path, times=times, rate=rate)
    if fmt == "euroc":
        return read_euroc(path)
    return read_tum(path, allow_repeated=allow_repeated)
