"""Small pieces shared by the online loop's tests."""

from __future__ import annotations

import numpy as np

from aeromap_fg.types import PoseMeasurement


def failed(t: float) -> PoseMeasurement:
    """A front end's failed row at capture time ``t``."""
    return PoseMeasurement(t, np.full((4, 4), np.nan), np.full((6, 6), np.nan), None, "too_few_matches")
