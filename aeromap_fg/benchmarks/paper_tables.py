"""Reproduce the paper's tables (single-frame and continuous-trajectory rows) on the simulated terra3d world.

    python -m aeromap_fg.benchmarks.paper_tables                 # full: 8 sites, 20 flights, ~55 km
    python -m aeromap_fg.benchmarks.paper_tables --quick         # 2 flights of 600 m: CI-scale
    python -m aeromap_fg.benchmarks.paper_tables --scheduler tcp://HOST:8786   # jobs on a Dask cluster

Writes ``results/paper_tables/paper_tables.{md,json}``, ``results/paper_tables/single_frame.{md,csv,json}``,
``results/paper_tables/trajectory/table.{md,csv,json}`` and the drift figure
``results/paper_tables/trajectory/rpe_vs_length.{png,pdf}``.  Jobs are cached under ``results/cache``:
a re-run skips finished work and an interrupted run resumes.

The trajectory rows in the online loop of ``aeromap-fg run`` (prediction-centred tiles, the
estimator's covariance handed to the front end, delayed updates)::

    python -m aeromap_fg.benchmarks.paper_tables --online --every 3 --latency 1.0            # all 20 flights
    python -m aeromap_fg.benchmarks.paper_tables --online --flights 3 --work runs/paper_online  # the first 3

write ``results/paper_tables/paper_tables_online.{md,json}`` (pooled rows, per-flight rows with the seconds
above 50 m, and the offline rows of ``results/paper_tables/paper_tables.json`` for comparison).
``--wide-search`` turns the loop's lost mode on (``WideSearchConfig`` defaults).  With
``--online``, ``--flights N`` simulates only the sites of the first N flights; ``--work`` holds
the job cache and the run directories (default: the output directory).  The world is
simulated one site per cached job (``simulate_by_site``), so ``--workers 2`` simulates two
sites at once and a later run with more flights reuses the sites already done.  Measured
cost per flight and the 20-flight estimate: ``docs/online_frontend.md``.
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
    parser.add_argument("--out", default="results/paper_tables", help="output directory (default results/paper_tables/)")
    parser.add_argument("--online", action="store_true", help="the trajectory rows in the online loop (aeromap-fg run)")
    parser.add_argument("--latency", default="1.0",
                        help="online: seconds from capture to arrival, or 'measured' (the front end's wall time)")
    parser.add_argument("--wide-search", action="store_true",
                        help="online: the loop's lost mode (a failed frame of a lost estimator searched up to 1 km wide; "
                             "docs/online_frontend.md)")
    parser.add_argument("--work", help="online: world, cache and runs directory (default: --out)")
    parser.add_argument("--world", help="online: use this already simulated world directory as it is (no simulation)")
    parser.add_argument("--building-lift", choices=("drop", "dsm"), default="drop",
                        help="front end: matches on buildings dropped (the paper) or lifted on the site's dsm.tif")
    parser.add_argument("--vegetation-lift", choices=("drop", "dsm"), default="drop",
                        help="front end: matches on the vegetation layer (tree crowns) dropped (the paper) or lifted on "
                             "the site's dsm.tif")
    parser.add_argument("--odometry-noise-model", choices=("density", "per_step"), default="density",
                        help="ref-odom's constant terms per sqrt(s) (default) or per step (the figures published before "
                             "December 2026)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s: %(message)s")
    if args.online:
        return main_online(args)

    from aeromap_fg.errors import AeromapError
    from aeromap_fg.pipeline.paper import PaperConfig, run_paper_tables, subset_sim_config

    sim = subset_sim_config(args.sim, n_flights=args.flights or 2) if args.quick else args.sim
    overrides = {k: v for k, v in (("matcher", args.matcher), ("adapter", args.adapter)) if v}
    overrides.update(_lift(args))
    config = PaperConfig(sim=sim, every=args.every, single_frame_every=args.single_frame_every,
                         frontend_overrides=overrides, lags_s=tuple(float(x) for x in args.lags.split(",") if x),
                         vo=not args.no_vo, max_flights=None if args.quick else args.flights,
                         odometry_noise_model=args.odometry_noise_model)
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


def _lift(args) -> dict:
    """The front-end overrides of ``--building-lift`` / ``--vegetation-lift`` (none for the defaults: the job
    keys hold the resolved configs anyway)."""
    return {k: v for k, v in (("building_lift", args.building_lift), ("vegetation_lift", args.vegetation_lift)) if v != "drop"}


def main_online(args) -> int:
    """``--online``: the loop's rows, per-flight lost time, and the offline rows beside them."""
    from aeromap_fg.errors import AeromapError
    from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online, subset_sim_config

    try:
        latency = None if args.latency == "measured" else float(args.latency)
    except ValueError:
        print(f"paper_tables: error: --latency must be seconds or 'measured', not {args.latency!r}", file=sys.stderr)
        return 1
    sim = subset_sim_config(args.sim, n_flights=args.flights, max_length_m=None) if args.flights else args.sim
    overrides = {"matcher": args.matcher or "sift", **({"adapter": args.adapter} if args.adapter else {}), **_lift(args)}
    lags = tuple(float(x) for x in args.lags.split(",") if x) if args.lags != "1,5,20" else (5.0,)
    config = OnlinePaperConfig(sim=sim, every=args.every, latency_s=latency, frontend_overrides=overrides, lags_s=lags,
                               world=args.world, max_flights=args.flights if args.world else None,
                               odometry_noise_model=args.odometry_noise_model,
                               wide_search={} if args.wide_search else None)
    out = Path(args.out)
    start = time.perf_counter()
    try:
        summary = run_paper_tables_online(config, args.work or out, scheduler=args.scheduler, workers=args.workers)
    except AeromapError as exc:
        print(f"paper_tables: error: {exc}", file=sys.stderr)
        return 1
    seconds = time.perf_counter() - start
    offline = out / "paper_tables.json"
    summary["offline"] = json.loads(offline.read_text()) if offline.is_file() else None
    summary["seconds"] = seconds
    summary["command"] = " ".join(["python -m aeromap_fg.benchmarks.paper_tables", *sys.argv[1:]])
    text = render_online_markdown(summary, seconds)
    out.mkdir(parents=True, exist_ok=True)
    (out / "paper_tables_online.md").write_text(text)
    (out / "paper_tables_online.json").write_text(json.dumps(summary, indent=2, default=float))
    print(text)
    return 0


def _cell(v, nd: int = 2) -> str:
    """A table number, or a dash where there is none."""
    return "–" if v is None else f"{v:.{nd}f}"


def _trajectory_cells(m: dict, rpe_lengths: tuple[str, ...] = ()) -> list[str]:
    """A method's trajectory row cells: success < 50 m (%), mean and p95 3D over successes, RPE mean at each length."""
    ape = m.get("ape_successful") or {}
    rpe = m.get("rpe") or {}
    cells = [_cell(100 * m["success_rate"]), _cell(ape.get("mean")), _cell(ape.get("p95"))]
    for k in rpe_lengths:
        v = rpe.get(k)
        cells.append(_cell(v.get("mean") if isinstance(v, dict) else None))
    return cells


def render_online_markdown(summary: dict, seconds: float) -> str:
    """The online page: pooled rows, the issue's targets, per-flight rows, the offline rows."""

    cfg = summary["config"]
    latency = "the front end's measured wall time" if cfg["latency_s"] is None else f"{cfg['latency_s']:g} s"
    lines = [f"# Paper tables in the online loop ({len(summary['flights'])} flights, {summary['total_km']:.1f} km)", "",
             f"Run: `{summary['command']}`. It took {seconds / 60:.1f} min (jobs finished by earlier invocations "
             f"come from the cache). World: `{(summary.get('world') or {}).get('name')}`, simulation key "
             f"`{str((summary.get('world') or {}).get('key'))[:12]}`.", "",
             f"The loop of `aeromap-fg run` with `{cfg['loop_estimator']}`: each map-update frame (every "
             f"{cfg['every']}-th 1 Hz frame, i.e. {1.0 / cfg['every']:.2f} Hz) is localized on a tile centred on the "
             "estimator's own prediction, with its covariance handed to the front end; the measurement arrives "
             f"{latency} after capture, as a delayed update. Matcher: `{cfg['frontend_overrides'].get('matcher')}`; "
             f"back end `{cfg['backend']}` (re-acquisition on). The smoothers' rows replay the loop's measurements "
             "(same arrival times) offline.", "",
             "## Continuous trajectories", "",
             "| method | success < 50 m (%) | mean 3D (m) | p95 3D (m) | RPE@100 m | RPE@500 m | seconds > 50 m | flights > 30 s |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    per_flight = summary["per_flight"]
    for name, m in summary["trajectory"].items():
        n_bad = sum(1 for f in per_flight.values() if name in f and f[name]["lost_s"] > 30.0)
        row = [name, *_trajectory_cells(m, ("100", "500")), _cell(summary["lost_s_total"].get(name), 0), str(n_bad)]
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "## Per flight: success < 50 m (%) / mean (m) / seconds > 50 m", ""]
    methods = list(summary["trajectory"])
    lines += ["| flight | duration (s) | " + " | ".join(methods) + " |", "|---|---:|" + "---:|" * len(methods)]
    for flight, rows in sorted(per_flight.items()):
        dur = next(iter(rows.values()))["duration_s"]
        cells = [f"{_cell(rows[m]['success_pct'], 1)} / {_cell(rows[m]['mean_m'], 1)} / {_cell(rows[m]['lost_s'], 0)}"
                 if m in rows else "–" for m in methods]
        lines.append(f"| {flight} | {dur:.0f} | " + " | ".join(cells) + " |")
    same = summary.get("smoothed_equal_to_causal") or {}
    if same:
        lines += ["", "Not listed (their smoothed output equals the causal one: no fix accepted), and so missing from "
                  "the pooled smoothed rows: " + "; ".join(f"{f}: {', '.join(m)}" for f, m in sorted(same.items())) + "."]
    loop = summary.get("loop") or {}
    if loop:
        lines += ["", "## The loop per flight", "",
                  "| flight | frames | localized (ok) | failures by reason | accepted | refused | re-anchorings | wall (s) |",
                  "|---|---:|---:|---|---:|---:|---:|---:|"]
        for f, v in sorted(loop.items()):
            st = dict(v.get("statuses") or {})
            ok = st.pop("ok", 0)
            why = ", ".join(f"{k} {n}" for k, n in sorted(st.items(), key=lambda x: -x[1]))
            lines.append(f"| {f} | {v.get('frames')} | {ok} | {why} | {v.get('accepted')} | {v.get('rejected')} | "
                         f"{v.get('reanchors')} | {_cell(v.get('wall_s'), 0)} |")
    off = summary.get("offline")
    if off:
        lines += ["", f"## Offline rows (`results/paper_tables/paper_tables.json`: {len(off['flights'])} flights, "
                  f"{off['total_km']:.1f} km, its own command on `results/paper_tables/paper_tables.md`)", "",
                  "| method | success < 50 m (%) | mean 3D (m) | p95 3D (m) |", "|---|---:|---:|---:|"]
        for name, m in off["trajectory"].items():
            lines.append("| " + " | ".join([name, *_trajectory_cells(m)]) + " |")
    return "\n".join(lines) + "\n"


def render_markdown(summary: dict, seconds: float) -> str:
    """Both tables in one Markdown page."""

    command = " ".join(["python -m aeromap_fg.benchmarks.paper_tables", *sys.argv[1:]])
    lines = [f"# Paper tables on the simulated world ({len(summary['flights'])} flights, {summary['total_km']:.1f} km)", "",
             f"Run: `{command}`. This invocation took {seconds / 60:.1f} min; jobs finished by earlier invocations came "
             "from the cache (`cache/` under the output directory), so a first run takes longer.", "",
             "Every single-frame row is on the same frames with the same seeded priors. The causal rows depend on the "
             "front end's measured latency (arrival = capture + its wall time), so they vary a little with the machine's load.",
             "", "## Single-frame localization", "",
             "| method | frames | success < 50 m (%) | mean 3D (m) | p95 3D (m) |", "|---|---:|---:|---:|---:|"]
    for label, s in summary["single_frame"].items():
        lines.append(f"| {label} | {s['frames']} | {_cell(s['success_pct'])} | {_cell(s['mean_m'])} | {_cell(s['p95_m'])} |")
    lines += ["", "## Continuous trajectories (same measurements and odometry per flight)", "",
              "| method | success < 50 m (%) | mean 3D (m) | p95 3D (m) | RPE@100 m | RPE@500 m | RPE@1000 m |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for name, m in summary["trajectory"].items():
        lines.append("| " + " | ".join([name, *_trajectory_cells(m, ("100", "500", "1000"))]) + " |")
    lines += ["", "Drift figure: `trajectory/rpe_vs_length.png`. Per-flight tables: `trajectory/per_flight.md`."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
