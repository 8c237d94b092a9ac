"""TUM trajectory files: ``timestamp x y z qx qy qz qw`` per line, '#' comments allowed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.lie import poses_from_tum_rows, tum_rows_from_poses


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


def read_tum(path: str | Path) -> Trajectory:
    """Read a TUM file; raises InputError naming the file and line on bad content."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"trajectory file not found: {path}")
    rows = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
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
        rows.append(values)
    if not rows:
        raise InputError(f"{path}: no poses in trajectory file")
    data = np.asarray(rows)
    t = data[:, 0]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise InputError(f"{path}: timestamps not strictly increasing at pose {bad[0] + 1} (t={t[bad[0] + 1]})")
    q_norm = np.linalg.norm(data[:, 4:8], axis=1)
    if np.any(q_norm < 1e-6):
        raise InputError(f"{path}: zero quaternion at pose {int(np.argmin(q_norm))}")
    return Trajectory(timestamps=t, poses=poses_from_tum_rows(data[:, 1:8]))


def write_tum(path: str | Path, timestamps: np.ndarray, poses: np.ndarray, header: str | None = None) -> Path:
    """Write poses (N, 4, 4) with their timestamps as a TUM file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    timestamps = np.asarray(timestamps, dtype=float).reshape(-1)
    rows = tum_rows_from_poses(poses)
    if len(rows) != len(timestamps):
        raise ValueError("timestamps and poses differ in length")
    data = np.column_stack([timestamps, rows])
    comment = "" if header is None else "".join(f"# {h}\n" for h in header.splitlines())
    with path.open("w") as fh:
        fh.write(comment)
        np.savetxt(fh, data, fmt=["%.6f"] + ["%.6f"] * 3 + ["%.9f"] * 4)
    return path
