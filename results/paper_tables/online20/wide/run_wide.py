"""Issue 13, lost mode: all 20 terra3d flights in the online loop with the wide search, on the cached world of
runs/paper_online20 (nothing re-simulated).

    python results/paper_tables/online20/wide/run_wide.py WORK OUT ['{wide_search fields}'] [--flights f01,f03,...]

The configuration of the 20-flight run (docs/online_frontend.md: sift, building_lift dsm, every 3rd frame, 1 s
latency, ref-odom density, backend paper) plus ``OnlinePaperConfig.wide_search`` (default fields when none are
given), 2 workers.  The world directory handed to the tables is made of the cache's 8 site entries
(``--flights``: only the named flights, ``t3d_`` prefix optional).
"""
import json, resource, sys, time
from pathlib import Path

from aeromap_fg.benchmarks.paper_tables import render_online_markdown
from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online

CACHE = Path("/work/main/runs/paper_online20/cache")

args = sys.argv[1:]
only = None
if "--flights" in args:
    i = args.index("--flights")
    only = {n if n.startswith("t3d_") else f"t3d_{n}" for n in args[i + 1].split(",")}
    args = args[:i] + args[i + 2:]
work, out = Path(args[0]), Path(args[1])
wide = json.loads(args[2]) if len(args) > 2 else {}
sites = {p.name: p for p in sorted(CACHE.glob("*/world/sites/*"))}
flights = {p.name: p for p in sorted(CACHE.glob("*/world/flights/*"))}
assert len(sites) == 8 and len(flights) == 20, (len(sites), len(flights))
if only is not None:
    assert only <= set(flights), sorted(only - set(flights))
    flights = {n: p for n, p in flights.items() if n in only}
world = work / "world"
world.mkdir(parents=True, exist_ok=True)
(world / "simulation.json").write_text(json.dumps({
    "name": "terra3d (the cached world of runs/paper_online20)", "seed": 0, "key": "runs/paper_online20",
    "sites": {n: str(p) for n, p in sites.items()}, "flights": {n: str(p) for n, p in sorted(flights.items())}}, indent=2))
config = OnlinePaperConfig(frontend_overrides={"matcher": "sift", "building_lift": "dsm"}, every=3, latency_s=1.0,
                           world=str(world), wide_search=wide)
t0, c0 = time.perf_counter(), time.process_time()
summary = run_paper_tables_online(config, work, workers=2, progress=False)
sec = time.perf_counter() - t0
children = resource.getrusage(resource.RUSAGE_CHILDREN)
summary["command"] = "python " + " ".join(sys.argv)
summary["seconds"] = sec
summary["cpu_s"] = {"main": time.process_time() - c0, "workers": children.ru_utime + children.ru_stime}
out.mkdir(parents=True, exist_ok=True)
(out / "paper_tables_online.json").write_text(json.dumps(summary, indent=2, default=float))
(out / "paper_tables_online.md").write_text(render_online_markdown(summary, sec))
print("done", round(sec), "s wall; CPU", summary["cpu_s"])
