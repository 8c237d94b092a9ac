import json, glob, sys
tag = sys.argv[1]
good, bad = [], []
for f in sorted(glob.glob(f"/tmp/h2/s5/tune/{tag}_lowalt_*.diag.json")):
    dg = json.load(open(f)); pf = json.load(open(f.replace(".diag", "")))["results"]["ours"]["per_frame"]
    for r, regs in zip(pf, dg):
        for x in regs:
            if x["scale"] is None: continue
            e = r["error_m"]
            win = x["inliers"] == max(y["inliers"] for y in regs) and x["inliers"] > 0
            (good if (win and e is not None and e <= 5) else bad).append((round(x["scale"], 2), x["score"], x["inliers"], None if e is None else round(e, 1), f.split("_")[-1][:-10], r["t"]))
print("winning, within 5 m:", sorted(s for s, *_ in good))
print("others:", sorted(bad))
