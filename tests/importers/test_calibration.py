"""Calibration files: OpenCV YAML, ROS camera_info, COLMAP cameras.txt, OpenDroneMap cameras.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.flight import Camera
from aeromap_fg.importers.calibration import read_calibration, write_opencv_yaml

CAM = Camera(640, 480, np.array([[512.345678901, 0, 319.123456], [0, 511.9, 241.75], [0, 0, 1]]),
             np.array([-0.041, 0.0052, 0.0003, -0.0002, 0.0011]))  # fmt: skip


def test_opencv_yaml_is_exact(tmp_path):
    cam = read_calibration(write_opencv_yaml(tmp_path / "cal.yaml", CAM))
    np.testing.assert_array_equal(cam.K, CAM.K)
    np.testing.assert_array_equal(cam.dist, CAM.dist)
    assert (cam.width, cam.height) == (640, 480)


def test_ros_camera_info(tmp_path):
    p = tmp_path / "ost.yaml"
    p.write_text("image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: "
                 f"{CAM.K.ravel().tolist()}\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
                 f"  data: {CAM.dist.tolist()}\n")  # fmt: skip
    cam = read_calibration(p)
    np.testing.assert_array_equal(cam.K, CAM.K)
    np.testing.assert_array_equal(cam.dist, CAM.dist)


def test_colmap_half_pixel_and_models(tmp_path):
    p = tmp_path / "cameras.txt"
    k1, k2, p1, p2 = (float(x) for x in CAM.dist[:4])
    # COLMAP: centre of the top-left pixel at (0.5, 0.5)
    p.write_text(f"# Camera list\n1 OPENCV 640 480 {float(CAM.fx)!r} {float(CAM.fy)!r} {float(CAM.cx) + 0.5!r} {float(CAM.cy) + 0.5!r} {k1!r} {k2!r} {p1!r} {p2!r}\n")
    cam = read_calibration(p)
    np.testing.assert_allclose(cam.K, CAM.K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cam.dist[:4], CAM.dist[:4], atol=0)
    p.write_text("1 SIMPLE_RADIAL 640 480 500 320.5 240.5 -0.02\n")
    cam = read_calibration(p)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.dist[0]) == (500, 500, 320, 240, -0.02)


def test_odm_cameras_json(tmp_path):
    w, h = 640, 480
    size = max(w, h)
    d = {"v2 dji fc-sim 640 480 brown 0.8": {
        "projection_type": "brown", "width": w, "height": h, "focal_x": CAM.fx / size, "focal_y": CAM.fy / size,
        "c_x": (CAM.cx - (w / 2 - 0.5)) / size, "c_y": (CAM.cy - (h / 2 - 0.5)) / size,
        "k1": CAM.dist[0], "k2": CAM.dist[1], "p1": CAM.dist[2], "p2": CAM.dist[3], "k3": CAM.dist[4]}}  # fmt: skip
    (tmp_path / "cameras.json").write_text(json.dumps(d))
    cam = read_calibration(tmp_path / "cameras.json")
    np.testing.assert_allclose(cam.K, CAM.K, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cam.dist, CAM.dist, atol=1e-15)


@pytest.mark.parametrize("name, text, field", [
    ("cameras.txt", "1 PINHOLE 640 480 500 500 320\n", "PARAMS"),
    ("cameras.txt", "1 FISHEYE_X 640 480 1 2 3\n", "MODEL"),
    ("cameras.json", "{not json", "cameras.json"),
    ("cameras.json", '{"c": {"projection_type": "fisheye", "width": 4, "height": 3, "focal": 1}}', "projection_type"),
    ("cameras.json", '{"c": {"projection_type": "brown", "height": 3, "focal": 1}}', "width"),
    ("cal.yaml", "camera_matrix: [1, 2\n", "cal.yaml"),
    ("cal.yaml", "foo: 1\n", "camera_matrix"),
    ("cal.xml", "<opencv_storage><camera_matrix>oops</camera_matrix>", "cal.xml"),
])  # fmt: skip
def test_unparsable_calibration_is_refused(tmp_path, name, text, field):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(InputError) as err:
        read_calibration(p)
    msg = str(err.value)
    assert str(p) in msg and field in msg and "\n" not in msg


def test_unparsable_calibration_via_cli(tmp_path, small_site, capsys):
    from aeromap_fg.cli import main

    from .test_photos import _synthetic_photos

    _synthetic_photos(tmp_path / "photos", small_site, [0.0], -90.0)
    bad = tmp_path / "cameras.txt"
    bad.write_text("1 PINHOLE 64 48 abc 50 31 23\n")
    rc = main(["flight", "import", "photos", str(tmp_path / "photos"), "--site", str(small_site), "--out", str(tmp_path / "f"),
               "--height-datum", "ellipsoid", "--calibration", str(bad)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "cameras.txt:1" in err and "PARAMS" in err
