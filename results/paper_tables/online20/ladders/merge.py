"""Issue 13: the 20-flight online tables merged from two runs of the same configuration: the flights re-run with the
ladders (NEW_WORK) and the others' run directories from the last 20-flight run (OLD_WORK, ../wide/, ade832e),
evaluated together as the tables evaluate one run (``pipeline.paper.evaluate_online_runs``).

    python results/paper_tables/online20/ladders/merge.py NEW_WORK NEW_SUMMARY.json OLD_WORK OLD_SUMMARY.json OUT

The loop records (``loop``) and the configuration come from the two summaries; ``sources`` says which run
each flight's rows come from.
"""
import json, sys
from pathlib import Path

from aeromap_fg.benchmarks.paper_tables import render_online_markdown
from aeromap_fg.io.rundir import copy_run_dir
from aeromap_fg.pipeline.paper import evaluate_online_runs

new_work, new_sum, old_work, old_sum, out = (Path(a) for a in sys.argv[1:6])
new, old = json.loads(new_sum.read_text()), json.loads(old_sum.read_text())
runs = out / "work" / "runs_online"
sources = {}
for flight in old["flights"]:
    src = new_work if flight in new["flights"] else old_work
    sources[flight] = "new" if src is new_work else "old"
    for method in sorted((src / "runs_online" / flight).iterdir()):
        copy_run_dir(method, runs / flight / method.name)
trajectory, per_flight, lost_total = evaluate_online_runs(runs, out / "work" / "trajectory_online")
loop = {f: (new if sources[f] == "new" else old)["loop"][f] for f in old["flights"]}
km = sum(float(s["path_length_m"]) for f in trajectory["flights"].values() for s in list(f.values())[:1]) / 1000.0
summary = {"config": new["config"], "flights": old["flights"], "total_km": km, "world": new.get("world"),
           "trajectory": trajectory["methods"], "per_flight": per_flight, "lost_s_total": lost_total, "loop": loop,
           "sources": sources, "command": "python " + " ".join(sys.argv),
           "new_run": {"command": new["command"], "seconds": new["seconds"], "cpu_s": new["cpu_s"]},
           "old_run": {"command": old["command"], "seconds": old["seconds"], "cpu_s": old["cpu_s"]}}
(out / "paper_tables_online.json").write_text(json.dumps(summary, indent=2, default=float))
(out / "paper_tables_online.md").write_text(render_online_markdown(summary, new["seconds"] + old["seconds"]))
print("merged", {k: sum(v == k for v in sources.values()) for k in ("new", "old")})
