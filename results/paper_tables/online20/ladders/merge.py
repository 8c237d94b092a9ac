"""Issue 13: the 20-flight online tables merged from several runs of the same loop configuration, evaluated
together as the tables evaluate one run (``pipeline.paper.evaluate_online_runs``).

    python results/paper_tables/online20/ladders/merge.py OUT WORK SUMMARY.json COMMIT [WORK SUMMARY.json COMMIT ...] \
        [--diagnosed f17,f18]

The first run names the flights; each later run replaces the flights it holds (its summary's ``flights``).  The
rows therefore mix commits: the page lists each run separately (its commit, the flights taken from it, its wall
minutes) instead of one run time, and ``sources`` in the JSON says which run each flight's rows come from.  The
loop records (``loop``) come from each flight's run, the configuration from the last run's summary.
``--diagnosed``: flights whose diagnosis shaped the change measured (not held out for it), marked DIAGNOSED.
"""
import json, re, sys
from pathlib import Path

from aeromap_fg.benchmarks.paper_tables import render_online_markdown
from aeromap_fg.io.rundir import copy_run_dir
from aeromap_fg.pipeline.paper import evaluate_online_runs

args = sys.argv[1:]
diagnosed = []
if "--diagnosed" in args:
    i = args.index("--diagnosed")
    diagnosed = [n if n.startswith("t3d_") else f"t3d_{n}" for n in args[i + 1].split(",")]
    args = args[:i] + args[i + 2:]
out, rest = Path(args[0]), args[1:]
assert rest and len(rest) % 3 == 0, "OUT, then WORK SUMMARY.json COMMIT per run"
runs_in = [{"work": Path(w), "summary": json.loads(Path(s).read_text()), "commit": c}
           for w, s, c in zip(rest[0::3], rest[1::3], rest[2::3])]
flights = runs_in[0]["summary"]["flights"]
sources = {f: max(i for i, r in enumerate(runs_in) if f in r["summary"]["flights"]) for f in flights}
runs = out / "work" / "runs_online"
for flight, i in sources.items():
    for method in sorted((runs_in[i]["work"] / "runs_online" / flight).iterdir()):
        copy_run_dir(method, runs / flight / method.name)
trajectory, per_flight, lost_total = evaluate_online_runs(runs, out / "work" / "trajectory_online")
last = runs_in[-1]["summary"]
km = sum(float(s["path_length_m"]) for f in trajectory["flights"].values() for s in list(f.values())[:1]) / 1000.0
summary = {"config": last["config"], "flights": flights, "total_km": km, "world": last.get("world"),
           "trajectory": trajectory["methods"], "per_flight": per_flight, "lost_s_total": lost_total,
           "loop": {f: runs_in[i]["summary"]["loop"][f] for f, i in sources.items()},
           "sources": {f: runs_in[i]["commit"] for f, i in sources.items()}, "diagnosed": diagnosed, "command": "python " + " ".join(sys.argv),
           "runs": [{"commit": r["commit"], "flights": sorted(f for f, j in sources.items() if j == i),
                     "command": r["summary"]["command"], "seconds": r["summary"]["seconds"], "cpu_s": r["summary"]["cpu_s"]}
                    for i, r in enumerate(runs_in)]}
(out / "paper_tables_online.json").write_text(json.dumps(summary, indent=2, default=float))
page = render_online_markdown(summary, 0.0)
runs_text = "; ".join(f"commit {r['commit']}: {', '.join(f.removeprefix('t3d_') for f in r['flights']) or 'none'} "
                      f"(that run: {r['seconds'] / 60:.1f} min wall for its {len(runs_in[i]['summary']['flights'])} flights)"
                      for i, r in enumerate(summary["runs"]))
page = re.sub(r"It took [0-9.]+ min \(jobs finished by earlier invocations come from the cache\)\.",
              f"The rows mix {len(runs_in)} runs of one loop configuration, at different commits: {runs_text}.", page)
page = page.replace(
    "the measurement arrives 1 s after capture, as a delayed update.",
    "the measurement arrives 1 s after capture, as a delayed update; a fix of the wide search arrives later (1 s per "
    "`localize` call: 2 s or more after capture) in the runs whose commit has the per-call latency (from 6f32aea on), "
    "1 s after capture in older ones.")
for f in diagnosed:
    page = page.replace(f"| {f} |", f"| {f} (DIAGNOSED) |")
if diagnosed:
    page = page.replace("## Continuous trajectories", "DIAGNOSED: " + ", ".join(diagnosed) + ": their diagnosis shaped "
                        "the change measured here, so they are not held out for it; the held-out evidence is the other "
                        "flights. The pooled rows include them.\n\n## Continuous trajectories", 1)
(out / "paper_tables_online.md").write_text(page)
print("merged", [(r["commit"], len(r["flights"])) for r in summary["runs"]])
