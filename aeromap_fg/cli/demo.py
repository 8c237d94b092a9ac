"""``aeromap-fg demo``: the end-to-end demo on the embedded synthetic site."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="simulate, localize, fuse (ekf, fixed-lag, isam2) and evaluate the embedded synthetic site")
    p.add_argument("--out", default="runs/demo", help="output directory (default runs/demo)")
    p.add_argument("--config", default="demo", help="pipeline preset in configs/pipeline/ or a YAML file")
    p.add_argument("--matcher", help="override the front end's matcher (auto, sift, aliked-lightglue, ...)")
    p.add_argument("--adapter", help="override the scale-yaw adapter (learned, fourier-mellin, none)")
    p.add_argument("--every", type=int, help="localize every N-th map-update frame")
    p.add_argument("--seed", type=int, help="world seed")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.pipeline.demo import load_demo_config, run_demo

    overrides: dict = {}
    front = {k: v for k, v in (("matcher", args.matcher), ("adapter", args.adapter)) if v}
    if front:
        overrides["frontend_overrides"] = front
    if args.every:
        overrides["every"] = args.every
    if args.seed is not None:
        overrides["seed"] = args.seed
    config = load_demo_config(args.config, overrides)
    result = run_demo(args.out, config)
    total = sum(result.seconds.values())
    print(f"demo finished in {total:.0f} s; report: {result.report}")
    return 0
