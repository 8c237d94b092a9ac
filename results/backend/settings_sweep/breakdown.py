"""Phase breakdown (CPU s) of one estimator on the back-end bench inputs, by wrapping a few functions
(nested: a phase includes the ones it calls).  python results/backend/settings_sweep/breakdown.py isam2"""
import json, sys, time, functools
from pathlib import Path
REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO))
import numpy as np
from aeromap_fg.benchmarks.backend import read_inputs
from aeromap_fg.backend import fuse, make_estimator, driver, base
from aeromap_fg.backend.estimators import graph
from aeromap_fg.types import Estimate
name = sys.argv[1]
over = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
acc = {}
def wrap(owner, attr, label):
    f = getattr(owner, attr)
    @functools.wraps(f)
    def w(*a, **k):
        c = time.process_time()
        try: return f(*a, **k)
        finally:
            e = acc.setdefault(label, [0.0, 0]); e[0] += time.process_time() - c; e[1] += 1
    setattr(owner, attr, w)
c_in = time.process_time()
gt, odo, meas = read_inputs(REPO / 'runs/backend_bench/inputs_134min_30hz_out0.05_seed0.npz')
inputs = time.process_time() - c_in
from aeromap_fg.config import merge
est = make_estimator(name, merge({"fixed_lag": {"lag_s": 5.0}}, over))
cls = type(est)
wrap(base.OdometryBlock, "valid", "block.valid")
wrap(base.Estimator, "add_pose", "add_pose (all)")
wrap(base.Estimator, "_handle", "_handle")
wrap(base.Estimator, "add_odometry_block", "add_odometry_block")
wrap(base.Estimator, "finish", "finish")
wrap(base.Estimator, "trajectory", "trajectory()")
wrap(driver, "consistency_stats", "consistency_stats")
wrap(base.Estimator, "_record_causal", "_record_causal")
if name != "ekf":
    # the phases of the code of their time: before cf31fc2's session, compose.chain per block and
    # the pending chain's restart; since, compose.compose per gate and the causal record at the end
    for owner, attr, label in ((graph, "chain", "compose.chain (graph)"), (graph, "compose", "compose.compose (graph)"),
                               (graph.PendingChain, "restart", "PendingChain.restart"),
                               (graph.GraphSmoother, "_complete_causal", "_complete_causal"),
                               (graph.GraphSmoother, "_bridges", "_bridges")):
        if hasattr(owner, attr):
            wrap(owner, attr, label)
    wrap(cls, "_solver_update", "_solver_update")
    wrap(cls, "_marginal", "_marginal")
    wrap(cls, "_estimate", "_estimate")
    wrap(graph.GraphSmoother, "_predict", "_predict")
    wrap(graph.GraphSmoother, "_extend", "_extend")

    wrap(base.Estimator, "_associate", "_associate")
c0 = time.process_time()
res = fuse(meas, odo, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
tot = time.process_time() - c0
import os
print(f"{name}: fuse CPU {tot:.2f} s, inputs {inputs:.2f} s, load {os.getloadavg()}")
for k, (s, n) in sorted(acc.items(), key=lambda x: -x[1][0]):
    print(f"  {k:28s} {s:7.2f} s  {n:7d} calls  {s/n*1e6:8.1f} us")
