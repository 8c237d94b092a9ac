"""Scale-yaw adapter benchmark (``python -m aeromap_fg.benchmarks.adapter``, ``aeromap-fg bench adapter``):
accuracy per adapter on held-out pairs, across yaw and scale bins, and latency.

Pair sets (all deterministic given --seed, never seen in training):
  naip-xyear    NAIP, the held-out eastern 30 % of the area, map and UAV view from two
                different years (all 12 ordered year pairs)
  naip-15v20    the same region, 2015 map against 2020 views (the matcher issue's case)
  naip-same     the same region, map and view from the same year (geometry only)
  procedural    a held-out procedural world, two different appearances
Latency: median ms per ``estimate`` call (one pair, single thread) after warm-up.

    python -m aeromap_fg.benchmarks.adapter --n 240 --out results/adapter/adapter_bench.json

An adapter is named as for ``make_adapter``, optionally with options:
``learned:yaw_head=regression``, ``fourier-mellin:spectrum=gradient;peaks=5`` (the syntax of
the registration bench, ``aeromap_fg.benchmarks.registration.modes``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# the latency column is one thread's: the learned adapter's torch / ONNX runtime read this when first imported
os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from aeromap_fg.benchmarks.registration.datasets import NAIP_DATA  # noqa: E402
from aeromap_fg.benchmarks.registration.modes import split_adapter_options  # noqa: E402
from aeromap_fg.frontend.adapters import AdapterPrior, make_adapter  # noqa: E402
from aeromap_fg.io.files import write_json  # noqa: E402
from aeromap_fg.training.data import build_sources, fixed_pairs  # noqa: E402
from aeromap_fg.training.metrics import scale_yaw_errors, yaw_error_deg  # noqa: E402
from aeromap_fg.training.pairs import PairSpec, sample_pair  # noqa: E402

YAW_BINS = [(0, 90), (90, 180), (180, 270), (270, 360)]
SCALE_BINS = [(0.5, 0.71), (0.71, 1.0), (1.0, 1.41), (1.41, 2.0)]


def make_sets(naip: Path, n: int, px: int, seed: int) -> dict[str, list]:
    """The four held-out pair sets of the module docstring, ``n`` pairs each."""
    src = build_sources([naip], val_east_frac=0.3, procedural_worlds=1, seed=0, dihedral=False)
    spec = PairSpec(px=px, photometric=False)
    val = src.val_real[0]
    sets = {"naip-xyear": fixed_pairs([val], spec, n, seed)}
    rng = np.random.default_rng(seed + 1)
    i15, i20 = val.labels.index("2015"), val.labels.index("2020")
    sets["naip-15v20"] = [sample_pair(rng, val, spec, (i15, i20)) for _ in range(n)]
    rng = np.random.default_rng(seed + 2)
    sets["naip-same"] = [sample_pair(rng, val, spec, (k % 4, k % 4)) for k in range(n)]
    sets["procedural"] = fixed_pairs(src.val_procedural, spec, n, seed + 3)
    return sets


def run_adapter(adapter, pairs: list) -> dict:
    """Scale / yaw errors over all pairs, per true-yaw and true-scale bin, and by confidence half."""
    preds, ms = [], []
    for p in pairs:
        r = adapter.estimate(p.uav, p.tile, AdapterPrior(tile_size_m=p.tile_size_m))
        preds.append((r.scale, r.yaw_rad, r.confidence))
        ms.append(r.extras["ms"])
    pr = np.array(preds)
    s = np.array([p.scale for p in pairs])
    y = np.array([p.yaw_rad for p in pairs])
    out = {"all": scale_yaw_errors(pr[:, 0], pr[:, 1], s, y), "ms_median": float(np.median(ms))}
    ydeg = np.rad2deg(y)
    out["yaw_bins"] = {f"{a}-{b}": scale_yaw_errors(pr[m, 0], pr[m, 1], s[m], y[m]) for a, b in YAW_BINS if (m := (ydeg >= a) & (ydeg < b)).any()}
    out["scale_bins"] = {f"{a}-{b}": scale_yaw_errors(pr[m, 0], pr[m, 1], s[m], y[m]) for a, b in SCALE_BINS if (m := (s >= a) & (s < b)).any()}
    ey = yaw_error_deg(pr[:, 1], y)
    conf = pr[:, 2]
    hi = conf >= np.median(conf)
    out["confidence"] = {"yaw_within_10_high_half_pct": float(100 * np.mean(ey[hi] <= 10)), "yaw_within_10_low_half_pct": float(100 * np.mean(ey[~hi] <= 10))}
    return out


def latency(adapter, pair, reps: int) -> float:
    """Median ms of ``estimate`` on one pair after five warm-up calls."""
    prior = AdapterPrior(tile_size_m=pair.tile_size_m)
    for _ in range(5):
        adapter.estimate(pair.uav, pair.tile, prior)
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        adapter.estimate(pair.uav, pair.tile, prior)
        t.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(t))


def main(argv: list[str] | None = None) -> int:
    """Run the bench, print its tables, write the JSON report."""
    ap = argparse.ArgumentParser(prog="python -m aeromap_fg.benchmarks.adapter", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--naip", default=NAIP_DATA, help="folder of the four NAIP GeoTIFFs (default %(default)s)")
    ap.add_argument("--adapters", nargs="+", default=["learned:yaw_head=bins", "learned:yaw_head=regression", "fourier-mellin", "none"])
    ap.add_argument("--n", type=int, default=240, help="pairs per set")
    ap.add_argument("--px", type=int, default=256, help="rendered pair size (adapters resize internally)")
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--latency-reps", type=int, default=200)
    ap.add_argument("--out", default="results/adapter/adapter_bench.json")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    sets = make_sets(Path(args.naip), args.n, args.px, args.seed)
    results = {"n_per_set": args.n, "px": args.px, "seed": args.seed, "adapters": {}}
    for name in args.adapters:
        base, cfg = split_adapter_options(name)
        adapter = make_adapter(base, **cfg)
        res = {k: run_adapter(adapter, v) for k, v in sets.items()}
        res["latency_ms"] = latency(adapter, sets["naip-xyear"][0], args.latency_reps)
        results["adapters"][name] = res
    print(f"\nScale-yaw adapters, {args.n} pairs per set, scale 0.5-2 log-uniform, yaw uniform 0-360 deg (chance: median yaw error 90 deg, 5.6 % within 10 deg)")
    print("| adapter | set | median abs log-scale | median yaw err (deg) | yaw <= 10 deg (%) | scale <= 10 % (%) | both (%) |")
    print("|---|---|---|---|---|---|---|")
    for name, res in results["adapters"].items():
        for k in sets:
            m = res[k]["all"]
            print(f"| {name} | {k} | {m['median_abs_log_scale']:.3f} | {m['median_yaw_deg']:.1f} | {m['yaw_within_10deg_pct']:.1f} | {m['scale_within_10pct_pct']:.1f} | {m['both_within_pct']:.1f} |")
    print("\nYaw within 10 deg (%) on naip-xyear by true yaw bin / true scale bin")
    print("| adapter | " + " | ".join(f"yaw {a}-{b}" for a, b in YAW_BINS) + " | " + " | ".join(f"scale {a}-{b}" for a, b in SCALE_BINS) + " |")
    print("|---|" + "---|" * (len(YAW_BINS) + len(SCALE_BINS)))
    for name, res in results["adapters"].items():
        r = res["naip-xyear"]
        cells = [f"{r['yaw_bins'].get(f'{a}-{b}', {}).get('yaw_within_10deg_pct', float('nan')):.1f}" for a, b in YAW_BINS]
        cells += [f"{r['scale_bins'].get(f'{a}-{b}', {}).get('yaw_within_10deg_pct', float('nan')):.1f}" for a, b in SCALE_BINS]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("\n| adapter | latency ms/pair (1 thread, median) | naip-xyear yaw<=10 % for high / low confidence half |")
    print("|---|---|---|")
    for name, res in results["adapters"].items():
        c = res["naip-xyear"]["confidence"]
        print(f"| {name} | {res['latency_ms']:.2f} | {c['yaw_within_10_high_half_pct']:.1f} / {c['yaw_within_10_low_half_pct']:.1f} |")
    print(f"\nwrote {write_json(args.out, results)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
