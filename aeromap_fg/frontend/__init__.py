"""Front end: one UAV frame + map priors -> a metric 6-DoF pose measurement.

Stages (each its own module): search geometry from the prior (``search``) -> scale-yaw
adapter and rectification (``adapters``, ``rectification``) -> feature matching
(``matchers``) -> optional geometric verification (``verification``) -> a pose solver
(``solvers``: OSM / vegetation mask, DEM lifting and RANSAC-PnP with refinement and
covariance, ``lifting``, ``pnp``, ``covariance``; or a baseline of ``baselines``) -> body
pose in site ENU (``localizer``, which orchestrates; settings in ``config``).  Offline
coarse priors live in ``priors``.
"""

from __future__ import annotations

__all__ = ["Localizer", "LocalizerConfig", "make_matcher"]


def __getattr__(name: str):
    # Lazy imports: ``import aeromap_fg.frontend`` stays cheap (the adapters subpackage and
    # the CLI import it) and torch is only touched when a learned matcher is built.
    if name in ("Localizer", "LocalizerConfig"):
        from aeromap_fg.frontend import localizer

        return getattr(localizer, name)
    if name == "make_matcher":
        from aeromap_fg.frontend.matchers import make_matcher

        return make_matcher
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
