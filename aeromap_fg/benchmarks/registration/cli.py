"""Command line of the registration bench: ``naip``, ``flights``, ``table`` and ``gate`` (package docstring)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from aeromap_fg.io.files import write_json

from .bench import run_flights, run_naip
from .datasets import NAIP_DATA, NAIP_YEARS
from .gate import apply_gate, calibrate_gate
from .modes import parse_mode
from .report import pct, print_table, write_md

COMMAND = "python -m aeromap_fg.benchmarks.registration"

def main(argv: list[str] | None = None) -> int:
    """Run one sub-command; 0 on success, 1 on a bad rectification mode."""
    from . import __doc__ as doc

    p = argparse.ArgumentParser(prog=COMMAND, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="dataset", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--matchers", default="sift,xfeat-lighterglue,aliked-lightglue", type=lambda s: s.split(","))
    common.add_argument("--adapters", default="none,true,fourier-mellin,learned", type=lambda s: s.split(","),
                        help="rectifications: none, true, an adapter name, NAME:KEY=VALUE;... (adapter options), NAME@CONFIDENCE (gated)")
    common.add_argument("--success-m", type=float, default=20.0)
    common.add_argument("--prior-sigma", type=float, default=20.0, help="tile centre error per axis (m)")
    common.add_argument("--seed", type=int, default=0)
    common.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "1")))
    common.add_argument("--out", type=Path, help="JSON report (with every pair's row)")
    common.add_argument("--md", type=Path, help="markdown tables")
    n = sub.add_parser("naip", parents=[common], help="real NAIP map-vs-map pairs across years")
    n.add_argument("--data", default=NAIP_DATA, help="folder of the four NAIP GeoTIFFs (default %(default)s)")
    n.add_argument("--map-year", default="2015", choices=sorted(NAIP_YEARS))
    n.add_argument("--view-year", default="2020", choices=sorted(NAIP_YEARS))
    n.add_argument("--pairs", type=int, default=30)
    n.add_argument("--view-m", type=float, default=1500.0)
    n.add_argument("--view-px", type=int, default=300)
    n.add_argument("--scale-min", type=float, default=0.7)
    n.add_argument("--scale-max", type=float, default=1.4)
    n.add_argument("--attribute", action="store_true", help="swap test on the pairs each adapter loses against none (extra matching)")
    n.add_argument("--tile-margin", type=float, default=1.4,
                   help="matched tile side = margin x estimated footprint + 2 x prior sigma, as the localizer; 0: exactly the footprint (old protocol)")
    f = sub.add_parser("flights", parents=[common], help="simulator flights against their site")
    f.add_argument("--flight", nargs="+", required=True)
    f.add_argument("--site")
    f.add_argument("--every", type=int, default=5)
    f.add_argument("--limit", type=int, default=40, help="frames per flight")
    t = sub.add_parser("table", help="print (and --md write) the tables of an existing JSON report")
    t.add_argument("report", type=Path)
    t.add_argument("--md", type=Path)
    g = sub.add_parser("gate", help="choose an adapter's confidence gate on calibration reports (JSON from naip/flights)")
    g.add_argument("reports", nargs="+", type=Path)
    g.add_argument("--adapter", default="fourier-mellin")
    g.add_argument("--out", type=Path, help="JSON with the chosen threshold and the success-vs-threshold curve")
    g.add_argument("--apply", type=Path, help="held-out JSON report: add ADAPTER@per-matcher (the per-matcher thresholds), composed "
                   "exactly from its none and ADAPTER rows, and rewrite it (and --md)")
    g.add_argument("--md", type=Path, help="with --apply: rewrite this markdown table file")
    args = p.parse_args(argv)
    for mode in getattr(args, "adapters", []):
        try:
            parse_mode(mode)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    if args.dataset == "table":
        report = json.loads(args.report.read_text())
        print_table(report)
        if args.md:
            write_md(args.md, report, report.get("command", ""))
        return 0
    if args.dataset == "gate":
        cal = calibrate_gate([json.loads(Path(r).read_text()) for r in args.reports], args.adapter)
        print(f"{args.adapter}: chosen gate {cal['threshold']:.4f}: mean success {cal['mean_success']:.1%} "
              f"(ungated {cal['ungated_mean_success']:.1%}, none {cal['none_mean_success']:.1%})")
        print("| map year, matcher | none | ungated | gated |\n|---|---:|---:|---:|")
        for name, v in cal["per_group"].items():
            print(f"| {name} | {pct(cal['none_per_group'][name])} | {pct(cal['ungated_per_group'][name])} | {pct(v)} |")
        print("\nper matcher (mean over the calibration reports):\n| matcher | gate | none | ungated | gated |\n|---|---:|---:|---:|---:|")
        for m, v in cal["per_matcher"].items():
            print(f"| {m} | {v['threshold']:.4f} | {pct(v['none_mean_success'])} | {pct(v['ungated_mean_success'])} | {pct(v['mean_success'])} |")
        if args.apply:
            held = json.loads(args.apply.read_text())
            added = apply_gate(held, args.adapter, {m: v["threshold"] for m, v in cal["per_matcher"].items()}, "per-matcher")
            held["gate_calibration"] = {"reports": [str(r) for r in args.reports], "adapter": args.adapter, "threshold": cal["threshold"],
                                        "per_matcher": {m: v["threshold"] for m, v in cal["per_matcher"].items()},
                                        "note": "ADAPTER@per-matcher rows composed from this report's none and ADAPTER rows (exact)"}
            write_json(args.apply, held)
            print(f"added {', '.join(added)} to {args.apply}")
            print_table(held)
            if args.md:
                write_md(args.md, held, held.get("command", ""))
        if args.out:
            print(f"wrote {write_json(args.out, cal, indent=2)}")
        return 0
    report = run_naip(args) if args.dataset == "naip" else run_flights(args)
    report["command"] = f"{COMMAND} " + " ".join(sys.argv[1:] if argv is None else argv)
    print_table(report)
    if args.out:
        print(f"wrote {write_json(args.out, report)}")
    if args.md:
        write_md(args.md, report, report["command"])
    return 0
