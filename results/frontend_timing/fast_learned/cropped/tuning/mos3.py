"""Tuning probe of the screening mosaic (97a2fa1): needs that commit's `Matcher.tile_features(budget_scale=...)`,
removed again in c801cb6; kept as the record of how the mosaic rows were made."""
import numpy as np
from aeromap_fg.benchmarks._frames import load_frames
from aeromap_fg.benchmarks.single_frame import shared_matcher
from aeromap_fg.config import load_yaml, resolve_preset
from scipy.spatial import cKDTree
cfg = load_yaml(resolve_preset("fast", "frontend"))
flight, site, items = load_frames(["/tmp/lowalt_s0/flights/lowalt_flight"], 2, None, 20.0, 5.0, 0, offset=22)[0]
matcher = shared_matcher(cfg["matcher"], 1, cfg)
f, T, prior = items[0]
img = site.tile((T[0, 3], T[1, 3]), 300.0, 1152, yaw_rad=0.0).image
mo = matcher.tile_features(img, budget_scale=float("inf"))
def cmp(x0, y0, n):
    own = matcher.tile_features(np.ascontiguousarray(img[y0:y0 + n, x0:x0 + n])).strongest(512)
    p = mo.points - [x0, y0]
    keep = np.all((p >= -0.5) & (p <= n - 0.5), 1)
    cut = mo.subset(keep).strongest(512); cp = p[keep][np.argsort(-mo.scores[keep], kind="stable")[:512]]
    d, j = cKDTree(cp).query(own.points)
    print(x0, y0, n, f"{(d < 1.5).mean():.2f}")
for x0, y0, n in [(320, 320, 416), (328, 328, 416), (324, 324, 416), (320, 320, 425), (321, 317, 425)]:
    cmp(x0, y0, n)
