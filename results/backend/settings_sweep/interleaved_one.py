"""fuse CPU s of one estimator on the bench inputs with the package at argv[1] (old or new code)."""
import sys, time, json
src, name, minutes = sys.argv[1], sys.argv[2], sys.argv[3]
sys.path.insert(0, src)
from aeromap_fg.benchmarks.backend import read_inputs
from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.types import Estimate
gt, odo, meas = read_inputs(f'{sys.argv[4] if len(sys.argv) > 4 else "/work/main"}/runs/backend_bench/inputs_{minutes}min_30hz_out0.05_seed0.npz')
est = make_estimator(name, {"fixed_lag": {"lag_s": 5.0}})
c = time.process_time()
res = fuse(meas, odo, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
print(json.dumps({"src": src, "name": name, "cpu": time.process_time() - c}))
