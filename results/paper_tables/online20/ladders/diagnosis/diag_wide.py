"""Why the wide search fails on a lost stretch: per frame, retrieval candidates vs truth, and localize from
priors that differ from the loop's candidate in one thing at a time (position, height, tilt).  The loop's prior
is read back from causal.tum / causal_cov.csv at the frame's capture time.

    PYTHONPATH=. python diag_wide.py RUNS_ONLINE/t3d_f18/ours-ekf FLIGHT_DIR 105 156 > f18_tail_diag.txt

Per frame: off = the prior's horizontal error, r = the wide radius, the prior's and the true height above the DEM;
then the distances (m) of the retrieval's 3 candidates to the truth with the prior's height and rotation (prior),
the true height (true_h), the true height and a level attitude (lvl_true_h), the true height and rotation
(true_rot_h); then localize's status/error from the true horizontal position with the prior's height (xy), the
true position (xyz), the true position and a level attitude (lvl_xyz), the true pose (truth), each with the
loop's candidate covariance."""
import csv, json, sys, time
import numpy as np
from pathlib import Path
from scipy.spatial.transform import Rotation as Rot
from aeromap_fg.flight import load_flight
from aeromap_fg.site import load_site
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.stages.localize import frontend_config
from aeromap_fg.baselines.retrieval import WideRetrieval
from aeromap_fg.pipeline.online import WideSearchConfig, flight_wide_fn
from aeromap_fg.backend.base import Estimator
from aeromap_fg.types import Estimate

run, fpath, t0, t1 = Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
fl = load_flight(fpath); site = load_site(fl.site_path)
loc = Localizer(site, fl.camera, frontend_config("default", {"matcher": "sift", "building_lift": "dsm"}))
cfg = WideSearchConfig(enabled=True)
ca = np.loadtxt(run / "causal.tum"); gt = np.loadtxt(fpath / "gt.tum")
cov = np.loadtxt(run / "causal_cov.csv", delimiter=",", skiprows=1)
retr = WideRetrieval(site, fl.camera)
def T_of(row):
    T = np.eye(4); T[:3, :3] = Rot.from_quat(row[4:8]).as_matrix(); T[:3, 3] = row[1:4]; return T
def level(T):
    yaw = Rot.from_matrix(T[:3, :3]).as_euler("ZYX")[0]; out = T.copy(); out[:3, :3] = Rot.from_euler("ZYX", [yaw, 0, 0]).as_matrix(); return out
for fr in fl.frames:
    if not (t0 <= fr.t <= t1) or round(fr.t) % 3: continue
    j = np.searchsorted(ca[:, 0], fr.t - 1e-6); i = np.searchsorted(gt[:, 0], fr.t - 1e-6); k = np.argmin(abs(cov[:, 0] - fr.t))
    T, P, G = T_of(ca[j]), cov[k, 1:].reshape(6, 6), T_of(gt[i])
    img = fl.read_image(fr)
    T_wc = T @ fl.camera.T_body_camera(fr.gimbal_rpy_deg)
    e0, n0, u0 = T[:3, 3]; agl = u0 - loc.ground_height(e0, n0); gagl = G[2, 3] - loc.ground_height(*G[:2, 3])
    radius = min(cfg.sigma_k * Estimator.horizontal_sigma(T, P), cfg.max_radius_m)
    dist_true = np.hypot(*(G[:2, 3] - T[:2, 3]))
    out = [f"t={fr.t:5.0f} off={dist_true:5.0f} r={radius:5.0f} agl prior/true {agl:4.0f}/{gagl:4.0f}"]
    for name, Tq, a in (("prior", T, agl), ("true_h", T, gagl), ("lvl_true_h", level(T), gagl), ("true_rot_h", None, gagl)):
        Tw = T_wc if Tq is not None else None
        if Tq is None:
            Tq = T.copy(); Tq[:3, :3] = G[:3, :3]
        Tw = Tq @ fl.camera.T_body_camera(fr.gimbal_rpy_deg)
        cs = retr.candidates(img, Tw, a, (e0, n0), radius, 3)
        d = [np.hypot(c.e - G[0, 3], c.n - G[1, 3]) for c in cs]
        out.append(f"{name}: " + ",".join(f"{x:.0f}" for x in d))
    # localize from the truth position with a candidate-like covariance
    wide = flight_wide_fn(fl, loc, cfg)
    cands = wide(fr, Estimate(fr.t, T, P))
    Pc = cands[0][1] if cands else None
    res = []
    for name, mk in (("xy", lambda: (lambda Q: (Q.__setitem__((slice(0, 2), 3), G[:2, 3]), Q)[1])(T.copy())),
                     ("xyz", lambda: (lambda Q: (Q.__setitem__((slice(0, 3), 3), G[:3, 3]), Q)[1])(T.copy())),
                     ("lvl_xyz", lambda: (lambda Q: (Q.__setitem__((slice(0, 3), 3), G[:3, 3]), Q)[1])(level(T))),
                     ("truth", lambda: G.copy())):
        if Pc is None: break
        m = loc.localize(img, fr.t, fr.gimbal_rpy_deg, mk(), prior_cov=Pc)
        e = np.linalg.norm(m.T_world_body[:3, 3] - G[:3, 3]) if m.status == "ok" else float("nan")
        res.append(f"{name}:{m.status[:12]}/{e:.1f}")
    print(" | ".join(out), " || ", " ".join(res), flush=True)
