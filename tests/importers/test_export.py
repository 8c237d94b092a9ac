"""``aeromap-fg export``: GeoJSON, KML, GPX read back by independent readers (pyogrio/GDAL, gpxpy) within 1e-7 deg."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from aeromap_fg.io.trajectory import write_tum
from aeromap_fg.types import PoseMeasurement

pyogrio = pytest.importorskip("pyogrio")
gpxpy = pytest.importorskip("gpxpy")
shapely = pytest.importorskip("shapely")


@pytest.fixture
def run_dir(tmp_path, orthometric_site):
    from aeromap_fg.io.measurements import write_measurements

    flight = tmp_path / "flight"
    flight.mkdir()
    t = np.arange(20.0)
    gt = np.tile(np.eye(4), (20, 1, 1))
    gt[:, :3, 3] = np.column_stack([-100 + 8 * t, -50 + 5 * t, 530 + 0.1 * t])
    write_tum(flight / "gt.tum", t, gt)
    (flight / "flight.yaml").write_text(yaml.safe_dump({"name": "f", "reference": {"source": "gnss"},
                                                        "time": {"origin_utc": "2026-06-01T08:00:00+00:00"}}))  # fmt: skip
    run = tmp_path / "run"
    run.mkdir()
    causal = gt.copy()
    causal[:, 0, 3] += 3.0  # 3 m east of the reference
    causal[:, 1, 3] += 4.0  # and 4 m north: 5 m horizontal error
    write_tum(run / "causal.tum", t, causal)
    write_tum(run / "smoothed.tum", t, gt)
    cov = np.diag([1e-4, 1e-4, 1e-4, 4.0, 1.0, 9.0])  # body tangent: x (forward) 2 m, y 1 m
    header = "t," + ",".join(f"cov_{i}{j}" for i in range(6) for j in range(6))
    np.savetxt(run / "causal_cov.csv", np.column_stack([t[::5], np.tile(cov.ravel(), (4, 1))]), delimiter=",", header=header, comments="")
    ms = [PoseMeasurement(2.0, causal[2], np.eye(6) * 0.01), PoseMeasurement(6.0, np.full((4, 4), np.nan), np.full((6, 6), np.nan), status="too_few_matches")]
    write_measurements(run / "measurements.csv", ms)
    (run / "run.json").write_text(json.dumps({"estimator": "ekf", "site": str(orthometric_site), "gt": "../flight/gt.tum",
                                              "measurements": "measurements.csv",
                                              "outputs": {"causal": "causal.tum", "smoothed": "smoothed.tum"}}))  # fmt: skip
    return run, causal


def _expected(site_dir, poses):
    from aeromap_fg.site import load_site

    s = load_site(site_dir)
    lat, lon, h = s.frame.enu_to_wgs84(poses[:, 0, 3], poses[:, 1, 3], poses[:, 2, 3])
    return s, lat, lon, h


def test_export_read_back(tmp_path, run_dir, orthometric_site, capsys):
    from aeromap_fg.cli import main

    from .conftest import GEOID_N

    run, causal = run_dir
    assert main(["export", str(run), "--out", str(tmp_path / "out")]) == 0
    files = capsys.readouterr().out.split()
    assert len(files) == 5
    site, lat, lon, h = _expected(orthometric_site, causal)

    # GeoJSON through GDAL (pyogrio): the causal line, ellipsoidal heights (RFC 7946)
    meta, _, geoms, fields = pyogrio.raw.read(tmp_path / "out" / "ekf.geojson")
    cols = dict(zip(meta["fields"], fields))
    g = shapely.from_wkb(geoms)
    line = next(gg for gg, k, o in zip(g, cols["kind"], cols["output"]) if k == "trajectory" and o == "causal")
    xyz = np.asarray(line.coords)
    np.testing.assert_allclose(xyz[:, 0], lon, atol=1e-7)
    np.testing.assert_allclose(xyz[:, 1], lat, atol=1e-7)
    np.testing.assert_allclose(xyz[:, 2], h, atol=1e-6)
    err = [e for k, o, e in zip(cols["kind"], cols["output"], cols["error_horizontal_m"]) if k == "pose" and o == "causal"]
    np.testing.assert_allclose(np.asarray(err, float), 5.0, atol=1e-6)
    ell = [(a, b) for k, a, b in zip(cols["kind"], cols["semi_major_m"], cols["semi_minor_m"]) if k == "covariance_ellipse"]
    np.testing.assert_allclose(ell[0], [2 * np.sqrt(5.991), np.sqrt(5.991)], rtol=1e-6)
    status = [s for k, s in zip(cols["kind"], cols["status"]) if k == "measurement"]
    assert status == ["ok", "too_few_matches"]

    # KML through GDAL: one layer per folder; altitudes orthometric (the site's N)
    layers = [name for name, _ in pyogrio.list_layers(tmp_path / "out" / "ekf.kml")]
    assert "causal" in layers and "measurements" in layers
    _, _, kg, _ = pyogrio.raw.read(tmp_path / "out" / "ekf.kml", layer="causal")
    kline = next(gg for gg in shapely.from_wkb(kg) if gg.geom_type == "LineString")
    kxyz = np.asarray(kline.coords)
    np.testing.assert_allclose(kxyz[:, 0], lon, atol=1e-7)
    np.testing.assert_allclose(kxyz[:, 1], lat, atol=1e-7)
    np.testing.assert_allclose(kxyz[:, 2], h - GEOID_N, atol=1e-3)

    # GPX through gpxpy: tracks, times from the flight's UTC origin, ele orthometric
    gpx = gpxpy.parse((tmp_path / "out" / "ekf.gpx").read_text())
    trk = {t.name: t for t in gpx.tracks}["causal"]
    pts = trk.segments[0].points
    np.testing.assert_allclose([p.latitude for p in pts], lat, atol=1e-7)
    np.testing.assert_allclose([p.longitude for p in pts], lon, atol=1e-7)
    np.testing.assert_allclose([p.elevation for p in pts], h - GEOID_N, atol=1e-3)
    assert pts[3].time.isoformat() == "2026-06-01T08:00:03+00:00"
    assert [w.name for w in gpx.waypoints] == ["ok", "too_few_matches"]

    # the quick-look GeoTIFF is georeferenced on the site grid and shows the line
    import rasterio

    with rasterio.open(tmp_path / "out" / "ekf_quicklook.tif") as src:
        assert src.count == 3 and src.transform == site.grid.transform
        img = src.read()
    u, v = (int(round(float(x))) for x in site.grid.enu_to_pixel(causal[10, 0, 3], causal[10, 1, 3]))
    patch = img[:, v - 1 : v + 2, u - 1 : u + 2].reshape(3, -1).astype(int)
    # the causal line is yellow (255, 220, 0), anti-aliased: some pixel next to the pose is close to it
    assert np.min(np.abs(patch - np.array([[255], [220], [0]])).sum(axis=0)) < 60


def test_export_without_geoid_has_no_orthometric_heights(tmp_path, run_dir, small_site):
    from aeromap_fg.io.gis import export_run

    run, _ = run_dir
    info = json.loads((run / "run.json").read_text())
    info["site"] = str(small_site)
    (run / "run.json").write_text(json.dumps(info))
    kml, gpx = export_run(run, tmp_path / "o", ("kml", "gpx"))
    assert "clampToGround" in kml.read_text() and "<ele>" not in gpx.read_text()
    kml2, gpx2 = export_run(run, tmp_path / "p", ("kml", "gpx"), geoid_separation_m=10.0)
    assert "<ele>" in gpx2.read_text()


def test_export_refuses_a_run_without_site(tmp_path, run_dir, orthometric_site, capsys):
    from aeromap_fg.cli import main

    run, _ = run_dir
    info = json.loads((run / "run.json").read_text())
    info["site"] = None
    (run / "run.json").write_text(json.dumps(info))
    assert main(["export", str(run), "--format", "geojson"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run.json" in err and "site" in err
    assert main(["export", str(run), "--format", "geojson", "--site", str(orthometric_site), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "ekf.geojson").is_file()
