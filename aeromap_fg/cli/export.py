"""``aeromap-fg export RUN --format geojson|kml|gpx|csv|geotiff``: a run's trajectories for GIS tools (WGS84)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export", help="a run directory's trajectories, measurements and site extent as GeoJSON, KML, GPX, CSV, GeoTIFF",
        description="GeoJSON heights are WGS84 ellipsoidal (RFC 7946); KML and GPX get orthometric heights when the site "
                    "(or --geoid-separation) gives the geoid separation, else none. See aeromap_fg.io.gis.",
    )  # fmt: skip
    p.add_argument("run", metavar="RUN", help="run directory (aeromap-fg fuse / run / demo)")
    p.add_argument("--format", action="append", choices=("geojson", "kml", "gpx", "csv", "geotiff"), metavar="FORMAT",
                   help="geojson, kml, gpx, csv or geotiff (quick-look over the orthophoto); repeat for several (default: all)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/export)")
    p.add_argument("--site", metavar="SITE", help="site directory (default: the one named in RUN/run.json)")
    p.add_argument("--geoid-separation", type=float, metavar="N", help="geoid separation (m) for KML/GPX heights, H = h - N")
    p.add_argument("--time-origin", metavar="ISO8601", help="UTC time of t = 0 (default: the flight's flight.yaml time.origin_utc)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import datetime as dt
    from pathlib import Path

    from aeromap_fg.errors import InputError
    from aeromap_fg.io.gis import FORMATS, export_run

    origin = None
    if args.time_origin:
        try:
            origin = dt.datetime.fromisoformat(args.time_origin.replace("Z", "+00:00"))
        except ValueError:
            raise InputError(f"--time-origin {args.time_origin!r} is not ISO 8601") from None
        if origin.tzinfo is None:
            origin = origin.replace(tzinfo=dt.timezone.utc)
    out = Path(args.out) if args.out else Path(args.run) / "export"
    for f in export_run(args.run, out, tuple(args.format or FORMATS), geoid_separation_m=args.geoid_separation, time_origin=origin,
                        site=args.site):
        print(f)
    return 0
