"""Table of the idle rounds of 16 Dec 17:23-17:33 UTC: this session's code (new) and 27acc72 (base), alternately."""
import json
import statistics
from pathlib import Path

here = Path(__file__).parent
runs = {"new": [here.parent / "backend_bench_run_l1.json", here.parent / "backend_bench_run_l2.json", here / "new_r1.json",
                here / "new_r2.json", here / "new_r3.json"],
        "base": [here / "base27_r0.json", here / "base27_r1.json", here / "base27_r2.json", here / "base27_r3.json"]}
print("| code | estimator | replay CPU s per run | median | outputs CPU s median |")
print("|---|---|---|---:|---:|")
for code, files in runs.items():
    data = [json.loads(f.read_text()) for f in files]
    for est in ("ekf", "fixed-lag", "isam2"):
        cpu = [next(r for r in d["rows"] if r["estimator"] == est)["cpu_s"] for d in data]
        out = [next(r for r in d["rows"] if r["estimator"] == est)["output_cpu_s"] for d in data]
        print(f"| {code} | {est} | {', '.join(f'{c:.1f}' for c in cpu)} | {statistics.median(cpu):.1f} | {statistics.median(out):.2f} |")
    tot = [d["with_io_s_total"] for d in data]
    print(f"| {code} | all three with I/O (wall s) | {', '.join(f'{t:.1f}' for t in tot)} | {statistics.median(tot):.1f} | |")
