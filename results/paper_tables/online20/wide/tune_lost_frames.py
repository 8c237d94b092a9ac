"""Issue 13, lost mode, tuning (never the held-out flights): lost frames of a tuning world searched wide from a
prior put off the way a dead-reckoned estimate drifts on f18 (horizontal 200-500 m, height -0.4x..+1.8x the
height above the DEM, heading 5-20 deg, pitch 10-40 deg), claiming 1/2.5 of each offset as its 1-sigma (f18's
tail: its claimed sigma was 1/2.4-1/2.8 of its error).

    python results/paper_tables/online20/wide/tune_lost_frames.py FLIGHT_DIR EVERY OUT.json '{"name": {wide fields}}' ...

Per configuration: frames localized from a wide candidate within 10 m of the truth, wrong (> 20 m), and the CPU
seconds per frame (retrieval and candidates).  sift, building_lift dsm (the 20-flight run's front end).
"""
import json, sys, time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation as Rot

from aeromap_fg.flight import load_flight
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.pipeline.online import WideSearchConfig, flight_image_reader, flight_localize_fn, flight_wide_fn
from aeromap_fg.site import load_site
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.types import Estimate

fpath, every, out = Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
configs = {k: v for a in sys.argv[4:] for k, v in json.loads(a).items()}
fl = load_flight(fpath)
loc = Localizer(load_site(fl.site_path), fl.camera, frontend_config("default", {"matcher": "sift", "building_lift": "dsm"}))
read = flight_image_reader(fl)
localize = flight_localize_fn(fl, loc, read)
fns = {name: flight_wide_fn(fl, loc, WideSearchConfig(enabled=True, **cfg), read) for name, cfg in configs.items()}
gt = np.loadtxt(fpath / "gt.tum")
rng = np.random.default_rng(int(sys.argv[0].__len__()))  # fixed seed
rows = []
for fr in fl.frames[::every]:
    i = np.searchsorted(gt[:, 0], fr.t - 1e-6)
    G = np.eye(4); G[:3, :3] = Rot.from_quat(gt[i, 4:8]).as_matrix(); G[:3, 3] = gt[i, 1:4]
    agl = G[2, 3] - loc.ground_height(*G[:2, 3])
    a, r = rng.uniform(0, 2 * np.pi), rng.uniform(200, 500)
    dz, dyaw, dpitch = agl * rng.uniform(-0.4, 1.8), rng.choice([-1, 1]) * rng.uniform(5, 20), rng.choice([-1, 1]) * rng.uniform(10, 40)
    T = G.copy()
    T[:3, 3] += (r * np.cos(a), r * np.sin(a), dz)
    T[:3, :3] = Rot.from_euler("z", dyaw, degrees=True).as_matrix() @ G[:3, :3] @ Rot.from_euler("y", dpitch, degrees=True).as_matrix()
    world = np.diag([(r / 2.5) ** 2] * 2 + [max(abs(dz) / 2.5, 10.0) ** 2])
    P = np.zeros((6, 6)); P[:3, :3] = np.eye(3) * np.radians(17.0) ** 2; P[3:, 3:] = T[:3, :3].T @ world @ T[:3, :3]
    row = {"t": fr.t, "agl": agl, "dz": dz, "dyaw": dyaw, "dpitch": dpitch, "off_m": r}
    for name, wide in fns.items():
        c0 = time.process_time()
        cands = wide(fr, Estimate(fr.t, T, P))
        err, rank = None, None
        for k, (Tc, Pc) in enumerate(cands):
            m = localize(fr, Tc, prior_cov=Pc)
            if m.status == "ok":
                err, rank = float(np.linalg.norm(m.T_world_body[:3, 3] - G[:3, 3])), k
                break
        row[name] = {"err_m": err, "rank": rank, "n_cand": len(cands), "cpu_s": time.process_time() - c0,
                     "cand_dist_m": [float(np.hypot(*(Tc[:2, 3] - G[:2, 3]))) for Tc, _ in cands]}
    rows.append(row)
    print(json.dumps({k: (v if not isinstance(v, dict) else f"{v['err_m'] and round(v['err_m'], 1)}/{v['rank']}/{v['cpu_s']:.1f}/" + ",".join(f"{d:.0f}" for d in v["cand_dist_m"])) for k, v in row.items()}), flush=True)
summary = {}
for name in configs:
    e = [r[name]["err_m"] for r in rows]
    summary[name] = {"frames": len(rows), "within_10m": sum(x is not None and x < 10 for x in e),
                     "wrong_20m": sum(x is not None and x > 20 for x in e),
                     "candidate_within_15m": sum(any(d < 15 for d in r[name]["cand_dist_m"]) for r in rows),
                     "cpu_s_per_frame": float(np.mean([r[name]["cpu_s"] for r in rows]))}
print(json.dumps(summary, indent=1))
out.write_text(json.dumps({"command": "python " + " ".join(sys.argv), "configs": configs, "summary": summary, "rows": rows}, indent=1))
