"""``aeromap-fg train-adapter``: train the learned scale-yaw adapter and export it to ONNX."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train-adapter",
        help="train the learned scale-yaw adapter on synthetic pairs and export ONNX (needs the [train] extra)",
        description="Train the Siamese MobileNetV3-Small scale-yaw regressor from scratch on synthetic "
        "(UAV view, map tile) pairs made from multi-date orthophotos and procedural worlds, keep the best "
        "validation checkpoint, export ONNX (opset 17) and write a YAML card next to it.",
    )
    p.add_argument("--config", default="train", help="preset name in configs/adapter/ or a YAML path (default: train)")
    p.add_argument("--imagery", nargs="+", metavar="DIR", help="folders of co-registered GeoTIFFs (one area, >= 2 dates); replaces the config's list")
    p.add_argument("--no-procedural", action="store_true", help="train on the given imagery only")
    p.add_argument("--steps", type=int, help="optimizer steps")
    p.add_argument("--minutes", type=float, help="wall-time cap (the lr schedule ends at the cap)")
    p.add_argument("--seed", type=int)
    p.add_argument("--threads", type=int, help="torch threads (default 1)")
    p.add_argument("--batch-size", type=int)
    p.add_argument("--out", help="output .onnx path (its .yaml card is written next to it)")
    p.add_argument("--checkpoint", help="where the best torch checkpoint is kept (default /tmp/aeromap_fg_adapter_ckpt.pt)")
    p.add_argument("--init", help="warm-start from a torch checkpoint of an earlier run")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from aeromap_fg.config import from_dict, load_yaml, resolve_preset
    from aeromap_fg.errors import ConfigError

    try:
        import torch  # noqa: F401
        import onnx  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"train-adapter needs the [train] extra (pip install 'aeromap-fg[train]'): {exc}") from None
    from aeromap_fg.training.train import TrainConfig, train

    data = load_yaml(resolve_preset(args.config, "adapter"))
    overrides = {"imagery": args.imagery, "steps": args.steps, "max_minutes": args.minutes, "seed": args.seed,
                 "threads": args.threads, "batch_size": args.batch_size, "out": args.out,
                 "checkpoint": args.checkpoint, "init_checkpoint": args.init}
    data.update({k: v for k, v in overrides.items() if v is not None})
    if args.no_procedural:
        data["procedural_worlds"] = 0
    cfg = from_dict(TrainConfig, data, "adapter training config")
    card = train(cfg)
    head = card["yaw_head"]
    for name, heads in card["validation"].items():
        m = heads[head]
        print(f"{name} (yaw head {head}): median |log s| {m['median_abs_log_scale']:.3f}, median yaw {m['median_yaw_deg']:.1f} deg, "
              f"{m['yaw_within_10deg_pct']:.1f}% within 10 deg (n={m['n']})")
    print(f"wrote {cfg.out} and {cfg.out.rsplit('.', 1)[0]}.yaml")
    return 0
