"""Reproduce the paper's tables (single-frame and continuous-trajectory rows) on the simulated terra3d world.

    python eval/paper_tables.py                 # full: 8 sites, 20 flights, ~55 km
    python eval/paper_tables.py --quick         # 2 flights of 600 m: CI-scale
    python eval/paper_tables.py --scheduler tcp://HOST:8786   # jobs on a Dask cluster

Writes ``results/paper_tables.{md,json}``, ``results/single_frame.{md,csv,json}``,
``results/trajectory/table.{md,csv,json}`` and the drift figure
``results/trajectory/rpe_vs_length.{png,pdf}``.  Jobs are cached under ``results/cache``:
a re-run skips finished work and an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 flights of the preset, 600 m each")
    parser.add_argument("--sim", default="terra3d", help="simulation preset (default terra3d)")
    parser.add_argument("--flights", type=int, default=None, help="use only the first N flights")
    parser.add_argument("--every", type=int, default=1, help="map-update frames for the trajectory rows: every N-th")
    parser.add_argument("--single-frame-every", type=int, default=5, help="frames for the single-frame rows: every N-th")
    parser.add_argument("--matcher", help="front-end matcher override (auto, sift, aliked-lightglue, ...)")
    parser.add_argument("--adapter", help="scale-yaw adapter override")
    parser.add_argument("--lags", default="1,5,20", help="fixed-lag windows in seconds")
    parser.add_argument("--no-vo", action="store_true", help="skip the ORB-VO row")
    parser.add_argument("--scheduler", help="Dask scheduler address (default: local processes)")
    parser.add_argument("--workers", type=int, default=None, help="local worker processes")
    parser.add_argument("--out", default="results", help="output directory (default results/)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s: %(message)s")

    from aeromap_fg.errors import AeromapError
    from aeromap_fg.pipeline.paper import PaperConfig, run_paper_tables, subset_sim_config

    sim = subset_sim_config(args.sim, n_flights=args.flights or 2) if args.quick else args.sim
    overrides = {k: v for k, v in (("matcher", args.matcher), ("adapter", args.adapter)) if v}
    config = PaperConfig(sim=sim, every=args.every, single_frame_every=args.single_frame_every,
                         frontend_overrides=overrides, lags_s=tuple(float(x) for x in args.lags.split(",") if x),
                         vo=not args.no_vo, max_flights=None if args.quick else args.flights)
    start = time.perf_counter()
    try:
        summary = run_paper_tables(config, args.out, scheduler=args.scheduler, workers=args.workers)
    except AeromapError as exc:
        print(f"paper_tables: error: {exc}", file=sys.stderr)
        return 1
    seconds = time.perf_counter() - start
    out = Path(args.out)
    text = render_markdown(summary, seconds)
    (out / "paper_tables.md").write_text(text)
    summary["seconds"] = seconds
    (out / "paper_tables.json").write_text(json.dumps(summary, indent=2, default=float))
    print(text)
    return 0


def render_markdown(summary: dict, seconds: float) -> str:
    """Both tables in one Markdown page."""
    def cell(v, nd=2):
        return "–" if v is None else f"{v:.{nd}f}"

    command = " ".join(["python eval/paper_tables.py", *sys.argv[1:]])
    lines = [f"# Paper tables on the simulated world ({len(summary['flights'])} flights, {summary['total_km']:.1f} km)", "",
             f"Run: `{command}`. This invocation took {seconds / 60:.1f} min; jobs finished by earlier invocations came "
             "from the cache (`cache/` under the output directory), so a first run takes longer.", "",
             "Every single-frame row is on the same frames with the same seeded priors. The causal rows depend on the "
             "front end's measured latency (arrival = capture + its wall time), so they vary a little with the machine's load.",
             "", "## Single-frame localization", "",
             "| method | frames | success < 50 m (%) | mean 3D (m) | p95 3D (m) |", "|---|---:|---:|---:|---:|"]
    for label, s in summary["single_frame"].items():
        lines.append(f"| {label} | {s['frames']} | {cell(s['success_pct'])} | {cell(s['mean_m'])} | {cell(s['p95_m'])} |")
    lines += ["", "## Continuous trajectories (same measurements and odometry per flight)", "",
              "| method | success < 50 m (%) | mean 3D (m) | p95 3D (m) | RPE@100 m | RPE@500 m | RPE@1000 m |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for name, m in summary["trajectory"].items():
        ape = m.get("ape_successful") or {}
        rpe = m.get("rpe") or {}
        def rpe_at(k):
            v = rpe.get(k)
            return cell(v.get("mean") if isinstance(v, dict) else None)
        lines.append(f"| {name} | {cell(100 * m['success_rate'])} | {cell(ape.get('mean'))} | {cell(ape.get('p95'))} | "
                     f"{rpe_at('100')} | {rpe_at('500')} | {rpe_at('1000')} |")
    lines += ["", "Drift figure: `trajectory/rpe_vs_length.png`. Per-flight tables: `trajectory/per_flight.md`."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
