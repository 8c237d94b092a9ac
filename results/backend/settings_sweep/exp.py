"""Settings experiment on the back-end bench's inputs: one estimator with config overrides
(argv: estimator, tag, overrides JSON, optional raw ISAM2Params JSON); prints and appends
one JSON row: CPU s, CPU s inside the solver update, GTSAM's re-eliminated / relinearised
variable counts (load-independent), gate decisions changed against the run tagged ``ref``,
and the position differences to the reference outputs in $BASE (a --save-dir of the bench).

    BASE=/tmp/h1/base python results/backend/settings_sweep/exp.py isam2 ref
    BASE=/tmp/h1/base python results/backend/settings_sweep/exp.py isam2 w30 '{"isam2": {"causal_window_s": 30}}'
"""
import json, sys, time
from pathlib import Path
import numpy as np
import os
REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO))
from aeromap_fg.benchmarks.backend import read_inputs
from aeromap_fg.backend import fuse, make_estimator
from aeromap_fg.types import Estimate
name, tag = sys.argv[1], sys.argv[2]
over = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
cfg = {"fixed_lag": {"lag_s": 5.0}}
from aeromap_fg.config import merge
cfg = merge(cfg, over)
gt, odo, meas = read_inputs(REPO / 'runs/backend_bench/inputs_134min_30hz_out0.05_seed0.npz')
raw = json.loads(sys.argv[4]) if len(sys.argv) > 4 else {}
if raw:
    from aeromap_fg.backend.estimators import isam2 as _i, fixed_lag as _f
    import gtsam
    _orig_params = _i.Isam2Smoother._params
    _keep = []
    def _p(self, *args, **kwargs):
        p = _orig_params(self, *args, **kwargs)
        for k, v in raw.items():
            if k == "enableRelinearization": p.enableRelinearization = v
            elif k == "cacheLinearizedFactors": p.cacheLinearizedFactors = v
            elif k == "evaluateNonlinearError": p.evaluateNonlinearError = v
            elif k == "enableDetailedResults": p.enableDetailedResults = v
            elif k == "factorization": p.setFactorization(v)
            elif k == "thmap":
                m = gtsam.ISAM2ThresholdMap(); m.insert(("x", np.r_[[v[0]] * 3, [v[1]] * 3])); p.setRelinearizeThreshold(m)
                _keep.append(m)
            elif k == "wildfire": p.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(v))
        return p
    _i.Isam2Smoother._params = _p
    over.setdefault("_raw", raw)
est = make_estimator(name, cfg)
est.timer = time.process_time
orig = est._solver_update
acc = [0.0, 0]
work = [0, 0]
per = []
def timed(*a):
    c = time.process_time(); r = orig(*a); acc[0] += time.process_time() - c; acc[1] += 1
    sm = getattr(est, "_causal", None) or getattr(est, "_smoother", None)
    if sm is not None and hasattr(sm, "getISAM2Result"):
        res_ = sm.getISAM2Result(); work[0] += res_.getVariablesReeliminated(); work[1] += res_.getVariablesRelinearized(); per.append(res_.getVariablesReeliminated())
    return r
est._solver_update = timed
c0 = time.process_time()
res = fuse(meas, odo, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
cpu = time.process_time() - c0
out = np.array([e.outcome or "" for e in est.events])
OUT = Path(os.environ.get('OUT', '/tmp/h1/prof'))
ref_dir = OUT / 'events'; ref_dir.mkdir(exist_ok=True)
ref_ev = ref_dir / f"{name}.npy"
if tag == "ref":
    np.save(ref_ev, out)
same = None
if ref_ev.exists():
    r = np.load(ref_ev); same = int((r != out).sum()) if len(r) == len(out) else -1
base = np.load(Path(os.environ.get('BASE', '/tmp/h1/base')) / f'{name}.npz')
d = {k: np.linalg.norm(base[k][:, :3, 3] - getattr(res, k).positions, axis=1) for k in ("causal", "smoothed")}
upd, _ = est.update_times()
k = len(upd) // 10
row = {"estimator": name, "tag": tag, "overrides": over, "raw": raw, "cpu_s": cpu, "solver_cpu_s": acc[0], "solver_calls": acc[1], "reeliminated": work[0], "reelim_tenths": [float(np.mean(per[:len(per)//10])), float(np.mean(per[-(len(per)//10):]))] if per else None, "relinearized": work[1],
       "decisions_changed": same, "acc": res.stats["accepted"], "rej": res.stats["rejected"], "late": res.stats["dropped_late"],
       "causal_mean_m": float(d["causal"].mean()), "causal_max_m": float(d["causal"].max()),
       "smoothed_mean_m": float(d["smoothed"].mean()), "smoothed_max_m": float(d["smoothed"].max()),
       "ratio": float(upd[-k:].mean() / upd[:k].mean()), "load": __import__('os').getloadavg()[0]}
print(json.dumps(row))
with open(OUT / 'exp.jsonl', 'a') as fh: fh.write(json.dumps(row) + "\n")
