"""Tuning runs of the online loop on the H3 tuning world (never the held-out terra3d flights)."""
import json, sys, time
from pathlib import Path
from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online
from aeromap_fg.benchmarks.paper_tables import render_online_markdown
world, work, extra = sys.argv[1], Path(sys.argv[2]), json.loads(sys.argv[3])
t0, c0 = time.perf_counter(), time.process_time()
config = OnlinePaperConfig(frontend_overrides={"matcher": "sift", "building_lift": "dsm", **extra}, every=3, latency_s=1.0,
                           world=world)
summary = run_paper_tables_online(config, work, workers=1, progress=False)
sec = time.perf_counter() - t0
summary["command"] = " ".join(sys.argv)
(work / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
(work / "summary.md").write_text(render_online_markdown(summary, sec))
print("done", sec, "cpu main", time.process_time() - c0)
