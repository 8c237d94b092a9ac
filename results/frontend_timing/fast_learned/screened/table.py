"""The held-out table of this folder's README: python table.py [SIDE ...] (reads heldout/SIDE/PRESET_sS_COND.json;
default sides: before, after = --set screen_registrations=2, preset = the shipped fast.yaml of 5db2ba7)."""
import json
import pathlib

HERE = pathlib.Path(__file__).parent / "heldout"
CONDS = ("heading", "nohead", "s50")


def load(side: str, preset: str, seed: int, cond: str):
    f = HERE / side / f"{preset}_s{seed}_{cond}.json"
    return json.loads(f.read_text()) if f.exists() else None


def row(side: str, preset: str, cond: str) -> str:
    ok = n = 0
    cpu = wall = 0.0
    statuses, loads = {}, []
    for seed in (1, 2, 3):
        d = load(side, preset, seed, cond)
        if d is None:
            return "missing"
        r = d["results"]["ours"]
        ok += round(r["success_rate_at_m"]["5"] * r["frames"])
        n += r["frames"]
        cpu += r["cpu_ms_per_frame"] * r["frames"]
        wall += r["ms_per_frame"] * r["frames"]
        loads.append(d["load_average"][0])
        for k, v in r["statuses"].items():
            if k != "ok":
                statuses[k] = statuses.get(k, 0) + v
    st = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) or "-"
    return f"{ok}/{n} = {100 * ok / n:.1f} % | {cpu / n:,.0f} / {wall / n:,.0f} | {st} | {min(loads):.1f}-{max(loads):.1f}"


if __name__ == "__main__":
    import sys

    sides = sys.argv[1:] or ["before", "after", "preset"]
    print("| preset | condition | side | within 5 m | CPU / wall ms per frame | statuses not ok | load 1 min (end) |")
    print("|---|---|---|---:|---:|---|---|")
    for preset in ("fast", "lowalt"):
        for cond in CONDS:
            for side in sides:
                if preset == "lowalt" and side == "preset":
                    continue
                print(f"| {preset} | {cond} | {side} | {row(side, preset, cond)} |")
