"""Markdown rows from the held-out JSONs: python table.py heldout  (dirs heldout/before, heldout/after, files s{seed}_{condition}.json)."""
import json
import sys
from pathlib import Path

root = Path(sys.argv[1])
print("| condition | seed | frames | before: within 5 / 10 / 50 m | after: within 5 / 10 / 50 m | before: statuses not ok | after: statuses not ok | CPU ms/frame before -> after | load 1m (end) before / after |")
print("|---|---|---|---|---|---|---|---|---|")
for cond in ("heading", "nohead", "s50"):
    for seed in (1, 2, 3):
        cells = {}
        for which in ("before", "after"):
            f = root / which / f"s{seed}_{cond}.json"
            if f.is_file():
                r = json.loads(f.read_text())
                o = r["results"]["ours"]
                s = o["success_rate_at_m"]
                bad = {k: v for k, v in o["statuses"].items() if k != "ok"}
                cells[which] = (f"{100 * s['5']:.1f} / {100 * s['10']:.1f} / {100 * s['50']:.1f} %", ", ".join(f"{k} {v}" for k, v in bad.items()) or "-",
                                f"{o['cpu_ms_per_frame']:,.0f}", f"{r['load_average'][0]:.1f}", o["frames"])
            else:
                cells[which] = ("not run", "", "", "", "")
        b, a = cells["before"], cells["after"]
        print(f"| {cond} | {seed} | {b[4] or a[4]} | {b[0]} | {a[0]} | {b[1]} | {a[1]} | {b[2]} -> {a[2]} | {b[3]} / {a[3]} |")
