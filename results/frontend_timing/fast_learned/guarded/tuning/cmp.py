import json, sys, glob, os
# cmp.py TAG1 TAG2 ... COND: per-frame error by variant on the tuning split
cond = sys.argv[-1]; tags = sys.argv[1:-1]
worlds = ["lowalt_s0", "lowalt_s1212", "lowalt_s4", "lowalt_s5", "lowalt_s6", "lowalt_s7"]
tot = {t: [0, 0, 0, 0.0, 0] for t in tags}
for w in worlds:
    runs = {}
    for t in tags:
        f = f"/tmp/h2/s5/tune/{t}_{cond}_{w}.json"
        if not os.path.exists(f): continue
        d = json.load(open(f))["results"]["ours"]["per_frame"]
        dg = json.load(open(f.replace(".json", ".diag.json"))) if os.path.exists(f.replace(".json", ".diag.json")) else [None] * len(d)
        runs[t] = (d, dg)
    if not runs: continue
    n = min(len(v[0]) for v in runs.values())
    for i in range(n):
        row = []
        for t in tags:
            if t not in runs: continue
            r, dg = runs[t][0][i], runs[t][1][i]
            e = r["error_m"]
            tot[t][0] += 1; tot[t][1] += (e is not None and e <= 5); tot[t][2] += (e is not None and e > 20); tot[t][3] += r["cpu_ms"]
            reg = "" if not dg else " ".join(f"[{x['turn']:.0f} s{x['scale']:.2f} c{x['score']} i{x['inliers']}]" if x['scale'] else f"[{x['turn']:.0f} full i{x['inliers']}]" for x in dg)
            row.append(f"{t}: {'-' if e is None else f'{e:6.1f}'} {r['status'][:12]:12s} {reg}")
        es = [runs[t][0][i]["error_m"] for t in runs]
        flag = "" if len(set((e is not None and e <= 5) for e in es)) == 1 and not any(e is not None and e > 20 for e in es) else " <<<"
        print(f"{w} t={runs[tags[0]][0][i]['t']:5.1f} | " + " | ".join(row) + flag)
for t in tags:
    a = tot[t]; print(t, f"frames {a[0]} within5 {a[1]} >20m {a[2]} cpu/frame {a[3]/max(a[0],1):.0f}")
