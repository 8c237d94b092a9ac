"""Dense-core frames, the single-frame bench's prior: building matches dropped (the paper) vs lifted on the DSM.

usage: dsm_bench.py CONDITION OUT.json FLIGHTS... [--stride K]
CONDITION: drop | dsm.  The front end is today's Localizer (sift, preset default); dsm
monkeypatches the DEM-PnP solver's lift_matches with surface=SurfaceLift(site) (the wiring
proposed for LocalizerConfig.building_lift: dsm).  Frames: every K-th map-update frame of
the cached online run (runs/paper_online/runs_online/F/ours-ekf/measurements.csv), as
docs/online_frontend.md.  Prior: truth + N(0, 20 m) E/N + N(0, 5 deg) heading, seeded per
frame from (flight, frame index): the same priors for both conditions.
"""
import json, os, sys, time, resource, functools, zlib
from pathlib import Path
import numpy as np
from aeromap_fg.flight import load_flight
from aeromap_fg.site import load_site
from aeromap_fg.io.measurements import read_measurements
from aeromap_fg.lie import interpolate_poses
from aeromap_fg.frontend import solvers
from aeromap_fg.frontend.lifting import SurfaceLift, lift_matches
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.frontend.priors import noisy_prior, prior_covariance
from aeromap_fg.stages.localize import frontend_config

cond, out = sys.argv[1], sys.argv[2]
args = sys.argv[3:]
stride = 1
if "--stride" in args:
    i = args.index("--stride"); stride = int(args[i + 1]); args = args[:i] + args[i + 2:]
root = Path("/work/main/runs/paper_online")
site = load_site("/tmp/h4/dsmworld/sites/t3d_dense_core")
if cond == "dsm-shift2":  # sensitivity: the DSM misregistered by 2.1 m (3 px east, 3 px north) against the map
    site.dsm = np.full_like(site.dsm, np.nan)
    site.dsm[:-3, 3:] = load_site("/tmp/h4/dsmworld/sites/t3d_dense_core").dsm[3:, :-3]
if cond in ("dsm", "dsm-shift2"):
    solvers.lift_matches = functools.partial(lift_matches, surface=SurfaceLift(site))
elif cond != "drop":
    raise SystemExit(f"unknown condition {cond}")
counts = []
_orig = solvers.lift_matches
def _counting(*a, **k):
    r = _orig(*a, **k); counts.append((r.n_in, r.n_building, r.n_surface, int(r.keep.sum()))); return r
solvers.lift_matches = _counting
rows = []
t0 = time.perf_counter()
for f in args:
    flight = load_flight(root / f"world/flights/{f}")
    loc = Localizer(site, flight.camera, frontend_config("default", {"matcher": "sift"}))
    ms = read_measurements(root / f"runs_online/{f}/ours-ekf/measurements.csv", include_failed=True)[::stride]
    t = np.array([m.t_capture for m in ms])
    G, _ = interpolate_poses(flight.gt.timestamps, flight.gt.poses, t)
    frames = {round(fr.t, 3): fr for fr in flight.frames}
    for k, (m, g) in enumerate(zip(ms, G)):
        rng = np.random.default_rng([zlib.crc32(f.encode()), k])
        prior = noisy_prior(g, rng, 20.0, 5.0); pc = prior_covariance(prior, 20.0, 5.0)
        fr = frames[round(m.t_capture, 3)]
        counts.clear()
        s = time.process_time()
        r = loc.localize(flight.read_image(fr), fr.t, fr.gimbal_rpy_deg, prior, prior_cov=pc)
        e = float(np.linalg.norm(r.T_world_body[:3, 3] - g[:3, 3])) if r.status == "ok" else None
        c = counts[-1] if counts else (None,) * 4
        rows.append({"flight": f, "t": m.t_capture, "status": r.status, "err_m": e,
                     "n_raw": r.extras.get("n_raw"), "n_lift_in": c[0], "n_building_dropped": c[1], "n_surface": c[2],
                     "n_kept": c[3], "n_inliers": r.extras.get("n_inliers"), "cpu_s": time.process_time() - s})
        print(cond, f, m.t_capture, r.status, e, c, f"{rows[-1]['cpu_s']:.1f}s", flush=True)
ru = resource.getrusage(resource.RUSAGE_SELF)
json.dump({"condition": cond, "wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime, "rows": rows,
           "load": open("/proc/loadavg").read().split()[:3]}, open(out, "w"), indent=1)
