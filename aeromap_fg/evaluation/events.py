"""Measurement events of a run for the figures: accepted, rejected and late map updates.

``stats.json`` (written by the back end, see docs/formats.md) lists capture times under
``updates``: ``accepted``, ``rejected`` and ``late`` (measurements that arrived after
their pose had left the estimator's window: ``dropped_late``). Older files have only the
first two; a count instead of a list is not a time list and is ignored.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

EVENT_KINDS = ("accepted", "rejected", "late")
LATE_KEYS = ("late", "dropped_late")


def update_events(stats_path: str | Path) -> dict[str, np.ndarray] | None:
    """``{"accepted", "rejected", "late": capture times}`` from a ``stats.json``; None without update lists."""
    from aeromap_fg.evaluation.runs import _update_times, read_updates
    from aeromap_fg.io.rundir import read_stats

    path = Path(stats_path)
    found = read_updates(path)
    if found is None:
        return None
    times, flags = found
    stats = read_stats(path) or {}
    block = stats.get("updates") if isinstance(stats.get("updates"), dict) else stats
    late = next((block[k] for k in LATE_KEYS if isinstance(block.get(k), list)), [])
    return {"accepted": times[flags], "rejected": times[~flags], "late": _update_times(late)}
