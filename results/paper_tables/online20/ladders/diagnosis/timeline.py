"""Issue 13 diagnosis: per map-update frame of an online run, the causal error at capture, the front end's status,
the fix's error, the gate (acc/rej), the search (prior/wide), candidate rank and count, matches and vegetation
matches, the search radius; then the seconds above 50 m and the episodes.

    python timeline.py RUNS_ONLINE/<flight> FLIGHT_DIR [ours-ekf] > <flight>_timeline.txt
"""
"""Per-frame timeline of an online run: causal error, frame status, error of the fix, gate decision, search."""
import csv, json, sys
import numpy as np
from pathlib import Path
run = Path(sys.argv[1]); gtp = Path(sys.argv[2]); est = sys.argv[3] if len(sys.argv) > 3 else "ours-ekf"
def tum(p):
    a = np.loadtxt(p, comments="#"); return a
gt = tum(gtp / "gt.tum"); ca = tum(run / est / "causal.tum")
def at(a, t):
    i = np.searchsorted(a[:, 0], t - 1e-6); i = min(i, len(a) - 1); return a[i, 1:4]
err = np.linalg.norm(ca[:, 1:4] - np.array([at(gt, t) for t in ca[:, 0]]), axis=1)
st = json.loads((run / est / "stats.json").read_text())
acc = {round(t, 3) for t in st["updates"]["accepted"]}
rej = {round(t, 3) for t in st["updates"].get("rejected", [])}
print("updates keys", list(st["updates"].keys()), "reacq log", st["reacquire"]["log"][:10])
rows = list(csv.DictReader((run / est / "measurements.csv").open()))
veg = None
for r in rows:
    t = float(r["t_capture"]); g = at(gt, t)
    e_causal = err[np.searchsorted(ca[:, 0], t - 1e-6).clip(0, len(err) - 1)]
    fe = ""
    if r["status"] == "ok":
        fe = f"{np.linalg.norm(np.array([float(r[k]) for k in 'xyz']) - g):7.1f}"
    dec = "acc" if round(t, 3) in acc else ("rej" if round(t, 3) in rej else "")
    print(f"t={t:6.1f} causal={e_causal:7.1f} {r['status']:28s} fix_err={fe:>7s} {dec:3s} search={r.get('search',''):6s} "
          f"rank={r.get('search_rank',''):2s} cand={r.get('wide_candidates',''):2s} raw={r['n_raw']:>4s} mask={r['n_masked']:>4s} inl={r['n_inliers']:>4s} veg={r['n_vegetation']:>4s} rad={float(r['search_radius_m'] or 0):6.1f}")
lost = err > 50; dt = np.diff(ca[:, 0], append=ca[-1, 0])
print("s above 50 m", dt[lost].sum())
# episodes
ep = []; s = None
for t, l in zip(ca[:, 0], lost):
    if l and s is None: s = t
    if not l and s is not None: ep.append((s, t)); s = None
if s is not None: ep.append((s, ca[-1, 0]))
print("episodes >50m", [(round(a, 1), round(b, 1)) for a, b in ep])
