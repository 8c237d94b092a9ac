"""``aeromap-fg sweep``: flight x estimator x seed x configuration fusion jobs, local or on Dask."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("sweep", help="fan out fusion jobs (flight x estimator x seed x config); cached, resumable, Dask-ready")
    p.add_argument("--spec", required=True, help="sweep YAML (see configs/sweeps/example.yaml)")
    p.add_argument("--out", required=True, help="output directory (cache/, runs/, evaluation/)")
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: local processes)")
    p.add_argument("--workers", type=int, help="local worker processes (default: CPU count)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.pipeline.sweeps import load_sweep_spec, run_sweep_spec

    summary = run_sweep_spec(load_sweep_spec(args.spec), args.out, scheduler=args.scheduler, workers=args.workers)
    print(f"{summary['jobs']} jobs ({summary['cached']} from the cache); table: {args.out}/evaluation/table.md")
    return 0
