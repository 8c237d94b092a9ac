"""Profile a front-end preset on lowalt frames: per frame status, error, ms_* extras, attempts, matcher sub-stages."""
import argparse, json, os, time, sys
import numpy as np
import yaml

p = argparse.ArgumentParser()
p.add_argument("--flight", required=True)
p.add_argument("--preset", default="fast")
p.add_argument("--set", action="append", default=[])
p.add_argument("--every", type=int, default=2)
p.add_argument("--offset", type=int, default=0)
p.add_argument("--limit", type=int)
p.add_argument("--prior-sigma", type=float, default=20.0)
p.add_argument("--heading-sigma", type=float, default=5.0)
p.add_argument("--out")
a = p.parse_args()

from aeromap_fg.benchmarks._frames import load_frames
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.frontend.priors import prior_covariance
from aeromap_fg.frontend.matchers import xfeat_lighterglue as xl

T = {}
def timed(name, fn):
    def w(*args, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            T[name] = T.get(name, 0.0) + 1000 * (time.perf_counter() - t0)
            T["n_" + name] = T.get("n_" + name, 0) + 1
    return w
C = xl.XFeatLighterGlueMatcher
for stage in ("dense", "backbone"):  # this code's detector stage; dcf7867's backbone
    if hasattr(C, stage):
        setattr(C, stage, timed(stage, getattr(C, stage)))
C._features = timed("features", C._features)
C.match = timed("match", C.match)

over = {}
for kv in a.set:
    k, v = kv.split("=", 1)
    over[k] = yaml.safe_load(v)
cfg = frontend_config(a.preset, over)
groups = load_frames([a.flight], a.every, a.limit, a.prior_sigma, a.heading_sigma, 0, None, a.offset)
rows = []
for flight, site, items in groups:
    loc = Localizer(site, flight.camera, cfg)
    glue = getattr(loc.matcher, "glue", None)
    if glue is not None:
        glue.forward = timed("glue", glue.forward)
    for frame, Tt, prior in items:
        img = flight.read_image(frame)
        cov = prior_covariance(prior, a.prior_sigma, a.heading_sigma)
        T.clear()
        c0, w0 = time.process_time(), time.perf_counter()
        m = loc.localize(img, frame.t, frame.gimbal_rpy_deg, prior, prior_cov=cov)
        cpu, wall = 1000 * (time.process_time() - c0), 1000 * (time.perf_counter() - w0)
        err = float(np.linalg.norm(m.T_world_body[:2, 3] - Tt[:2, 3])) if m.status == "ok" else None
        ex = {k: v for k, v in m.extras.items() if isinstance(v, (int, float, str)) and (k.startswith("ms_") or k in (
            "yaw_hypotheses", "search_tiles", "search_mode", "match_gsd_m", "tile_px", "n_raw", "n_inliers", "uav_gsd_m", "yaw_offset_deg", "rectification"))}
        r = {"t": frame.t, "status": m.status, "err_h": err, "cpu": cpu, "wall": wall, **ex, **{"m_" + k: v for k, v in T.items()}}
        rows.append(r)
        print(json.dumps({k: (round(v, 1) if isinstance(v, float) else v) for k, v in r.items()}), flush=True)
ok = [r for r in rows if r["err_h"] is not None and r["err_h"] <= 5]
print(f"SUMMARY {a.preset} {over} n={len(rows)} within5={len(ok)} ({len(ok)/len(rows):.1%}) cpu={np.mean([r['cpu'] for r in rows]):.0f} wall={np.mean([r['wall'] for r in rows]):.0f} load={os.getloadavg()}")
if a.out:
    json.dump({"args": vars(a), "rows": rows, "load": os.getloadavg()}, open(a.out, "w"), indent=1)
