"""Building footprints from GeoJSON, OSM XML and OSM PBF (osmium), and the rasterised mask B."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import shapely

from aeromap_fg.errors import InputError
from aeromap_fg.site import MapGrid, SiteFrame
from aeromap_fg.site.footprints import footprint_kind, load_footprints, rasterize_footprints, write_geojson
from tests.conftest import shared_path

HELSINKI = SiteFrame(60.1699, 24.9384, 0.0)


def _count_osm(path):
    import osmium

    ways = rels = 0
    for obj in osmium.FileProcessor(str(path)).with_filter(osmium.filter.KeyFilter("building")):
        ways += obj.is_way()
        rels += obj.is_relation()
    return ways, rels


def test_helsinki_pbf_building_counts():
    path = shared_path("osm", "Helsinki.osm.pbf")
    fp = load_footprints(path, HELSINKI)
    c = fp.counts
    # osmium sees exactly the manifest's 433 building ways and 67 building relations ...
    assert (c["ways"], c["relations"]) == (433, 67) == _count_osm(path)
    # ... and assembles 385 + 61 of them: the other 48 ways and 6 relations reference nodes or
    # member ways that were clipped out of the extract, so they have no geometry.
    assert (c["areas_from_ways"], c["areas_from_relations"], c["skipped"]) == (385, 61, 54)
    assert len(fp) == 446 and all(g.geom_type in ("Polygon", "MultiPolygon") and g.is_valid for g in fp.geometries)
    areas = np.array([g.area for g in fp.geometries])
    assert np.median(areas) > 50 and areas.max() < 1e5  # plausible building sizes in m^2
    holes = sum(len(p.interiors) for g in fp.geometries for p in getattr(g, "geoms", [g]))
    assert holes > 0  # courtyards from multipolygon relations survive


def test_test_pbf_building_counts():
    fp = load_footprints(shared_path("osm", "test.osm.pbf"), HELSINKI)
    assert (fp.counts["ways"], fp.counts["relations"]) == (2219, 0)
    assert fp.counts["areas_from_ways"] == 2171 and len(fp) == 2171


def test_osm_xml_equals_pbf(tmp_path):
    import osmium

    src = shared_path("osm", "Helsinki.osm.pbf")
    xml = tmp_path / "helsinki.osm"
    with osmium.SimpleWriter(str(xml)) as writer:
        for obj in osmium.FileProcessor(str(src)):
            writer.add(obj)
    a = load_footprints(src, HELSINKI)
    b = load_footprints(xml, HELSINKI)
    assert a.counts == b.counts
    assert abs(shapely.union_all(a.geometries).area - shapely.union_all(b.geometries).area) < 1e-3


def _osm_xml(frame: SiteFrame) -> str:
    """A way building, a multipolygon building with a hole, a non-building and an open building way."""
    pts = {
        1: (0, 0), 2: (10, 0), 3: (10, 10), 4: (0, 10),  # square building (way 10)
        11: (30, 0), 12: (50, 0), 13: (50, 20), 14: (30, 20),  # outer ring (way 20)
        21: (37, 7), 22: (43, 7), 23: (43, 13), 24: (37, 13),  # inner ring (way 21)
        31: (-30, -30), 32: (-20, -30), 33: (-20, -20),  # closed highway area (way 30)
        41: (60, 0), 42: (70, 0), 43: (70, 10),  # open building way (way 40)
    }  # fmt: skip
    ids = sorted(pts)
    lat, lon, _ = frame.enu_to_wgs84([pts[i][0] for i in ids], [pts[i][1] for i in ids])
    nodes = "\n".join(f'<node id="{i}" version="1" lat="{la:.10f}" lon="{lo:.10f}"/>' for i, la, lo in zip(ids, lat, lon))

    def way(wid, refs, tags):
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        tg = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())
        return f'<way id="{wid}" version="1">{nds}{tg}</way>'

    ways = "\n".join([
        way(10, [1, 2, 3, 4, 1], {"building": "yes"}),
        way(20, [11, 12, 13, 14, 11], {}),
        way(21, [21, 22, 23, 24, 21], {}),
        way(30, [31, 32, 33, 31], {"highway": "pedestrian", "area": "yes"}),
        way(40, [41, 42, 43], {"building": "yes"}),
    ])  # fmt: skip
    rel = ('<relation id="100" version="1"><member type="way" ref="20" role="outer"/>'
           '<member type="way" ref="21" role="inner"/><tag k="type" v="multipolygon"/>'
           '<tag k="building" v="apartments"/></relation>')  # fmt: skip
    return f'<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="test">\n{nodes}\n{ways}\n{rel}\n</osm>\n'


def test_osm_xml_ways_and_multipolygons(tmp_path):
    frame = SiteFrame(38.81, -77.05, 0.0)
    path = tmp_path / "tiny.osm"
    path.write_text(_osm_xml(frame))
    fp = load_footprints(path, frame)
    assert (fp.counts["ways"], fp.counts["relations"]) == (2, 1)
    assert (fp.counts["areas_from_ways"], fp.counts["areas_from_relations"]) == (1, 1)
    areas = sorted(g.area for g in fp.geometries)
    # OSM stores coordinates to 1e-7 degrees (about 1 cm): areas agree to a fraction of a square metre
    assert areas == pytest.approx([100.0, 400.0 - 36.0], abs=0.5)
    grid = MapGrid(140, 60, 0.5, -5.0, 25.0)
    mask = rasterize_footprints(fp.geometries, grid)
    assert mask.sum() * 0.25 == pytest.approx(464.0, abs=1.0)
    e, n = grid.pixel_to_enu(*np.meshgrid(np.arange(140), np.arange(60)))
    assert not mask[(np.abs(e - 40) < 2.5) & (np.abs(n - 10) < 2.5)].any()  # the courtyard stays open


def test_geojson_crs_member_and_round_trip(tmp_path):
    frame = SiteFrame(38.81, -77.05, 0.0)
    squares = [shapely.box(0, 0, 10, 10), shapely.box(20, 5, 26, 17)]
    path = tmp_path / "fp.geojson"
    write_geojson(path, squares, frame)
    back = load_footprints(path, frame).geometries
    assert [round(g.area, 4) for g in back] == [100.0, 72.0]
    # legacy GeoJSON with a projected 'crs' member (UTM 18N metres)
    x, y = frame.to_crs("EPSG:26918", [0, 10, 10, 0], [0, 0, 10, 10])
    doc = {"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::26918"}},
           "features": [{"type": "Feature", "properties": {}, "geometry": shapely.geometry.mapping(shapely.Polygon(np.c_[x, y]))},
                        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [x[0], y[0]]}}]}  # fmt: skip
    (tmp_path / "utm.json").write_text(json.dumps(doc))
    fp = load_footprints(tmp_path / "utm.json", frame)
    assert len(fp) == 1 and fp.counts["skipped"] == 1
    assert fp.geometries[0].hausdorff_distance(shapely.box(0, 0, 10, 10)) < 1e-6


def test_margin_grows_footprints_by_metres():
    grid = MapGrid(200, 200, 0.25, -25.0, 25.0)
    box = shapely.box(-5, -5, 5, 5)
    plain = rasterize_footprints([box], grid)
    grown = rasterize_footprints([box], grid, margin_m=2.0)
    assert plain.sum() * 0.0625 == pytest.approx(100.0, rel=0.01)
    assert grown.sum() * 0.0625 == pytest.approx(100.0 + 4 * 10 * 2 + np.pi * 4, rel=0.01)
    with pytest.raises(InputError):
        rasterize_footprints([box], grid, margin_m=-1.0)


def test_no_building_inside_site_is_a_warning(caplog):
    frame = SiteFrame(38.81, -77.05, 0.0)  # Alexandria, far from Helsinki
    grid = MapGrid(100, 100, 2.0, -100.0, 100.0)
    with caplog.at_level(logging.WARNING):
        fp = load_footprints(shared_path("osm", "Helsinki.osm.pbf"), SiteFrame(60.1699, 24.9384), grid=None)
        assert len(fp) == 446
        fp = load_footprints(shared_path("osm", "test.osm.pbf"), frame, grid=MapGrid(100, 100, 2.0, 1e6, 1e6))
    assert len(fp) == 0 and fp.counts["inside_site"] == 0
    assert any("no building footprint" in r.getMessage() for r in caplog.records if r.levelno == logging.WARNING)
    assert not rasterize_footprints(fp.geometries, grid).any()


def test_footprint_kinds():
    assert footprint_kind("a/b.GeoJSON") == "geojson" and footprint_kind("x.osm.pbf") == "osm"
    assert footprint_kind("x.osm") == "osm"
    for bad in ("x.shp", "x.gpkg", "x.kml", "x"):
        with pytest.raises(InputError, match="unsupported footprint file"):
            footprint_kind(bad)


# --- vegetation: woods, scrub, forests, orchards and tree rows -----------------------------------
VEG_FRAME = SiteFrame(47.0, 8.0, 500.0)


def _veg_osm_xml(frame: SiteFrame) -> str:
    """A wood (closed way), an orchard (multipolygon relation), a tree row, a lone tree and a building."""
    nodes = {}

    def node(nid, e, n, tags=""):
        lat, lon, _ = frame.enu_to_wgs84(np.array([e]), np.array([n]), 0.0)
        nodes[nid] = f'<node id="{nid}" lat="{lat[0]:.9f}" lon="{lon[0]:.9f}" version="1">{tags}</node>'

    for nid, (e, n) in enumerate([(-40, 10), (-10, 10), (-10, 40), (-40, 40)], start=1):  # wood
        node(nid, e, n)
    for nid, (e, n) in enumerate([(10, 10), (40, 10), (40, 30), (10, 30)], start=11):  # orchard (relation)
        node(nid, e, n)
    node(21, -40, -20)  # tree row from (-40, -20) to (20, -20)
    node(22, 20, -20)
    node(31, 30, -30, '<tag k="natural" v="tree"/>')
    for nid, (e, n) in enumerate([(-40, -45), (-30, -45), (-30, -35), (-40, -35)], start=41):  # building
        node(nid, e, n)
    ways = [
        '<way id="100" version="1"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/>'
        '<tag k="natural" v="wood"/></way>',
        '<way id="101" version="1"><nd ref="11"/><nd ref="12"/><nd ref="13"/><nd ref="14"/><nd ref="11"/></way>',
        '<way id="102" version="1"><nd ref="21"/><nd ref="22"/><tag k="natural" v="tree_row"/></way>',
        '<way id="103" version="1"><nd ref="41"/><nd ref="42"/><nd ref="43"/><nd ref="44"/><nd ref="41"/>'
        '<tag k="building" v="yes"/></way>',
    ]
    rel = ('<relation id="200" version="1"><member type="way" ref="101" role="outer"/>'
           '<tag k="type" v="multipolygon"/><tag k="landuse" v="orchard"/></relation>')  # fmt: skip
    return "<?xml version='1.0' encoding='UTF-8'?>\n<osm version=\"0.6\">\n" + "\n".join(
        [*nodes.values(), *ways, rel]) + "\n</osm>\n"


def test_vegetation_from_osm_covers_wood_orchard_and_tree_row(tmp_path):
    from aeromap_fg.site.footprints import load_vegetation

    path = tmp_path / "veg.osm"
    path.write_text(_veg_osm_xml(VEG_FRAME))
    grid = MapGrid(width=200, height=200, gsd_m=0.5, e_min=-50.0, n_max=50.0)
    veg = load_vegetation(path, VEG_FRAME, grid, tree_row_width_m=6.0)
    c = veg.counts
    assert (c["areas_from_ways"], c["areas_from_relations"], c["tree_rows"], c["trees"]) == (1, 1, 1, 0)
    mask = rasterize_footprints(veg.geometries, grid)
    E, N = grid.pixel_centres_enu()
    wood = (E > -40) & (E < -10) & (N > 10) & (N < 40)
    orchard = (E > 10) & (E < 40) & (N > 10) & (N < 30)
    row = (E > -40) & (E < 20) & (np.abs(N + 20) < 3.0)
    building = (E > -40) & (E < -30) & (N > -45) & (N < -35)
    assert mask[wood].all() and mask[orchard].all() and mask[row].all()
    assert not mask[building].any()  # buildings are not vegetation
    expected = shapely.union_all([shapely.box(-40, 10, -10, 40), shapely.box(10, 10, 40, 30),
                                  shapely.LineString([(-40, -20), (20, -20)]).buffer(3.0)])
    far = shapely.distance(expected, shapely.points(E.ravel(), N.ravel())).reshape(E.shape) > 0.5
    assert not mask[far].any()  # nothing else (1 cm of projection error is far below the 0.5 m margin)
    # the row is 6 m wide: about 60 m x 6 m (+ round ends) of 0.25 m^2 pixels
    assert abs(mask[(N < -10) & (N > -30)].sum() * 0.25 - (60 * 6 + np.pi * 9)) < 40
    # single trees only on request, as crowns of the given radius
    with_trees = load_vegetation(path, VEG_FRAME, grid, tree_radius_m=3.0)
    assert with_trees.counts["trees"] == 1
    m2 = rasterize_footprints(with_trees.geometries, grid)
    tree = np.hypot(E - 30, N + 30) < 2.8
    assert m2[tree].all() and not mask[tree].any()


def test_vegetation_geojson_and_bad_input(tmp_path):
    from aeromap_fg.site.footprints import load_vegetation

    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [[8.0, 47.0], [8.001, 47.0]]}},
        {"type": "Feature", "properties": {}, "geometry": None}]}  # fmt: skip
    path = tmp_path / "rows.geojson"
    path.write_text(json.dumps(doc))
    veg = load_vegetation(path, VEG_FRAME, tree_row_width_m=4.0)
    assert veg.counts["tree_rows"] == 1 and veg.counts["skipped"] == 1
    # 0.001 deg of longitude at 47 deg N is 75.9 m; 4 m wide with round ends
    assert abs(veg.geometries[0].area - (75.9 * 4 + np.pi * 4)) < 3
    with pytest.raises(InputError, match="tree-row width"):
        load_vegetation(path, VEG_FRAME, tree_row_width_m=0.0)
    with pytest.raises(InputError, match="not found"):
        load_vegetation(tmp_path / "none.osm", VEG_FRAME)
    (tmp_path / "bad.geojson").write_text("{")
    with pytest.raises(InputError, match="not valid JSON"):
        load_vegetation(tmp_path / "bad.geojson", VEG_FRAME)


def test_site_build_writes_vegetation_layer(tmp_path):
    """``build_site(vegetation=...)`` from the same OSM file as the buildings; old sites load all False."""
    import rasterio
    from rasterio.transform import from_origin

    from aeromap_fg.site import load_site
    from aeromap_fg.site.build import build_site

    osm = tmp_path / "area.osm"
    osm.write_text(_veg_osm_xml(VEG_FRAME))
    # satellite and DEM in UTM 32N around the frame origin (8 E, 47 N)
    from pyproj import Transformer

    x0, y0 = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(8.0, 47.0)
    tr = from_origin(x0 - 60.0, y0 + 60.0, 0.5, 0.5)
    prof = dict(driver="GTiff", width=240, height=240, crs="EPSG:32632", transform=tr)
    with rasterio.open(tmp_path / "sat.tif", "w", count=3, dtype="uint8", **prof) as dst:
        dst.write(np.random.default_rng(0).integers(0, 255, (3, 240, 240), dtype=np.uint8))
    with rasterio.open(tmp_path / "dem.tif", "w", count=1, dtype="float32", **prof) as dst:
        dst.write(np.full((1, 240, 240), 500.0, np.float32))
    out = build_site(tmp_path / "sat.tif", tmp_path / "dem.tif", tmp_path / "site", buildings=osm, vegetation=osm,
                     origin=(47.0, 8.0), progress=False)  # fmt: skip
    site = load_site(out)
    assert site.has_vegetation and (out / "vegetation.tif").is_file()
    assert site.provenance["vegetation"]["counts"]["tree_rows"] == 1
    assert site.in_vegetation([-25.0, 25.0, 0.0], [25.0, 20.0, -20.0]).all()  # wood, orchard, tree row
    assert not site.in_vegetation([-35.0, 0.0], [-40.0, 0.0]).any()  # the building, open ground
    assert site.in_buildings([-35.0], [-40.0]).all()
    assert site.tile((-25.0, 25.0), 10.0, 8, layer="vegetation").image.all()
    assert 0.05 < site.info()["vegetation_fraction"] < 0.3
    # the same site without the option: no layer, an all-False mask, and the stale file is gone
    out2 = build_site(tmp_path / "sat.tif", tmp_path / "dem.tif", out, buildings=osm, origin=(47.0, 8.0), progress=False)
    site2 = load_site(out2)
    assert not site2.has_vegetation and not site2.vegetation.any() and not (out2 / "vegetation.tif").exists()
    assert site2.vegetation.shape == site2.buildings.shape
