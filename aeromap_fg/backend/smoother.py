"""Old import path of ``fixed-lag`` and ``isam2``: the smoothers live in
:mod:`aeromap_fg.backend.estimators` (``graph``, ``fixed_lag``, ``isam2``)."""

from aeromap_fg.backend.estimators.fixed_lag import FixedLagSmoother
from aeromap_fg.backend.estimators.graph import GraphSmoother, X
from aeromap_fg.backend.estimators.isam2 import Isam2Smoother

__all__ = ["FixedLagSmoother", "GraphSmoother", "Isam2Smoother", "X"]
