"""Flight frames with seeded offline priors for the front-end benchmarks (single frame, registration; not a benchmark itself).

One generator over all flights, in order: each frame's prior is its reference pose plus
``noisy_prior``'s seeded error, so two benches given the same flights, stride and seed
see the same priors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def with_heading(T: np.ndarray, heading_deg: float) -> np.ndarray:
    """``T`` turned about the world z axis so that its body heading is ``heading_deg`` (clockwise from north)."""
    from scipy.spatial.transform import Rotation

    from aeromap_fg.frontend.localizer import heading_of

    out = np.array(T, float)
    dpsi = np.radians(heading_deg) - heading_of(out[:3, :3])
    out[:3, :3] = Rotation.from_rotvec([0.0, 0.0, -dpsi]).as_matrix() @ out[:3, :3]  # heading is clockwise
    return out


def load_frames(flight_dirs: list[str | Path], every: int, limit: int | None, prior_sigma: float, heading_sigma: float, seed: int,
                site_arg: str | Path | None = None, offset: int = 0, metadata_heading: bool = False) -> list[tuple]:
    """``[(flight, site, [(frame, T_world_body_true, prior_T), ...]), ...]``: frames ``offset::every``
    (the first ``limit``) of each flight, its site (``site_arg`` or the one the flight names).

    ``metadata_heading``: the prior's heading is the frame's recorded ``heading_deg`` where it has one."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.priors import interpolate_pose, noisy_prior
    from aeromap_fg.site import load_site

    rng = np.random.default_rng(seed)
    groups = []
    for d in flight_dirs:
        flight = load_flight(d)
        site = load_site(site_arg or flight.site_path)
        frames = flight.frames[offset::every]
        if limit:
            frames = frames[:limit]
        items = []
        for f in frames:
            T = interpolate_pose(flight.gt.timestamps, flight.gt.poses, f.t)
            prior = noisy_prior(T, rng, prior_sigma, heading_sigma)
            if metadata_heading and f.heading_deg is not None:  # the recorded heading (may be a half turn off)
                prior = with_heading(prior, f.heading_deg)
            items.append((f, T, prior))
        groups.append((flight, site, items))
    return groups
