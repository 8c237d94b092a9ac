"""Pooled EKF causal within 50 m / mean over within-50 m poses / lost s, from run dirs (quick check of the tables)."""
import sys, json, numpy as np
from pathlib import Path
sys.path.insert(0, "/tmp/h3/wt8")
from aeromap_fg.io.trajectory import read_tum
from aeromap_fg.lie import interpolate_poses
from aeromap_fg.pipeline.paper import lost_seconds
old = Path("/tmp/h3w/online20_wide/runs_online"); cache = Path("/tmp/h3/hold/work/cache")
new = {json.loads(p.read_text())["flight"]: p.parent for p in cache.glob("*/run/run.json") if "EKF" in json.loads(p.read_text()).get("estimator", "")}
use_new = sys.argv[1] == "new"
errs, lost, over30 = [], 0.0, []
for fdir in sorted(old.iterdir()):
    f = fdir.name; run = new[f] if (use_new and f in new) else fdir / "ours-ekf"
    info = json.loads((run / "run.json").read_text()); gt = read_tum(run / info["gt"]); c = read_tum(run / "causal.tum")
    ref, inside = interpolate_poses(gt.timestamps, gt.poses, c.timestamps)
    e = np.linalg.norm(c.positions - ref[:, :3, 3], axis=1)[inside]; errs.append(e)
    l = lost_seconds(c, gt); lost += l
    if l > 30: over30.append((f, round(l, 1)))
e = np.concatenate(errs)
print(sys.argv[1], f"within 50 m {100 * np.mean(e < 50):.2f} %, mean(within) {e[e < 50].mean():.2f} m, mean(all) {e.mean():.2f} m, lost {lost:.0f} s, >30 s {over30}")
