"""Tuning (world /tmp/h3/tune_world2, rural seed 8 world of ../../wide/tuning/tune2.yaml): how far off in heading
and height the wide retrieval and localize still work, from the true pose.

    PYTHONPATH=. python sensitivity.py /tmp/h3/tune_world2/flights/tune_r3 12 retr   # rank of the truth (< 15 m) among 9 candidates
    PYTHONPATH=. python sensitivity.py /tmp/h3/tune_world2/flights/tune_r3 18 loc    # localize error at height x s

retr: the region (600 m radius) centred 300 m from the truth, heading offset d in {0, 8, 15, 25} deg, height
scale s in {0.8, 1, 1.25, 1.6}; loc: true position, heading 10 deg off, height above the DEM x s."""
import sys, time, json
import numpy as np
from pathlib import Path
from scipy.spatial.transform import Rotation as Rot
from aeromap_fg.flight import load_flight
from aeromap_fg.site import load_site
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.baselines.retrieval import WideRetrieval
fpath = Path(sys.argv[1]); step = int(sys.argv[2]); mode = sys.argv[3]
fl = load_flight(fpath); site = load_site(fl.site_path)
loc = Localizer(site, fl.camera, frontend_config("default", {"matcher": "sift", "building_lift": "dsm"}))
retr = WideRetrieval(site, fl.camera)
gt = np.loadtxt(fpath / "gt.tum")
rng = np.random.default_rng(0)
def T_of(row):
    T = np.eye(4); T[:3, :3] = Rot.from_quat(row[4:8]).as_matrix(); T[:3, 3] = row[1:4]; return T
def yawed(T, d):
    out = T.copy(); out[:3, :3] = Rot.from_euler("z", d, degrees=True).as_matrix() @ T[:3, :3]; return out
res = []
for fr in fl.frames[::step]:
    i = np.searchsorted(gt[:, 0], fr.t - 1e-6); G = T_of(gt[i]); img = fl.read_image(fr)
    gagl = G[2, 3] - loc.ground_height(*G[:2, 3])
    a = rng.uniform(0, 2 * np.pi); c = G[:2, 3] + 300 * np.array([np.cos(a), np.sin(a)])
    row = {"t": fr.t, "agl": gagl}
    if mode == "retr":
        for d in (0, 8, 15, 25):
            for s in (0.8, 1.0, 1.25, 1.6):
                t0 = time.process_time()
                cs = retr.candidates(img, yawed(G, d) @ fl.camera.T_body_camera(fr.gimbal_rpy_deg), gagl * s, c, 600, 9)
                dt = time.process_time() - t0
                rk = next((k for k, q in enumerate(cs) if np.hypot(q.e - G[0, 3], q.n - G[1, 3]) < 15), None)
                row[f"{d}/{s}"] = rk; row[f"ms{d}/{s}"] = round(1000 * dt)
    else:
        P = np.diag([np.radians(15) ** 2] * 3 + [10.0 ** 2, 10.0 ** 2, 100.0 ** 2])
        for s in (0.7, 0.85, 1.0, 1.2, 1.45, 1.75, 2.1):
            T = yawed(G, 10); T[2, 3] = loc.ground_height(*G[:2, 3]) + gagl * s
            m = loc.localize(img, fr.t, fr.gimbal_rpy_deg, T, prior_cov=P)
            row[str(s)] = round(float(np.linalg.norm(m.T_world_body[:3, 3] - G[:3, 3])), 1) if m.status == "ok" else m.status[:8]
    print(json.dumps(row), flush=True); res.append(row)
