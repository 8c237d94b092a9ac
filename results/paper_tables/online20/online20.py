"""All 20 terra3d flights in the online loop, building matches lifted on the simulated (degraded) DSM.
Equivalent to paper_tables --online --every 3 --latency 1.0 --matcher sift with frontend building_lift: dsm."""
import json, sys, time
from pathlib import Path
from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online
from aeromap_fg.benchmarks.paper_tables import render_online_markdown
work = Path(sys.argv[1]); out = Path(sys.argv[2]); out.mkdir(parents=True, exist_ok=True)
t0 = time.perf_counter()
config = OnlinePaperConfig(frontend_overrides={"matcher": "sift", "building_lift": "dsm"}, every=3, latency_s=1.0)
summary = run_paper_tables_online(config, work, workers=2, progress=False)
sec = time.perf_counter() - t0
(out / "paper_tables_online.json").write_text(json.dumps(summary, indent=2, default=float))
(out / "paper_tables_online.md").write_text(render_online_markdown(summary, sec))
print("done", sec)
