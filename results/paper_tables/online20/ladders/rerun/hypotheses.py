"""Issue 13, the ladders' bounds on the DIAGNOSED flights' loops: per frame searched wide, how many (height, heading)
hypotheses the loop's prior makes without the bounds (the ladders of 9ecb839: a ratio bound and a cap that never
act) and with them (the defaults), and the wide search's CPU (``wide_cpu_ms``).  The prior is read back from
causal.tum / causal_cov.csv at the frame's capture time.

    python hypotheses.py RUN_DIR(ours-ekf) FLIGHT_DIR
"""
import csv, sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation as Rot

from aeromap_fg.flight import load_flight
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.pipeline.online import WideSearchConfig
from aeromap_fg.site import load_site
from aeromap_fg.stages.localize import frontend_config

run, fpath = Path(sys.argv[1]), Path(sys.argv[2])
fl = load_flight(fpath)
loc = Localizer(load_site(fl.site_path), fl.camera, frontend_config("default", {"matcher": "sift", "building_lift": "dsm"}))
ca = np.loadtxt(run / "causal.tum")
cov = np.loadtxt(run / "causal_cov.csv", delimiter=",", skiprows=1)
unbounded = WideSearchConfig(enabled=True, max_agl_ratio=1e9, max_hypotheses=10 ** 9)
bounded = WideSearchConfig(enabled=True)
n_u, n_b, cpu = [], [], []
for r in csv.DictReader(open(run / "measurements.csv")):
    if not float(r.get("wide_cpu_ms") or 0) > 0:
        continue
    t = float(r["t_capture"])
    row = ca[min(np.searchsorted(ca[:, 0], t - 1e-6), len(ca) - 1)]
    T = np.eye(4); T[:3, :3] = Rot.from_quat(row[4:8]).as_matrix(); T[:3, 3] = row[1:4]
    P = cov[np.argmin(abs(cov[:, 0] - t)), 1:].reshape(6, 6)
    R = T[:3, :3]
    s_up, s_yaw = np.sqrt(max((R @ P[3:, 3:] @ R.T)[2, 2], 0)), np.sqrt(max((R @ P[:3, :3] @ R.T)[2, 2], 0))
    agl = T[2, 3] - loc.ground_height(*T[:2, 3])
    a = (agl, s_up, s_yaw, loc.config.min_agl_m)
    n_u.append(len(unbounded.hypotheses(*a))); n_b.append(len(bounded.hypotheses(*a))); cpu.append(float(r["wide_cpu_ms"]) / 1000)
    print(f"t={t:5.0f} agl={agl:5.0f} sigma_up={s_up:5.0f} sigma_yaw={np.degrees(s_yaw):4.1f} deg  hypotheses "
          f"unbounded {n_u[-1]:4d} bounded {n_b[-1]:4d}  wide CPU {cpu[-1]:5.1f} s  {r['status']}/{r.get('search')}")
print(f"{len(cpu)} frames searched wide: hypotheses unbounded mean {np.mean(n_u):.0f} (max {max(n_u)}), bounded mean "
      f"{np.mean(n_b):.0f} (max {max(n_b)}); wide CPU {sum(cpu):.0f} s, {np.mean(cpu):.1f} s per frame")
