"""Summary rows of dsm_bench.py outputs: within 5/20/50 m, statuses, CPU."""
import json, sys, collections
import numpy as np
for path in sys.argv[1:]:
    d = json.load(open(path)); rows = d["rows"]
    for fl in sorted({r["flight"] for r in rows}) + ["all"]:
        rs = [r for r in rows if fl == "all" or r["flight"] == fl]
        if fl == "all" and len({r["flight"] for r in rows}) == 1:
            continue
        e = np.array([r["err_m"] if r["err_m"] is not None else np.inf for r in rs])
        st = collections.Counter(r["status"] for r in rs)
        kept = np.median([r["n_kept"] for r in rs if r["n_kept"] is not None])
        print(f"| {d['condition']} | {fl} | {len(rs)} | {100*np.mean(e<5):.1f} % | {100*np.mean(e<20):.1f} % | {100*np.mean(e<50):.1f} % | "
              f"{', '.join(f'{k} {v}' for k, v in st.most_common())} | {kept:.0f} | {np.mean([r['cpu_s'] for r in rs]):.2f} |")
    print(f"  ({path}: cpu {d['cpu_s']:.0f} s, wall {d['wall_s']:.0f} s, load {d['load']})")
