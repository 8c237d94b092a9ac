"""``aeromap-fg flight import photos|video|csv``: a user's own flight into a flight directory (docs/byof.md)."""

from __future__ import annotations

import argparse

from aeromap_fg.cli._args import add_flight_import_options, flight_import_options


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("flight", help="bring your own flight: import photos, a video + SRT, or a CSV (docs/byof.md)")
    sub = p.add_subparsers(dest="flight_command", metavar="ACTION")
    imp = sub.add_parser("import", help="import a flight into a flight directory")
    kinds = imp.add_subparsers(dest="import_kind", metavar="KIND")

    ph = kinds.add_parser("photos", help="a folder of geotagged JPEGs (EXIF GPS/time, DJI XMP attitude and altitudes)")
    ph.add_argument("dir", metavar="DIR", help="folder of JPEG photos")
    add_flight_import_options(ph)
    ph.add_argument("--assume-nadir", action="store_true",
                    help="photos without attitude tags: camera straight down, heading from GPSImgDirection or the course")
    ph.add_argument("--utc-offset", type=float, metavar="HOURS",
                    help="camera clock's UTC offset when EXIF has no OffsetTimeOriginal (default 0)")
    ph.set_defaults(handler=_photos)

    vi = kinds.add_parser("video", help="a drone video with its DJI SRT telemetry")
    vi.add_argument("video", metavar="VIDEO", help="video file (any format OpenCV reads)")
    vi.add_argument("--srt", required=True, metavar="SRT", help="the video's SRT telemetry")
    vi.add_argument("--rate", required=True, type=float, metavar="HZ", help="map-update frames per second (vo/ keeps every frame)")
    add_flight_import_options(vi, calibration_required=True)
    vi.add_argument("--assume-nadir", action="store_true", help="SRT without gb_yaw/gb_pitch/gb_roll: camera straight down, heading = course")
    vi.set_defaults(handler=_video)

    cs = kinds.add_parser("csv", help="a generic CSV: time,image,lat,lon,height,yaw,pitch,roll (docs/byof.md)")
    cs.add_argument("table", metavar="CSV", help="the CSV (image paths relative to its folder)")
    add_flight_import_options(cs)
    cs.set_defaults(handler=_csv)

    dr = sub.add_parser("to-drone", help="write a simulated flight as a drone's files: DJI-style photos and/or a video + SRT")
    dr.add_argument("flight", metavar="SIMFLIGHT", help="a flight directory written by aeromap-fg simulate")
    dr.add_argument("--photos", metavar="DIR", help="write the map-update frames as JPEGs with EXIF/XMP (+ calibration.yaml)")
    dr.add_argument("--video", metavar="VIDEO.AVI", help="write the vo stream as an MJPG video with a DJI SRT beside it")
    dr.add_argument("--geoid-separation", type=float, default=0.0, metavar="N",
                    help="write absolute altitudes orthometric, h - N (default 0: ellipsoidal)")
    dr.set_defaults(handler=_to_drone)

    p.set_defaults(handler=lambda _a, parser=p: (parser.print_help(), 2)[1])
    imp.set_defaults(handler=lambda _a, parser=imp: (parser.print_help(), 2)[1])


def _photos(args: argparse.Namespace) -> int:
    from aeromap_fg.importers.photos import import_photos

    return _report(import_photos(args.dir, args.site, args.out, assume_nadir=args.assume_nadir, utc_offset_h=args.utc_offset,
                                 **flight_import_options(args)))


def _video(args: argparse.Namespace) -> int:
    from aeromap_fg.importers.video import import_video

    return _report(import_video(args.video, args.srt, args.site, args.out, rate_hz=args.rate, assume_nadir=args.assume_nadir,
                                **flight_import_options(args)))


def _csv(args: argparse.Namespace) -> int:
    from aeromap_fg.importers.csv import import_csv

    return _report(import_csv(args.table, args.site, args.out, **flight_import_options(args)))


def _report(out) -> int:
    from aeromap_fg.flight import load_flight

    print(load_flight(out).describe())
    return 0


def _to_drone(args: argparse.Namespace) -> int:
    from aeromap_fg.errors import InputError
    from aeromap_fg.sim.photos import write_photos, write_video

    if not (args.photos or args.video):
        raise InputError("give --photos DIR and/or --video VIDEO.AVI")
    if args.photos:
        print(write_photos(args.flight, args.photos, geoid_separation_m=args.geoid_separation))
    if args.video:
        for f in write_video(args.flight, args.video, geoid_separation_m=args.geoid_separation):
            print(f)
    return 0
