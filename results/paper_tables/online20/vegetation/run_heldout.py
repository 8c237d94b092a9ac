"""Issue 13, vegetation matches: the online loop on the held-out rural / river flights (t3d_f08, t3d_f17-f19)
of the cached 20-flight world, vegetation matches dropped (the paper's mask) or lifted on the site's DSM.

    python results/paper_tables/online20/vegetation/run_heldout.py drop|dsm WORK OUT

The configuration of the 20-flight run (docs/online_frontend.md: sift, building_lift dsm, every 3rd frame,
1 s latency, ref-odom density, backend paper) on the world simulated into runs/paper_online20 (its site jobs'
entries; nothing re-simulated), one worker per condition.
"""
import json, sys, time
from pathlib import Path

from aeromap_fg.benchmarks.paper_tables import render_online_markdown
from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online

CACHE = Path("/work/main/runs/paper_online20/cache")
FLIGHTS = {"t3d_f08": "907e5e7759bdb7ef6363", "t3d_f17": "104a0d3057822c107450", "t3d_f18": "104a0d3057822c107450",
           "t3d_f19": "104a0d3057822c107450"}
SITES = {"t3d_mixed_river": "907e5e7759bdb7ef6363", "t3d_sparse_rural": "104a0d3057822c107450"}

mode, work, out = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
world = work / "world"
world.mkdir(parents=True, exist_ok=True)
(world / "simulation.json").write_text(json.dumps({
    "name": "terra3d (held-out rural / river flights of runs/paper_online20)", "seed": 0, "key": "runs/paper_online20",
    "sites": {n: str(CACHE / k / "world/sites" / n) for n, k in SITES.items()},
    "flights": {n: str(CACHE / k / "world/flights" / n) for n, k in FLIGHTS.items()}}, indent=2))
overrides = {"matcher": "sift", "building_lift": "dsm", **({"vegetation_lift": "dsm"} if mode == "dsm" else {})}
config = OnlinePaperConfig(frontend_overrides=overrides, every=3, latency_s=1.0, world=str(world))
t0, c0 = time.perf_counter(), time.process_time()
summary = run_paper_tables_online(config, work, workers=1, progress=False)
sec = time.perf_counter() - t0
summary["command"] = "python " + " ".join(sys.argv)
summary["seconds"] = sec
out.mkdir(parents=True, exist_ok=True)
(out / f"heldout_{mode}.json").write_text(json.dumps(summary, indent=2, default=float))
(out / f"heldout_{mode}.md").write_text(render_online_markdown(summary, sec))
print("done", mode, round(sec), "s wall; main process CPU", round(time.process_time() - c0), "s")
