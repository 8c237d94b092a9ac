"""Building footprints: GeoJSON, OSM XML and OSM PBF into the site frame, then the mask B.

OSM files are read with osmium's area assembler, which turns closed ways and
multipolygon relations tagged ``building=*`` into (multi)polygons; ways or relations
whose members are missing from the extract cannot be assembled and are counted as
``skipped``. Footprints are reprojected into the site frame and rasterised onto the site
grid (a pixel is a building pixel when its centre lies inside a footprint), optionally
after growing every footprint by a margin in metres.

Vegetation (``load_vegetation``) comes from the same inputs: OSM areas tagged
``natural=wood|scrub`` or ``landuse=forest|orchard``, tree rows (``natural=tree_row``
lines, buffered to a crown width) and optionally single trees (``natural=tree`` nodes,
buffered to a crown radius); a GeoJSON file gives its polygons (and buffered lines and
points) as they are. The front end masks tree crowns like roofs: both stand above the
bare-earth DEM that lifting assumes.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import mapping, shape
from shapely.geometry.base import BaseGeometry

from aeromap_fg.errors import InputError
from aeromap_fg.geo.frame import WGS84_CRS, SiteFrame, as_crs, reproject_geometry
from aeromap_fg.site.grid import MapGrid

log = logging.getLogger(__name__)

GEOJSON_SUFFIXES = (".geojson", ".json")
OSM_SUFFIXES = (".osm", ".osm.pbf", ".pbf", ".osm.bz2", ".osm.gz", ".osm.xml")


@dataclass
class Footprints:
    """Footprint polygons in site (E, N) plus where they came from."""

    geometries: list[BaseGeometry]
    source: str
    source_crs: str
    counts: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.geometries)


def footprint_kind(path: str | Path) -> str:
    """'geojson' or 'osm' from the file name; InputError for anything else."""
    name = Path(path).name.lower()
    if name.endswith(GEOJSON_SUFFIXES):
        return "geojson"
    if name.endswith(OSM_SUFFIXES):
        return "osm"
    raise InputError(
        f"unsupported footprint file {Path(path).name}: use GeoJSON (.geojson, .json), OSM XML (.osm) or OSM PBF (.osm.pbf)"
    )


def load_footprints(path: str | Path, frame: SiteFrame, grid: MapGrid | None = None) -> Footprints:
    """Read footprints from GeoJSON / .osm / .osm.pbf into the site frame, clipped to ``grid`` if given."""
    path = Path(path)
    kind = footprint_kind(path)
    _require_file(path, "building footprint")
    if kind == "geojson":
        geoms, crs, counts = _read_geojson(path)
    else:
        geoms, crs, counts = _read_osm(path)
        crs = WGS84_CRS
    return _clipped(to_site_frame(geoms, crs, frame), path, crs, counts, grid, "building footprint", "building")


def _require_file(path: Path, what: str) -> None:
    """InputError unless ``path`` is an existing file (``what`` names it in the message)."""
    if not path.exists():
        raise InputError(f"{what} file not found: {path}")
    if not path.is_file():
        raise InputError(f"{what} path is not a file: {path}")


def _clipped(geoms: list[BaseGeometry], path: Path, crs, counts: dict, grid: MapGrid | None, what: str,
             mask: str) -> Footprints:
    """Footprints of ``geoms`` (site frame), keeping those that touch ``grid`` when given; counts both."""
    counts["read"] = len(geoms)
    if grid is not None:
        box = shapely.box(*grid.bounds_enu)
        geoms = [g for g in geoms if g.intersects(box)]
        counts["inside_site"] = len(geoms)
        if not geoms:
            log.warning("no %s of %s lies inside the site extent; the %s mask is empty", what, path.name, mask)
    return Footprints(geoms, str(path), as_crs(crs).to_string(), counts)


def to_site_frame(geoms, crs, frame: SiteFrame) -> list[BaseGeometry]:
    """Reproject shapely geometries from ``crs`` (x=east/lon, y=north/lat) into site (E, N)."""
    out = []
    for g in geoms:
        g = reproject_geometry(g, crs, frame.crs)
        if not g.is_valid:
            g = shapely.make_valid(g)
        g = _polygonal(g)
        if g is not None and not g.is_empty:
            out.append(g)
    return out


def _polygonal(g: BaseGeometry) -> BaseGeometry | None:
    """Keep the polygonal part of a geometry (make_valid may return collections)."""
    if g.geom_type in ("Polygon", "MultiPolygon"):
        return g
    if g.geom_type == "GeometryCollection":
        parts = [p for p in g.geoms if p.geom_type in ("Polygon", "MultiPolygon")]
        return shapely.union_all(parts) if parts else None
    return None


def _geojson_crs(doc: dict, path: Path):
    """RFC 7946 GeoJSON is WGS84 lon/lat; honour the legacy ``crs`` member when present."""
    crs = doc.get("crs") if isinstance(doc, dict) else None
    if not crs:
        return WGS84_CRS
    name = (crs.get("properties") or {}).get("name") if isinstance(crs, dict) else None
    if not name:
        raise InputError(f"{path}: unsupported GeoJSON 'crs' member {crs!r}")
    if "CRS84" in name.upper():
        return WGS84_CRS
    parsed = as_crs(name)
    if parsed.is_geographic and parsed.equals(as_crs("EPSG:4326"), ignore_axis_order=True):
        return WGS84_CRS  # GeoJSON always stores lon, lat order
    return parsed


def read_geojson_geometries(path: str | Path) -> list[BaseGeometry]:
    """Polygonal geometries of a GeoJSON file in its own CRS."""
    return _read_geojson(Path(path))[0]


def _read_geojson_shapes(path: Path, what: str) -> tuple[dict, list[BaseGeometry | None]]:
    """A GeoJSON file's document and one shapely geometry per feature (None where it has none).

    ``what`` names the file in errors ("footprint", "vegetation"). A FeatureCollection, a
    single Feature and a bare geometry are all accepted.
    """
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} file {path}: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} file {path} is not valid JSON: {exc.msg} at line {exc.lineno}") from exc
    if not isinstance(doc, dict) or "type" not in doc:
        raise InputError(f"{what} file {path} is not GeoJSON (no 'type')")
    if doc["type"] == "FeatureCollection":
        raw = [f.get("geometry") for f in doc.get("features") or []]
    elif doc["type"] == "Feature":
        raw = [doc.get("geometry")]
    else:
        raw = [doc]
    shapes: list[BaseGeometry | None] = []
    for i, gj in enumerate(raw):
        if not gj:
            shapes.append(None)
            continue
        try:
            shapes.append(shape(gj))
        except Exception as exc:  # shapely raises several types for malformed geometry
            raise InputError(f"{what} file {path}: feature {i} has invalid geometry ({exc})") from exc
    return doc, shapes


def _read_geojson(path: Path):
    doc, shapes = _read_geojson_shapes(path, "footprint")
    geoms, skipped = [], 0
    for g in shapes:
        if g is not None and g.geom_type in ("Polygon", "MultiPolygon") and not g.is_empty:
            geoms.append(g)
        else:
            skipped += 1
    if skipped:
        log.info("%s: skipped %d features without polygon geometry", path.name, skipped)
    return geoms, _geojson_crs(doc, path), {"features": len(shapes), "skipped": skipped}


def _read_osm(path: Path):
    import osmium

    factory = osmium.geom.WKBFactory()
    building = osmium.filter.KeyFilter("building")
    counts = {"ways": 0, "relations": 0, "areas_from_ways": 0, "areas_from_relations": 0}
    geoms = []
    try:
        # with_areas assembles closed ways and multipolygon relations; the filter keeps the
        # area handler and our loop to building-tagged objects only.
        fp = osmium.FileProcessor(str(path)).with_areas(building).with_filter(building)
        for obj in fp:
            if obj.is_area():
                try:
                    wkb = factory.create_multipolygon(obj)
                except RuntimeError:
                    continue  # degenerate ring: osmium cannot build it
                geoms.append(shapely.from_wkb(bytes.fromhex(wkb)))
                counts["areas_from_ways" if obj.from_way() else "areas_from_relations"] += 1
            elif obj.is_way():
                counts["ways"] += 1
            elif obj.is_relation():
                counts["relations"] += 1
    except RuntimeError as exc:
        raise InputError(f"cannot read OSM file {path}: {str(exc).splitlines()[0] if str(exc) else exc}") from exc
    counts["skipped"] = counts["ways"] + counts["relations"] - len(geoms)
    if counts["skipped"]:
        log.info(
            "%s: %d of %d building ways/relations could not be assembled (members missing from the extract)",
            path.name, counts["skipped"], counts["ways"] + counts["relations"],
        )  # fmt: skip
    return geoms, WGS84_CRS, counts


#: OSM tags whose areas are vegetation (tree crowns above the bare earth)
VEGETATION_AREA_TAGS = (("natural", "wood"), ("natural", "scrub"), ("landuse", "forest"), ("landuse", "orchard"))
TREE_ROW_TAG = ("natural", "tree_row")
TREE_TAG = ("natural", "tree")


def load_vegetation(
    path: str | Path,
    frame: SiteFrame,
    grid: MapGrid | None = None,
    *,
    tree_row_width_m: float = 6.0,
    tree_radius_m: float | None = None,
) -> Footprints:
    """Vegetation polygons in site (E, N) from OSM (.osm/.osm.pbf) or GeoJSON, clipped to ``grid``.

    Tree rows are buffered to ``tree_row_width_m`` (full width); single trees are read only
    when ``tree_radius_m`` is given (they are often missing from OSM and their crowns vary).
    """
    path = Path(path)
    kind = footprint_kind(path)
    _require_file(path, "vegetation")
    if not (np.isfinite(tree_row_width_m) and tree_row_width_m > 0):
        raise InputError(f"tree-row width must be a positive number of metres, got {tree_row_width_m}")
    if tree_radius_m is not None and not (np.isfinite(tree_radius_m) and tree_radius_m > 0):
        raise InputError(f"tree radius must be a positive number of metres, got {tree_radius_m}")
    if kind == "geojson":
        areas, lines, points, crs, counts = _read_geojson_vegetation(path)
    else:
        areas, lines, points, counts = _read_osm_vegetation(path, with_trees=tree_radius_m is not None)
        crs = WGS84_CRS
    geoms = to_site_frame(areas, crs, frame)
    # buffers in metres: reproject the lines and points first, then grow them in the site frame
    for g in _to_site_frame_any(lines, crs, frame):
        geoms.append(g.buffer(tree_row_width_m / 2.0))  # round ends: the last crown of the row
    if tree_radius_m is not None:
        geoms.extend(g.buffer(tree_radius_m) for g in _to_site_frame_any(points, crs, frame))
    geoms = [g for g in geoms if not g.is_empty]
    return _clipped(geoms, path, crs, counts, grid, "vegetation", "vegetation")


def _to_site_frame_any(geoms, crs, frame: SiteFrame) -> list[BaseGeometry]:
    """Reproject lines/points (no polygon repair) into site (E, N)."""
    return [g for g in (reproject_geometry(g, crs, frame.crs) for g in geoms) if not g.is_empty]


def _read_osm_vegetation(path: Path, with_trees: bool):
    import osmium

    factory = osmium.geom.WKBFactory()
    area_filter = osmium.filter.TagFilter(*VEGETATION_AREA_TAGS)
    tags = VEGETATION_AREA_TAGS + (TREE_ROW_TAG,) + ((TREE_TAG,) if with_trees else ())
    counts = {"areas_from_ways": 0, "areas_from_relations": 0, "tree_rows": 0, "trees": 0, "skipped": 0}
    areas, lines, points = [], [], []
    try:
        fp = osmium.FileProcessor(str(path)).with_locations().with_areas(area_filter).with_filter(osmium.filter.TagFilter(*tags))
        for obj in fp:
            if obj.is_area():
                try:
                    areas.append(shapely.from_wkb(bytes.fromhex(factory.create_multipolygon(obj))))
                except RuntimeError:
                    counts["skipped"] += 1  # degenerate ring or members missing from the extract
                    continue
                counts["areas_from_ways" if obj.from_way() else "areas_from_relations"] += 1
            elif obj.is_way() and obj.tags.get(TREE_ROW_TAG[0]) == TREE_ROW_TAG[1]:
                try:
                    lines.append(shapely.from_wkb(bytes.fromhex(factory.create_linestring(obj))))
                except (RuntimeError, osmium.InvalidLocationError):
                    counts["skipped"] += 1  # nodes clipped out of the extract
                    continue
                counts["tree_rows"] += 1
            elif obj.is_node() and with_trees and obj.tags.get(TREE_TAG[0]) == TREE_TAG[1]:
                if obj.location.valid():
                    points.append(shapely.Point(obj.location.lon, obj.location.lat))
                    counts["trees"] += 1
    except RuntimeError as exc:
        raise InputError(f"cannot read OSM file {path}: {str(exc).splitlines()[0] if str(exc) else exc}") from exc
    return areas, lines, points, counts


def _read_geojson_vegetation(path: Path):
    """GeoJSON vegetation: every polygon, line (a tree row) and point (a tree) feature."""
    doc, shapes = _read_geojson_shapes(path, "vegetation")
    areas, lines, points, skipped = [], [], [], 0
    for g in shapes:
        if g is None or g.is_empty:
            skipped += 1
        elif g.geom_type in ("Polygon", "MultiPolygon"):
            areas.append(g)
        elif g.geom_type in ("LineString", "MultiLineString"):
            lines.append(g)
        elif g.geom_type in ("Point", "MultiPoint"):
            points.append(g)
        else:
            skipped += 1
    counts = {"features": len(shapes), "areas": len(areas), "tree_rows": len(lines), "trees": len(points), "skipped": skipped}
    return areas, lines, points, _geojson_crs(doc, path), counts


def rasterize_footprints(geoms, grid: MapGrid, margin_m: float = 0.0) -> np.ndarray:
    """Boolean building mask on ``grid``: pixel centres inside a footprint grown by ``margin_m``."""
    from rasterio.features import rasterize

    if margin_m < 0 or not np.isfinite(margin_m):
        raise InputError(f"building margin must be a non-negative number of metres, got {margin_m}")
    shapes = [g.buffer(margin_m) if margin_m > 0 else g for g in geoms]
    shapes = [(mapping(g), 1) for g in shapes if not g.is_empty]
    if not shapes:
        return np.zeros(grid.shape, dtype=bool)
    mask = rasterize(shapes, out_shape=grid.shape, transform=grid.transform, fill=0, all_touched=False, dtype="uint8")
    return mask.astype(bool)


def write_geojson(path: str | Path, geoms, frame: SiteFrame) -> None:
    """Write site-frame footprints as RFC 7946 GeoJSON (WGS84 lon/lat)."""
    features = []
    for i, g in enumerate(geoms):
        if not isinstance(g, BaseGeometry):
            g = shape(g)
        g = reproject_geometry(g, frame.crs, WGS84_CRS, decimals=11)  # 1e-11 deg ~ 1 micrometre
        features.append({"type": "Feature", "properties": {"id": i}, "geometry": mapping(g)})
    Path(path).write_text(json.dumps({"type": "FeatureCollection", "features": features}))
