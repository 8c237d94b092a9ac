"""``flight import csv``: the documented generic CSV."""

from __future__ import annotations

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.flight import load_flight
from aeromap_fg.importers import conventions as cv
from aeromap_fg.importers.calibration import write_opencv_yaml
from aeromap_fg.importers.csv import import_csv

from .conftest import rotation_error_deg
from .test_photos import CAM


def _table(tmp_path, site, *, body=True, iso=False, rows=None):
    import cv2

    from aeromap_fg.site import load_site

    s = load_site(site)
    d = tmp_path / "imgs"
    d.mkdir(exist_ok=True)
    truth = []
    lines = ["time,image,lat,lon,height,yaw,pitch,roll" + (",body_yaw,body_pitch,body_roll" if body else "")]
    for i, (hd, pitch) in enumerate(rows or [(0, -90), (90, -60), (180, -90), (270, -60)]):
        e, n, h = 10.0 * i, -5.0 * i, 520.0 + i
        lat, lon, _ = s.frame.enu_to_wgs84(e, n, h)
        cv2.imwrite(str(d / f"{i}.jpg"), np.full((48, 64, 3), 40 * i, np.uint8))
        t = f"2026-06-01T10:00:0{i}.500+02:00" if iso else f"{100 + 0.5 * i}"
        lines.append(f"{t},imgs/{i}.jpg,{lat:.10f},{lon:.10f},{h},{hd},{pitch},0.0" + (f",{hd + 5},2.0,-1.0" if body else ""))
        truth.append({"enu": np.array([e, n, h]), "R_wc": cv.R_world_camera_from_camera_attitude(hd, pitch, 0.0),
                      "R_wb": cv.R_world_body_from_body_attitude(hd + 5, 2.0, -1.0) if body else None})  # fmt: skip
    (tmp_path / "flight.csv").write_text("\n".join(lines) + "\n")
    write_opencv_yaml(tmp_path / "cal.yaml", CAM)
    return tmp_path / "flight.csv", truth


@pytest.mark.parametrize("body", [True, False])
def test_csv_round_trip(tmp_path, small_site, body):
    table, truth = _table(tmp_path, small_site, body=body)
    fl = load_flight(import_csv(table, small_site, tmp_path / "flight", height_datum="ellipsoid", calibration=tmp_path / "cal.yaml"))
    assert [f.t for f in fl.frames] == [100.0, 100.5, 101.0, 101.5]
    for k, tr in enumerate(truth):
        np.testing.assert_allclose(fl.gt.poses[k, :3, 3], tr["enu"], atol=1e-3)
        R_wc = fl.gt.poses[k, :3, :3] @ fl.camera.T_body_camera(fl.frames[k].gimbal_rpy_deg)[:3, :3]
        assert rotation_error_deg(R_wc, tr["R_wc"]) < 1e-6
        if body:
            assert rotation_error_deg(fl.gt.poses[k, :3, :3], tr["R_wb"]) < 1e-6


def test_csv_iso_times(tmp_path, small_site):
    table, _ = _table(tmp_path, small_site, iso=True)
    fl = load_flight(import_csv(table, small_site, tmp_path / "flight", height_datum="ellipsoid", calibration=tmp_path / "cal.yaml"))
    assert [f.t for f in fl.frames] == pytest.approx([0.0, 1.0, 2.0, 3.0])
    assert fl.metadata["time"]["origin_utc"].startswith("2026-06-01T10:00:00.500000+02:00")


def test_csv_refusals(tmp_path, small_site):
    table, _ = _table(tmp_path, small_site)
    text = table.read_text()
    table.write_text(text.replace("roll", "rol", 1))
    with pytest.raises(InputError, match="flight.csv: field roll missing"):
        import_csv(table, small_site, tmp_path / "a", height_datum="ellipsoid", calibration=tmp_path / "cal.yaml")
    lines = text.splitlines()
    lines[2] = lines[2].replace("imgs/1.jpg", "imgs/nope.jpg")
    table.write_text("\n".join(lines))
    with pytest.raises(InputError, match=r"flight.csv:3: field image"):
        import_csv(table, small_site, tmp_path / "b", height_datum="ellipsoid", calibration=tmp_path / "cal.yaml")
