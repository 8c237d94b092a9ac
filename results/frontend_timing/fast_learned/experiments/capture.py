"""Save the (uav, tile) image pairs the fast preset's localizer matches, for micro-benchmarks."""
import os
PAIRS = os.environ.get("PAIRS", "/tmp/fast_learned_pairs.npz")  # the image pairs capture.py writes (lowalt seed 0, tuning)
import sys, numpy as np
from aeromap_fg.benchmarks._frames import load_frames
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.frontend.priors import prior_covariance
cfg = frontend_config("fast", {"map_upsample_max": 2.0})
groups = load_frames(["/tmp/lowalt_s0/flights/lowalt_flight"], 8, 4, 20.0, 5.0, 0, None, 1)
pairs = []
for flight, site, items in groups:
    loc = Localizer(site, flight.camera, cfg)
    orig = loc.matcher.match
    loc.matcher.match = lambda u, t: (pairs.append((u.copy(), t.copy())), orig(u, t))[1]
    for frame, Tt, prior in items:
        loc.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, prior, prior_cov=prior_covariance(prior, 20.0, 5.0))
np.savez_compressed(PAIRS, **{f"u{i}": u for i, (u, t) in enumerate(pairs)}, **{f"t{i}": t for i, (u, t) in enumerate(pairs)})
print(len(pairs), [(u.shape, t.shape) for u, t in pairs])
