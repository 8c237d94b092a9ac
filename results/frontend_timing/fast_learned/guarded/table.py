"""Table of the final rows: python table.py DIR (DIR/{before,after}/PRESET_sS_COND.json).

Within 5 m, localized more than 20 m off, CPU / wall ms per frame, per preset x condition x seed group."""
import json
import sys
from collections import Counter
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "final")
groups = {"held out 1-3": ("1", "2", "3"), "fresh 10-11": ("10", "11"), "all five": ("1", "2", "3", "10", "11")}
print("| preset | condition | seeds | before: within 5 m, > 20 m off, CPU / wall ms per frame | after: the same | statuses not ok (before -> after) | load 1 min (after, start-end) |")
print("|---|---|---|---|---|---|---|")
for preset in ("fast", "lowalt"):
    for cond in ("heading", "nohead", "s50"):
        for gname, seeds in groups.items():
            cells, stat, loads = [], [], ""
            for side in ("before", "after"):
                n = ok5 = far = 0
                cpu, wall, st, lo = [], [], Counter(), []
                for s in seeds:
                    f = root / side / f"{preset}_s{s}_{cond}.json"
                    if not f.exists():
                        continue
                    r = json.loads(f.read_text())["results"]["ours"]
                    for p in r["per_frame"]:
                        n += 1
                        ok5 += p["error_m"] is not None and p["error_m"] <= 5.0
                        far += p["error_m"] is not None and p["error_m"] > 20.0
                        cpu.append(p["cpu_ms"])
                        wall.append(p.get("ms_total") or 0.0)
                        if p["status"] != "ok":
                            st[p["status"]] += 1
                    ld = f.with_suffix(".load")
                    if ld.exists():
                        lo += [line.split("load average:")[1].split(",")[0].strip() for line in ld.read_text().splitlines() if "load average" in line]
                if n == 0:
                    cells.append("-")
                    stat.append("-")
                    continue
                cells.append(f"{ok5}/{n} = {100 * ok5 / n:.1f} %, {far}, {sum(cpu) / n:,.0f} / {sum(wall) / n:,.0f}")
                stat.append(", ".join(f"{k} {v}" for k, v in st.most_common()) or "none")
                if side == "after":
                    loads = f"{min(lo, key=float)}-{max(lo, key=float)}" if lo else ""
            if cells != ["-", "-"]:
                print(f"| `{preset}` | {cond} | {gname} | {cells[0]} | {cells[1]} | {stat[0]} -> {stat[1]} | {loads} |")
