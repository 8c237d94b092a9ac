"""Per-phase rusage (user, sys, minor faults, wall) of one bench worker, in-process: python phases.py ESTIMATOR [MINUTES] (PYTHONPATH = the code to measure)."""
import resource, sys, time, json, tempfile
from pathlib import Path
T0 = time.perf_counter()
def ru():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime, r.ru_stime, r.ru_minflt, time.perf_counter()
rows = []
last = ru()
def mark(name):
    global last
    now = ru()
    rows.append((name, now[0]-last[0], now[1]-last[1], now[2]-last[2], now[3]-last[3]))
    last = now
import numpy as np
import gtsam
from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.io.rundir import write_run_files
from aeromap_fg.types import Estimate
from aeromap_fg.benchmarks.backend import read_inputs
import aeromap_fg.backend.driver as drv
mark("imports")
name = sys.argv[1]
minutes = sys.argv[2] if len(sys.argv) > 2 else "134"
inp = Path(f"/work/main/runs/backend_bench/inputs_{minutes}min_30hz_out0.05_seed0.npz")
gt, steps, meas = read_inputs(inp)
mark("read_inputs")
est = make_estimator(name, {"fixed_lag": {"lag_s": 5.0}})
est.timer = time.process_time
# split fuse
orig_replay = drv._replay
def replay(*a, **k):
    mark("fuse_setup")
    orig_replay(*a, **k)
    mark("replay")
drv._replay = replay
orig_finish = est.finish
def finish():
    orig_finish(); mark("finish")
est.finish = finish
orig_cons = drv.consistency_stats
def cons(*a):
    mark("trajectories")
    r = orig_cons(*a); mark("consistency"); return r
drv.consistency_stats = cons
res = fuse(meas, steps, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
mark("fuse_rest")
import aeromap_fg.io.rundir as rd
for fn in ("tum_text", "write_tum_text", "write_covariances", "_copy_file", "save_resolved", "write_text"):
    if hasattr(rd, fn):
        f = getattr(rd, fn)
        def wrap(*a, _f=f, _n=fn, **k):
            mark("out:pre"); r = _f(*a, **k); mark("out:" + _n); return r
        setattr(rd, fn, wrap)
with tempfile.TemporaryDirectory() as d:
    write_run_files(d, label=name, result=res, config=est.config, inputs={}, estimator=est)
    mark("out:rest")
agg = {}
for n, u, s, f, w in rows:
    a = agg.setdefault(n, [0, 0, 0, 0, 0]); a[0] += u; a[1] += s; a[2] += f; a[3] += w; a[4] += 1
print(f"{name}: phase | user s | sys s | minflt | wall s | n")
for n, (u, s, f, w, c) in agg.items():
    print(f"{n:22s} {u:7.2f} {s:6.2f} {f:8d} {w:7.2f} {c}")
r = resource.getrusage(resource.RUSAGE_SELF)
print(f"total user {r.ru_utime:.2f} sys {r.ru_stime:.2f} minflt {r.ru_minflt} maxrss {r.ru_maxrss/1024:.0f} MB wall {time.perf_counter()-T0:.2f}")
