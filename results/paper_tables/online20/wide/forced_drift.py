"""Issue 13, lost mode, tuning: the loop's causal estimate put OFF metres off at the start (claiming OFF / RATIO of
1-sigma), on a widened tiny-preset world (1.1 km at 1 m, seed 0, a 400 m flight at 0.5 Hz map updates).

    python results/paper_tables/online20/wide/forced_drift.py WORLD_DIR OUT.json

WORLD_DIR: made by this script when missing. For each (OFF, RATIO): the time to re-anchor (< 10 m), the
max error after, the frames searched wide and the wide search's CPU ms per frame.
"""
import dataclasses, json, resource, sys, time
from pathlib import Path

import numpy as np

from aeromap_fg.backend import make_estimator
from aeromap_fg.backend.config import load_backend_config
from aeromap_fg.flight import load_flight
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.lie import interpolate_poses
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.pipeline.online import OnlineConfig, WideSearchConfig, flight_localize_fn, flight_wide_fn, run_online
from aeromap_fg.site import load_site
from aeromap_fg.stages.fuse import initial_estimate
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.types import Estimate

world_dir, out = Path(sys.argv[1]), Path(sys.argv[2])
if not (world_dir / "simulation.json").is_file():
    from aeromap_fg.sim.config import load_sim_config
    from aeromap_fg.stages.simulate import main as simulate_world

    cfg = load_sim_config("tiny")
    site = dataclasses.replace(cfg.sites[0], size_m=(1100.0, 1100.0), gsd_m=1.0)
    fl = dataclasses.replace(cfg.flights[0], length_m=400.0, frame_rate_hz=0.5, vo_rate_hz=0.0)
    simulate_world(dataclasses.replace(cfg, name="tiny-wide", sites=[site], flights=[fl]), world_dir, seed=0, progress=False)
f = load_flight(world_dir / "flights" / "tiny_flight")
loc = Localizer(load_site(f.site_path), f.camera, frontend_config("default", {"matcher": "sift"}))
steps = list(ref_odometry(f.gt, seed=1, alpha=(0.01, 0.002, 0.01, 0.02), beta_p=0.01, beta_R_deg=0.1))
init = initial_estimate(f.gt, steps)
rows = []
for off in (300.0, 450.0, 600.0):
    for ratio in (3.0, 4.5):
        T = init.T_world_body.copy()
        T[:2, 3] -= np.sign(T[:2, 3]) * off / np.sqrt(2.0)  # towards the site's centre
        sigma = off / ratio
        P = np.diag([np.radians(2.0) ** 2] * 3 + [0.0] * 3)
        P[3:, 3:] = T[:3, :3].T @ np.diag([sigma ** 2, sigma ** 2, 1.0]) @ T[:3, :3]
        est = make_estimator("ekf", load_backend_config("paper"))
        cfg = OnlineConfig(latency_s=1.0, wide=WideSearchConfig(enabled=True))
        c0 = time.process_time()
        on = run_online(est, Estimate(init.t, T, P), steps, f.frames, lambda fr: fr.t, flight_localize_fn(f, loc), cfg,
                        progress=False, wide=flight_wide_fn(f, loc, cfg.wide))
        cpu = time.process_time() - c0
        c = est.trajectory("causal")
        ref, _ = interpolate_poses(f.gt.timestamps, f.gt.poses, c.timestamps)
        e = np.linalg.norm(c.positions - ref[:, :3, 3], axis=1)
        ok = e < 10.0
        t_found = float(c.timestamps[np.argmax(ok)] - c.timestamps[0]) if ok.any() else None
        wide_rows = [m for m in on.measurements if m.extras["wide_candidates"] > 0]
        rows.append({"off_m": off, "claimed_sigma_m": sigma, "reanchored_after_s": t_found,
                     "max_err_after_m": float(e[np.argmax(ok):].max()) if ok.any() else None,
                     "frames": len(on.measurements), "searched_wide": len(wide_rows),
                     "found_wide": sum(m.extras["search"] == "wide" for m in on.measurements),
                     "wide_cpu_ms_per_searched_frame": float(np.mean([m.extras["wide_cpu_ms"] for m in wide_rows])) if wide_rows else 0.0,
                     "loop_cpu_s": cpu})
        print(rows[-1], flush=True)
out.write_text(json.dumps({"command": "python " + " ".join(sys.argv), "rows": rows}, indent=2))
