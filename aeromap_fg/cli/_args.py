"""Argument helpers shared by the command modules: NAME=PATH lists, metre lists, the ``flight import`` options.

Not a command (``cli/__init__`` skips modules whose names start with ``_``)."""

from __future__ import annotations

import argparse

from aeromap_fg.errors import InputError

DATUM_HELP = ("datum of the altitudes: ellipsoid (WGS84 height, as is), orthometric (above the geoid: + the site's "
              "or --geoid-separation N), relative-to-takeoff (above the take-off point: + the DEM there)")


def parse_named(items: list[str], what: str) -> dict[str, str]:
    """``["a=x.tum", "b=y.tum"]`` -> ``{"a": "x.tum", "b": "y.tum"}``; InputError if malformed."""
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name.strip() or not path.strip():
            raise InputError(f"{what} must be NAME=PATH, got {item!r}")
        if name in out:
            raise InputError(f"{what} name {name!r} given twice")
        out[name.strip()] = path.strip()
    return out


def parse_lengths(text: str) -> list[float]:
    """``"100,200"`` -> ``[100.0, 200.0]``; InputError unless every entry is a positive number."""
    try:
        lengths = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--lengths must be a comma-separated list of metres, got {text!r}") from None
    if not lengths or any(not x > 0 for x in lengths):
        raise InputError(f"--lengths must hold positive numbers, got {text!r}")
    return lengths


def add_flight_import_options(p: argparse.ArgumentParser, calibration_required: bool = False) -> None:
    """The options every ``flight import`` kind takes (site, output, heights, calibration, lever arm, name)."""
    p.add_argument("--site", required=True, metavar="SITE", help="site directory (aeromap-fg site build)")
    p.add_argument("--out", required=True, metavar="FLIGHT", help="new flight directory")
    p.add_argument("--height-datum", required=True, choices=("ellipsoid", "orthometric", "relative-to-takeoff"), help=DATUM_HELP)
    p.add_argument("--geoid-separation", type=float, metavar="N", help="geoid separation N (m), h = H + N, for orthometric altitudes")
    p.add_argument("--takeoff", type=float, nargs=2, metavar=("LAT", "LON"),
                   help="take-off point for relative-to-takeoff (default: below the first fix)")
    p.add_argument("--calibration", required=calibration_required, metavar="FILE",
                   help="intrinsics: OpenCV YAML/XML, COLMAP cameras.txt or OpenDroneMap cameras.json"
                   + ("" if calibration_required else " (default: from EXIF focal length, with the uncertainty written down)"))
    p.add_argument("--gimbal-offset", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
                   help="lever arm GNSS antenna -> gimbal in the body frame (x forward, y left, z up; m; default 0)")
    p.add_argument("--name", help="flight name (default: the --out folder's name)")


def flight_import_options(args: argparse.Namespace) -> dict:
    """The importers' keywords from :func:`add_flight_import_options`' arguments."""
    return {"height_datum": args.height_datum, "calibration": args.calibration, "geoid_separation_m": args.geoid_separation,
            "takeoff": tuple(args.takeoff) if args.takeoff else None, "gimbal_offset_m": args.gimbal_offset, "name": args.name}
