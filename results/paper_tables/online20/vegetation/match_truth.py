"""Per match on a tuning flight: reprojection error with the TRUE pose of the match lifted on the DEM, on the
site's (degraded) DSM and on the true DSM; vegetation matches apart (diagnosis, H3)."""
import copy, sys, numpy as np, cv2, rasterio
from aeromap_fg.flight import load_flight
from aeromap_fg.site import load_site
from aeromap_fg.lie import interpolate_poses
from aeromap_fg.frontend import solvers
from aeromap_fg.frontend.lifting import SurfaceLift, BuildingMask
from aeromap_fg.frontend.localizer import Localizer
from aeromap_fg.frontend.priors import noisy_prior, prior_covariance
import json
flight = load_flight(sys.argv[1]); every = int(sys.argv[2]); over = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
site = load_site(flight.site_path)
truth_site = copy.copy(site)
with rasterio.open(site.path / "truth/dsm.tif") as s:
    truth_site.dsm = s.read(1)
lifts = {"dem": None, "dsm": SurfaceLift(site), "truth_dsm": SurfaceLift(truth_site)}
captured = []
orig = solvers.DemPnP.solve
def spy(self, matches, scene):
    out = orig(self, matches, scene); captured.append((matches, out)); return out
solvers.DemPnP.solve = spy
loc = Localizer(site, flight.camera, {"matcher": "sift", "building_lift": "dsm", **over})
veg = loc.vegetation_mask
frames = flight.frames[::every]
refs, _ = interpolate_poses(flight.gt.timestamps, flight.gt.poses, np.array([f.t for f in frames]))
rng = np.random.default_rng(0)
rows = []
vegerr, othererr = [], []
frames = frames[:int(sys.argv[4])] if len(sys.argv) > 4 else frames
for fr, T in zip(frames, refs):
    captured.clear()
    prior = noisy_prior(T, rng, 20.0, 5.0)
    m = loc.localize(flight.read_image(fr), fr.t, fr.gimbal_rpy_deg, prior, prior_cov=prior_covariance(prior, 20.0, 5.0))
    Twc = T @ flight.camera.T_body_camera(fr.gimbal_rpy_deg)
    Tcw = np.linalg.inv(Twc)
    rvec, _ = cv2.Rodrigues(Tcw[:3, :3])
    best = None
    for matches, out in captured:
        uv = matches.map_uv
        inveg = veg(uv) if veg is not None else np.zeros(len(uv), bool)
        errs = {}
        for name, lift in lifts.items():
            P = site.lift_pixels(uv[:, 0], uv[:, 1]).reshape(-1, 3) if lift is None else lift(uv)
            proj, _ = cv2.projectPoints(P.reshape(-1, 1, 3), rvec, Tcw[:3, 3], flight.camera.K, np.asarray(flight.camera.dist) if flight.camera.dist is not None else None)
            errs[name] = np.linalg.norm(proj.reshape(-1, 2) - matches.pixels_uav, axis=1)
        thr = matches.threshold_uav_px
        vegerr.extend(errs['truth_dsm'][inveg].tolist()); othererr.extend(errs['truth_dsm'][~inveg].tolist())
        good = {k: (v < thr) for k, v in errs.items()}
        rec = (len(uv), int(inveg.sum()), {k: (int(g[inveg].sum()), int(g[~inveg].sum())) for k, g in good.items()}, round(thr, 1))
        if best is None or rec[2]["truth_dsm"][0] + rec[2]["truth_dsm"][1] > best[2]["truth_dsm"][0] + best[2]["truth_dsm"][1]:
            best = rec
    rows.append((fr.t, m.status, m.extras.get("n_inliers"), best))
    print(f"t={fr.t:6.1f} {m.status:28s} inl={m.extras.get('n_inliers')} best reg: n={best[0] if best else None} veg={best[1] if best else None} "
          f"true-pose inliers (veg, other) {best[2] if best else None} thr={best[3] if best else None}", flush=True)

ok = sum(r[1] == "ok" for r in rows)
good_other = sum(r[3][2]["truth_dsm"][1] for r in rows if r[3]); good_veg = sum(r[3][2]["truth_dsm"][0] for r in rows if r[3])
n_veg = sum(r[3][1] for r in rows if r[3]); n_all = sum(r[3][0] for r in rows if r[3])
print(f"SUMMARY {over}: frames {len(rows)} ok {ok}; best registration per frame: matches {n_all}, on vegetation {n_veg}, "
      f"within tolerance at the true pose: vegetation {good_veg}, other {good_other}")

v, o = np.array(vegerr), np.array(othererr)
print("ERRORS px (truth DSM lift, true pose, every registration): vegetation n=%d p10/50/90 %s; other n=%d p10/50/90 %s; vegetation within 3x tol %.3f" % (
    len(v), np.percentile(v, [10, 50, 90]).round(1), len(o), np.percentile(o, [10, 50, 90]).round(1), np.mean(v < 12)))
