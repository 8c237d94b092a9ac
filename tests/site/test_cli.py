"""``aeromap-fg site build|info`` through the CLI entry point: good runs and every bad input."""

from __future__ import annotations

import json
import logging
import subprocess
import sys

import numpy as np
import pytest

from aeromap_fg.cli import main
from aeromap_fg.site import load_site
from tests.conftest import shared_path
from tests.site._data import write_hillshade


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    sat = write_hillshade(shared_path("alexandria_va", "dsm.tif"), tmp / "hillshade.tif")
    return tmp, sat, shared_path("alexandria_va", "dtm.tif"), shared_path("alexandria_va", "buildings.geojson")


def _fails(capsys, argv, match):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 1, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("aeromap-fg site: error: ") and match in err, err
    return err


def test_build_and_info_json(inputs, capsys):
    tmp, sat, dtm, bld = inputs
    out = tmp / "site_ortho"
    code = main(["site", "build", "--satellite", str(sat), "--dem", str(dtm), "--buildings", str(bld),
                 "--dem-vertical", "orthometric", "--geoid-separation", "-33.5", "--building-margin", "1.0",
                 "--satellite-view", "12", "-160", "--out", str(out)])  # fmt: skip
    assert code == 0 and "site written" in capsys.readouterr().out
    assert load_site(out).satellite_view == {"off_nadir_deg": 12.0, "azimuth_deg": 200.0}
    assert load_site(out).info()["satellite_view"] == {"off_nadir_deg": 12.0, "azimuth_deg": 200.0}
    assert main(["site", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    for key in ("crs", "gsd_m", "width", "height", "bounds_wgs84", "dem_min_m", "dem_max_m", "building_fraction", "bounds_enu"):
        assert key in info
    assert info["gsd_m"] == 2.0 and (info["width"], info["height"]) == (288, 264)
    lon0, lat0, lon1, lat1 = info["bounds_wgs84"]
    assert -77.06 < lon0 < lon1 < -77.04 and 38.80 < lat0 < lat1 < 38.82
    # the DTM is orthometric (NAVD88, about 7..22 m here): h = H + N shifts it by N exactly
    import rasterio

    with rasterio.open(dtm) as src:
        z = src.read(1)
        z = z[z != src.nodata]
    assert info["dem_min_m"] == pytest.approx(z.min() - 33.5, abs=0.3)
    assert info["dem_max_m"] == pytest.approx(z.max() - 33.5, abs=0.3)
    assert 0.084 < info["building_fraction"] < 0.12  # footprints grown by 1 m
    site = load_site(out)
    assert site.vertical.geoid_separation_m == -33.5 and site.metadata["provenance"]["buildings"]["margin_m"] == 1.0
    # the human-readable summary
    assert main(["site", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 m/px" in text and "ellipsoidal" in text and "buildings" in text
    assert "seen 12 deg off nadir from azimuth 200 deg" in text


def test_build_with_gsd_and_pbf_without_buildings_warns(inputs, capsys, caplog):
    tmp, sat, dtm, _ = inputs
    out = tmp / "site_pbf"
    with caplog.at_level(logging.WARNING):
        code = main(["site", "build", "--satellite", str(sat), "--dem", str(dtm), "--gsd", "3",
                     "--buildings", str(shared_path("osm", "Helsinki.osm.pbf")), "--out", str(out)])  # fmt: skip
    assert code == 0
    assert any("no building footprint" in r.getMessage() for r in caplog.records)
    site = load_site(out)
    assert site.grid.gsd_m == 3.0 and not site.buildings.any()
    assert abs(site.grid.width * 3.0 - 576.0) <= 3.0


def _write_raster(path, data, crs, transform, nodata=None):
    import rasterio

    kw = dict(driver="GTiff", width=data.shape[1], height=data.shape[0], count=1, dtype=str(data.dtype),
              transform=transform, nodata=nodata)  # fmt: skip
    if crs is not None:
        kw["crs"] = crs
    with rasterio.open(path, "w", **kw) as dst:
        dst.write(data, 1)
    return path


def test_bad_inputs(inputs, capsys, tmp_path):
    import rasterio

    _, sat, dtm, bld = inputs
    out = str(tmp_path / "never")
    base = ["site", "build", "--out", out]
    # missing file
    _fails(capsys, base + ["--satellite", str(tmp_path / "nope.tif"), "--dem", str(dtm)], "satellite image not found")
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(tmp_path / "nope.tif")], "DEM not found")
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--satellite-view", "70", "0"], "--satellite-view")
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--buildings", str(tmp_path / "b.geojson")],
           "footprint file not found")  # fmt: skip
    # unreadable file
    junk = tmp_path / "junk.tif"
    junk.write_bytes(b"this is not a GeoTIFF\n" * 10)
    _fails(capsys, base + ["--satellite", str(junk), "--dem", str(dtm)], "not a readable raster")
    bad_json = tmp_path / "bad.geojson"
    bad_json.write_text("{ not json")
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--buildings", str(bad_json)], "not valid JSON")
    for name, content in (("bad.osm.pbf", b"garbage\x00\x01"), ("bad.osm", b"<osm><node id=")):
        (tmp_path / name).write_bytes(content)
        _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--buildings", str(tmp_path / name)],
               "cannot read OSM file")  # fmt: skip
    # raster without a CRS
    with rasterio.open(dtm) as src:
        z, t = src.read(1), src.transform
    no_crs = _write_raster(tmp_path / "no_crs.tif", z, None, t, nodata=-9999.0)
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(no_crs)], "has no coordinate reference system")
    # layers that do not overlap: a real DEM of Minnesota under the Alexandria image
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(shared_path("lidar_mn", "dem.tif"))], "do not overlap")
    # a DEM that is all nodata
    empty = _write_raster(tmp_path / "empty.tif", np.full_like(z, -9999.0), "EPSG:26918", t, nodata=-9999.0)
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(empty)], "all nodata")
    nan_dem = _write_raster(tmp_path / "nan.tif", np.full_like(z, np.nan), "EPSG:26918", t, nodata=None)
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(nan_dem)], "all nodata")
    # unsupported footprint file
    shp = tmp_path / "buildings.shp"
    shp.write_bytes(b"\0" * 100)
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--buildings", str(shp)], "unsupported footprint file")
    # orthometric DEM without its geoid separation, bad numbers
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--dem-vertical", "orthometric"], "geoid separation")
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--gsd", "-2"], "--gsd")
    _fails(capsys, base + ["--satellite", str(sat), "--dem", str(dtm), "--building-margin", "-1"], "--building-margin")
    # site info on something that is not a site
    _fails(capsys, ["site", "info", str(tmp_path)], "no site.yaml")
    _fails(capsys, ["site", "info", str(tmp_path / "absent")], "not found")
    assert not (tmp_path / "never").exists()  # nothing half-written


def test_console_error_is_one_line(inputs, tmp_path):
    """The installed entry point: no traceback, no progress bar, no log noise on stderr."""
    _, sat, _, _ = inputs
    proc = subprocess.run(
        [sys.executable, "-m", "aeromap_fg", "site", "build", "--satellite", str(sat), "--dem",
         str(shared_path("lidar_mn", "dem.tif")), "--out", str(tmp_path / "x")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0 and "do not overlap" in proc.stderr, proc.stderr
