"""fuse CPU s and run-directory CPU s of one estimator on the 134-min bench inputs, with the
package at argv[1] (old or new code): one JSON line."""
import json, os, sys, tempfile, time
src, name = sys.argv[1], sys.argv[2]
sys.path.insert(0, src)
from aeromap_fg.benchmarks.backend import read_inputs
from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.io.rundir import write_run_files
from aeromap_fg.types import Estimate
gt, odo, meas = read_inputs('/work/main/runs/backend_bench/inputs_134min_30hz_out0.05_seed0.npz')
est = make_estimator(name, {"fixed_lag": {"lag_s": 5.0}})
c = time.process_time()
res = fuse(meas, odo, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
fuse_cpu = time.process_time() - c
with tempfile.TemporaryDirectory() as d:
    c = time.process_time()
    write_run_files(d, label=name, result=res, config=est.config, inputs={}, estimator=est)
    out_cpu = time.process_time() - c
print(json.dumps({"src": src, "name": name, "fuse_cpu": round(fuse_cpu, 3), "outputs_cpu": round(out_cpu, 3),
                  "load": os.getloadavg()[0]}), flush=True)
