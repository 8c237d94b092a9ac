import sys, json, csv, numpy as np
from pathlib import Path
sys.path.insert(0, "/tmp/h3/wt8")
from aeromap_fg.io.trajectory import read_tum
from aeromap_fg.pipeline.paper import lost_seconds
cache = Path("/tmp/h3/hold/work/cache"); old = Path("/tmp/h3w/online20_wide/runs_online")
for d in sorted(cache.glob("*/run/run.json")):
    info = json.loads(d.read_text()); f = info["flight"]; run = d.parent
    if "EKF" not in info.get("estimator", ""): continue
    gt = read_tum(run / info["gt"])
    new_l = lost_seconds(read_tum(run / "causal.tum"), gt); old_l = lost_seconds(read_tum(old / f / "ours-ekf/causal.tum"), gt)
    rows = list(csv.DictReader(open(run / "measurements.csv")))
    sw = sum(int(r["wide_candidates"] or 0) > 0 for r in rows); fw = sum(r["search"] == "wide" for r in rows)
    st = json.loads((run / "stats.json").read_text())
    print(f, "EKF lost s old", round(old_l, 1), "new", round(new_l, 1), "searched wide", sw, "found wide", fw, "reanchors", st["reanchors"],
          "identical causal" if (run / "causal.tum").read_bytes() == (old / f / "ours-ekf/causal.tum").read_bytes() else "")
