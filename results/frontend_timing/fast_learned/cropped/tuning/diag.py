"""Per-hypothesis diagnosis of chosen frames: screen score, full registration with/without crop."""
import sys, math, json, numpy as np
from aeromap_fg.benchmarks._frames import load_frames
from aeromap_fg.benchmarks.single_frame import shared_matcher
from aeromap_fg.config import load_yaml, resolve_preset
from aeromap_fg.frontend.localizer import Localizer, heading_of
from aeromap_fg.frontend.priors import prior_covariance
from aeromap_fg.lie import inv_T
flight_dir, ts = sys.argv[1], [float(t) for t in sys.argv[2].split(",")]
sets = dict(a.split("=") for a in sys.argv[3:])
cfg = load_yaml(resolve_preset("fast", "frontend")); cfg["no_heading"] = True; cfg["osm_mask"] = True
for k, v in sets.items(): cfg[k] = type(cfg.get(k, 0.0))(v) if k in cfg else float(v)
groups = load_frames([flight_dir], 2, None, 20.0, 5.0, 0)
flight, site, items = groups[0]
matcher = shared_matcher(cfg["matcher"], 1, cfg)
loc = Localizer(site, flight.camera, cfg, matcher=matcher)
orig_search = loc._search
for frame, T, prior in items:
    if frame.t not in ts: continue
    rec = {}
    def search(image, e0, n0, width_m, yaw, layout, offsets, enough, headed=True):
        fr = loc._matching_frame(image, width_m, layout.half_extent_m, layout.gsd_m)
        c, s = math.cos(yaw), math.sin(yaw)
        centres = [(e0 + dx * c + dy * s, n0 - dx * s + dy * c) for dx, dy in layout.offsets_m]
        d = [math.hypot(ce - T[0, 3], cn - T[1, 3]) for ce, cn in centres]
        Tc = T @ np.asarray(flight.camera.T_body_camera(frame.gimbal_rpy_deg))
        print(f"t={frame.t} uav_gsd={width_m/flight.camera.width:.3f} match_gsd={fr.geometry.gsd_m:.3f} px={fr.geometry.px} side={fr.geometry.side_m:.0f} "
              f"n_uav={len(matcher.uav_features(fr.image))} true_head={math.degrees(heading_of(T[:3,:3])):.0f} yaw={math.degrees(yaw):.0f} nearest_tile={int(np.argmin(d))} d={min(d):.0f}m")
        rows = []
        for i in range(len(centres)):
            tile = loc._tile(fr, *centres[i], yaw)
            for off in (0.0, *offsets):
                sc, placed = loc._screen_score(fr, tile, off)
                rows.append((sc, i, off, placed, tile))
        rows.sort(key=lambda r: -r[0])
        for rank, (sc, i, off, placed, tile) in enumerate(rows):
            true = (i == int(np.argmin(d)))
            if rank < 4 or (true and sc > 0):
                a = loc._register(fr, tile, off)
                b = loc._register(fr, tile, off, placed) if placed is not None else None
                def desc(x):
                    if x is None: return "-"
                    err = None
                    if x.result is not None:
                        Tb = x.result.T_world_camera @ inv_T(np.asarray(flight.camera.T_body_camera(frame.gimbal_rpy_deg)))
                        err = np.linalg.norm(Tb[:3, 3] - T[:3, 3])
                    return f"{x.status} raw={x.extras.n_raw} inl={x.n_inliers} err={err if err is None else round(err,1)} ms={x.extras.ms_matching:.0f}"
                print(f"  rank {rank} score {sc} tile {i} (d={d[i]:.0f}) turn {off:.0f} n_tile={len(tile.features())} | full: {desc(a)} | crop: {desc(b)}")
        return orig_search(image, e0, n0, width_m, yaw, layout, offsets, enough, headed)
    loc._search = search
    kw = {"prior_cov": prior_covariance(prior, 20.0, 5.0)}
    m = loc.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, prior, **kw)
    print("  ->", m.status, m.extras.get("n_raw"), m.extras.get("n_inliers"))
