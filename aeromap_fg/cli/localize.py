"""``aeromap-fg localize``: the front end over a flight, one measurement row per frame."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "localize",
        help="register every N-th frame of a flight against its site: a measurements CSV of body poses",
        description=(
            "Each frame's map tile is centred at a coarse prior: the flight's reference pose (gt.tum) at the "
            "frame time plus a seeded random horizontal error of --prior-sigma metres per axis and a heading "
            "error of --heading-sigma degrees. Failed frames keep their timestamp and give the reason in 'status'."
        ),
    )
    p.add_argument("--flight", required=True, metavar="FLIGHT", help="flight directory")
    p.add_argument("--site", metavar="SITE", help="site directory (default: the one named in flight.yaml)")
    p.add_argument("--config", default="default", metavar="PRESET|YAML", help="front-end preset in configs/frontend or a YAML file")
    p.add_argument("--matcher", help="matcher name (auto, sift, aliked-lightglue, xfeat-lighterglue, roma)")
    p.add_argument("--adapter", help="scale-yaw adapter: learned, fourier-mellin or none (prior heading)")
    p.add_argument("--no-osm-mask", action="store_true", help="keep matches on OSM buildings (the no-mask baseline)")
    p.add_argument("--baseline", choices=("homography", "footprint-pnp"), help="a single-frame baseline instead of dense DEM-PnP")
    p.add_argument("--prior-sigma", type=float, default=20.0, metavar="METRES", help="horizontal prior error per axis (default 20)")
    p.add_argument("--heading-sigma", type=float, default=5.0, metavar="DEG", help="prior heading error (default 5)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="use every N-th camera frame (default 1)")
    p.add_argument("--limit", type=int, metavar="K", help="stop after K frames")
    p.add_argument("--seed", type=int, default=0, help="seed of the prior errors (default 0)")
    p.add_argument("--out", required=True, metavar="measurements.csv", help="output CSV (a .yaml with the resolved config beside it)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from aeromap_fg.config import load_yaml, resolve_preset, save_resolved
    from aeromap_fg.errors import InputError
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.localizer import EXTRA_COLUMNS, LocalizerConfig
    from aeromap_fg.io.measurements import write_measurements
    from aeromap_fg.pipeline.steps import localize_flight
    from aeromap_fg.site import load_site

    data = load_yaml(resolve_preset(args.config, "frontend"))
    if args.matcher:
        data["matcher"] = args.matcher
    if args.adapter:
        data["adapter"] = args.adapter
    if args.no_osm_mask:
        data["osm_mask"] = False
    if args.baseline:
        data["baseline"] = args.baseline
    data.setdefault("seed", args.seed)
    config = LocalizerConfig.from_mapping(data)

    flight = load_flight(args.flight)
    site_path = args.site or flight.site_path
    if site_path is None:
        raise InputError(f"{args.flight}: flight.yaml names no site; pass --site")
    site = load_site(site_path)
    out = localize_flight(site, flight, config, prior_sigma_m=args.prior_sigma, heading_sigma_deg=args.heading_sigma,
                          seed=args.seed, every=args.every, limit=args.limit)
    n_ok = sum(m.status == "ok" for m in out)
    path = write_measurements(args.out, out, extra_columns=EXTRA_COLUMNS)
    save_resolved(
        {"frontend": config, "flight": str(args.flight), "site": str(site_path), "prior_sigma_m": args.prior_sigma,
         "heading_sigma_deg": args.heading_sigma, "every": args.every, "seed": args.seed},
        Path(path).with_suffix(".yaml"),
    )
    statuses: dict[str, int] = {}
    for m in out:
        statuses[m.status] = statuses.get(m.status, 0) + 1
    print(f"{n_ok}/{len(out)} frames localized -> {path} ({', '.join(f'{k}: {v}' for k, v in sorted(statuses.items()))})")
    return 0
