"""Ref-odom dead reckoning from the truth on the 3 cached dense-core flights: error after 10/30/60 s,
per noise model and rate (gt = the flight's 30 Hz poses).  Usage: odo_drift2.py"""
import resource, numpy as np
from scipy.spatial.transform import Rotation
from aeromap_fg.io.trajectory import read_tum
from aeromap_fg.odometry import ref_odometry
from aeromap_fg.odometry.ref_odom import resample
for model in ("per_step", "density"):
    for rate in (None, 10.0, 1.0):
        out = {dt: [] for dt in (10, 30, 60)}
        for f in ["t3d_f01", "t3d_f02", "t3d_f03"]:
            gt = read_tum(f"runs/paper_online/world/flights/{f}/gt.tum")
            ref = resample(gt, rate) if rate else gt
            steps = ref_odometry(ref, seed=0, noise_model=model)
            t = np.array([s.t_from for s in steps])
            for t0 in np.arange(0, t[-1] - 61, 20.0):
                i0 = int(np.searchsorted(t, t0))
                for dt in (10, 30, 60):
                    T = ref.poses[i0].copy(); j = i0
                    while j < len(steps) and steps[j].t_to <= t[i0] + dt + 1e-9:
                        T = T @ steps[j].T_from_to; j += 1
                    G = ref.poses[j]
                    d = T[:3, 3] - G[:3, 3]
                    rot = np.degrees(np.linalg.norm(Rotation.from_matrix(G[:3, :3].T @ T[:3, :3]).as_rotvec()))
                    out[dt].append((np.hypot(d[0], d[1]), abs(d[2]), rot))
        for dt, v in out.items():
            v = np.array(v)
            print(f"| {model} | {rate or 30:g} Hz | {dt} s | {np.median(v[:,0]):.1f} ({np.percentile(v[:,0],90):.1f}) | "
                  f"{np.median(v[:,1]):.1f} ({np.percentile(v[:,1],90):.1f}) | {np.median(v[:,2]):.1f} ({np.percentile(v[:,2],90):.1f}) | {len(v)} |", flush=True)
r = resource.getrusage(resource.RUSAGE_SELF); print(f"CPU {r.ru_utime + r.ru_stime:.0f} s")
