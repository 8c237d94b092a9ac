"""Loading trajectories for evaluation and associating them in time.

The files are read by the package's I/O layer (:mod:`aeromap_fg.io.trajectory`,
:mod:`aeromap_fg.io.covariance`); this module adds the evaluation's policy (an EuRoC
estimate is a TUM file, as in ``evo_ape euroc``; TUM estimates may repeat a timestamp, as
evo allows) and evo's association. KITTI files carry no timestamps: their poses get the
frame index as timestamp (or the times of a ``times.txt`` file), which makes association
by timestamp the same as association by index.

Association follows evo's ``sync.associate_trajectories`` (nearest timestamp within
``max_diff``, searched from the shorter trajectory) but returns the matched *indices*
as well, so per-pose data such as covariances can follow the poses.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.covariance import read_covariances, write_covariances
from aeromap_fg.io.trajectory import FORMATS, Trajectory, read_euroc, read_kitti, read_times, read_trajectory

__all__ = ["FORMATS", "Association", "associate", "load_trajectory", "read_covariances", "read_euroc", "read_kitti",
           "read_times", "write_covariances"]


def load_trajectory(path: str | Path, fmt: str = "tum", *, role: str = "estimate",
                    times: str | Path | None = None) -> Trajectory:
    """Read a trajectory file of format ``tum``, ``kitti`` or ``euroc`` for evaluation.

    As in evo's ``evo_ape euroc``, the EuRoC format applies to the ground truth only
    (``role="gt"``); estimates of EuRoC sequences are TUM files. TUM files may repeat a
    timestamp (each pose is associated, as evo does); timestamps that go backwards are an error.
    """
    if fmt not in FORMATS:
        raise InputError(f"unknown trajectory format {fmt!r} (choose from {', '.join(FORMATS)})")
    if fmt == "euroc" and role != "gt":
        fmt = "tum"
    return read_trajectory(path, fmt, times=times, allow_repeated=True)


@dataclass(frozen=True)
class Association:
    """Matched pose indices: ``gt`` poses ``gt_ids`` correspond to estimate poses ``est_ids``
    (``len`` pairs, in evo's ``matching_time_indices`` order)."""

    gt_ids: np.ndarray  # (M,) int: indices into the ground truth's poses
    est_ids: np.ndarray  # (M,) int: indices into the estimate's poses, pair by pair

    def __len__(self) -> int:
        return len(self.gt_ids)


def associate(gt: Trajectory, est: Trajectory, max_diff: float = 0.01, offset: float = 0.0,
              name: str = "estimate") -> Association:
    """Match poses by nearest timestamp exactly as evo's ``associate_trajectories`` does.

    ``offset`` is added to the estimate's timestamps. Raises InputError when no pair of
    timestamps lies within ``max_diff`` seconds.
    """
    from evo.core import sync

    # evo iterates over the shorter trajectory and searches the longer one; do the same
    # so that ties and duplicates resolve identically.
    est_longer = len(est) > len(gt)
    if est_longer:
        ids_short, ids_long = sync.matching_time_indices(gt.timestamps, est.timestamps, max_diff, offset)
        gt_ids, est_ids = ids_short, ids_long
    else:
        ids_short, ids_long = sync.matching_time_indices(est.timestamps, gt.timestamps, max_diff, -offset)
        est_ids, gt_ids = ids_short, ids_long
    if len(gt_ids) == 0:
        raise InputError(
            f"{name}: no timestamps within {max_diff} s of the ground truth's "
            f"(estimate {est.timestamps[0]:.3f}..{est.timestamps[-1]:.3f} s, "
            f"ground truth {gt.timestamps[0]:.3f}..{gt.timestamps[-1]:.3f} s)"
        )
    return Association(gt_ids=np.asarray(gt_ids, dtype=int), est_ids=np.asarray(est_ids, dtype=int))
