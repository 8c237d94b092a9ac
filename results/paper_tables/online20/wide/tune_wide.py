"""Issue 13, lost mode: the online loop with the wide search on a tuning world (never the held-out flights).

    python results/paper_tables/online20/wide/tune_wide.py WORLD WORK '{wide_search fields}'

The 20-flight run's configuration (sift, building_lift dsm, every 3rd frame, 1 s latency, ref-odom density,
backend paper), one worker; WORLD is a simulated world directory (its simulation.json).
"""
import json, sys, time
from pathlib import Path

from aeromap_fg.benchmarks.paper_tables import render_online_markdown
from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online

world, work, wide = sys.argv[1], Path(sys.argv[2]), json.loads(sys.argv[3])
t0, c0 = time.perf_counter(), time.process_time()
config = OnlinePaperConfig(frontend_overrides={"matcher": "sift", "building_lift": "dsm"}, every=3, latency_s=1.0,
                           world=world, wide_search=wide)
summary = run_paper_tables_online(config, work, workers=1, progress=False)
sec = time.perf_counter() - t0
summary["command"] = "python " + " ".join(sys.argv)
(work / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
(work / "summary.md").write_text(render_online_markdown(summary, sec))
print("done", round(sec), "s wall; main process CPU", round(time.process_time() - c0), "s")
