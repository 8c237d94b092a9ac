"""``aeromap-fg site build`` and ``aeromap-fg site info``: make and inspect site directories."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("site", help="build or inspect a site directory (map priors on one local frame)")
    sub = p.add_subparsers(dest="site_command", metavar="SITE_COMMAND")

    b = sub.add_parser("build", help="resample a satellite GeoTIFF, a DEM and building footprints onto one site grid")
    b.add_argument("--satellite", required=True, metavar="S.tif", help="orthophoto GeoTIFF, RGB or RGBN, any CRS")
    b.add_argument("--dem", required=True, metavar="D.tif", help="bare-earth DEM GeoTIFF, any CRS, with nodata")
    b.add_argument("--buildings", metavar="B", help="footprints: .geojson, .osm or .osm.pbf (building=*)")
    b.add_argument("--dsm", metavar="S.tif", help="surface model GeoTIFF (e.g. a lidar DSM), any CRS, the DEM's "
                   "vertical datum: optional dsm layer (front end building_lift: dsm)")
    b.add_argument("--vegetation", metavar="V",
                   help="vegetation: .osm, .osm.pbf (natural=wood|scrub|tree_row, landuse=forest|orchard) or .geojson; "
                        "may be the --buildings file; gives the optional vegetation layer")  # fmt: skip
    b.add_argument("--tree-row-width", type=float, default=6.0, metavar="M",
                   help="crown width of natural=tree_row lines (default 6 m)")  # fmt: skip
    b.add_argument("--tree-radius", type=float, metavar="M",
                   help="also mask natural=tree nodes, as crowns of radius M (default: not read)")  # fmt: skip
    b.add_argument("--dem-vertical", choices=("orthometric", "ellipsoidal"), default="ellipsoidal",
                   help="vertical datum of the DEM heights (default: ellipsoidal)")  # fmt: skip
    b.add_argument("--geoid-separation", type=float, metavar="N",
                   help="geoid separation N in metres (h = H + N), for an orthometric DEM")  # fmt: skip
    b.add_argument("--geoid-raster", metavar="G.tif", help="geoid undulation raster (m) instead of a constant N")
    b.add_argument("--gsd", type=float, metavar="METRES", help="ground sample distance (default: the satellite's)")
    b.add_argument("--building-margin", type=float, default=0.0, metavar="M",
                   help="grow every footprint by M metres before rasterising (default 0)")  # fmt: skip
    b.add_argument("--origin", type=float, nargs=2, metavar=("LAT", "LON"),
                   help="site origin (default: centre of the satellite extent); refused when more than "
                        "10 km from the nearest point of the map (satellite and DEM overlap)")  # fmt: skip
    b.add_argument("--name", help="site name (default: the output folder's name)")
    b.add_argument("--satellite-view", type=float, nargs=2, metavar=("OFF_NADIR", "AZIMUTH"),
                   help="the orthophoto's sensor: off-nadir angle and azimuth toward it (deg, clockwise from north; "
                        "from the image metadata); roofs lean away from it, and the front end sweeps the OSM mask that way")  # fmt: skip
    b.add_argument("--out", required=True, metavar="SITE", help="output site directory")
    b.add_argument("--force", action="store_true",
                   help="replace an existing non-empty SITE (written beside it, swapped in only when complete)")
    b.set_defaults(handler=run_build)

    i = sub.add_parser("info", help="print a site's extent, CRS, GSD, size, DEM range and building fraction")
    i.add_argument("site", metavar="SITE", help="site directory")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.set_defaults(handler=run_info)

    p.set_defaults(handler=lambda args: (p.print_help(), 2)[1])


def run_build(args: argparse.Namespace) -> int:
    from aeromap_fg.site.build import build_site

    path = build_site(
        args.satellite,
        args.dem,
        args.out,
        buildings=args.buildings,
        dsm=args.dsm,
        dem_vertical=args.dem_vertical,
        geoid_separation=args.geoid_separation,
        geoid_raster=args.geoid_raster,
        gsd=args.gsd,
        building_margin=args.building_margin,
        origin=tuple(args.origin) if args.origin else None,
        name=args.name,
        satellite_view=tuple(args.satellite_view) if args.satellite_view else None,
        force=args.force,
        vegetation=args.vegetation,
        tree_row_width=args.tree_row_width,
        tree_radius=args.tree_radius,
    )
    print(f"site written to {path}")
    return 0


def run_info(args: argparse.Namespace) -> int:
    import json

    from aeromap_fg.site import load_site
    from aeromap_fg.site.directory import format_info

    info = load_site(args.site).info()
    if args.json:
        print(json.dumps(info))
        return 0
    print(format_info(info))
    return 0
