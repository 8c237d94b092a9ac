"""Flight directory loader and camera model: a user's real flight has no synthetic extras."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from aeromap_fg.errors import InputError
from aeromap_fg.flight import R_GIMBAL_CAMERA_NADIR, Camera, gimbal_angles, gimbal_rotation, load_flight, write_frames_csv


def _camera_dict(**over):
    d = {"width": 64, "height": 48, "fx": 50.0, "fy": 50.0, "cx": 31.5, "cy": 23.5,
         "distortion": {"k1": -0.1, "k2": 0.01, "p1": 0.0, "p2": 0.0, "k3": 0.0}}  # fmt: skip
    d.update(over)
    return d


def _write_flight(root, n=3, times=None, with_images=True, camera=True):
    import cv2

    root.mkdir(parents=True, exist_ok=True)
    if camera:
        (root / "camera.yaml").write_text(yaml.safe_dump(_camera_dict()))
    frames = root / "frames"
    frames.mkdir(exist_ok=True)
    times = times if times is not None else [0.5 * i for i in range(n)]
    rows = []
    for i, t in enumerate(times):
        name = f"img_{i}.jpg"
        if with_images:
            cv2.imwrite(str(frames / name), np.full((48, 64, 3), 40 * i, np.uint8))
        rows.append((t, name, np.array([0.1, -0.2, 0.0]), None))
    write_frames_csv(frames / "frames.csv", rows)
    return root


def test_minimal_real_flight_loads_without_synthetic_extras(tmp_path):
    fl = load_flight(_write_flight(tmp_path / "f"))
    assert len(fl.frames) == 3 and fl.vo_frames == []
    assert fl.gt is None and fl.gnss is None and fl.site_path is None
    assert fl.frames[0].depth_path is None and fl.read_depth(fl.frames[0]) is None
    img = fl.read_image(fl.frames[1])
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert np.allclose(fl.frames[2].gimbal_rpy_deg, [0.1, -0.2, 0.0])
    assert fl.camera.has_distortion and fl.camera.fx == 50.0
    # without mount matrices in camera.yaml: body = gimbal origin, nadir mount
    assert np.allclose(fl.camera.T_gimbal_camera[:3, :3], R_GIMBAL_CAMERA_NADIR)


def test_missing_camera_yaml(tmp_path):
    with pytest.raises(InputError, match="camera.yaml"):
        load_flight(_write_flight(tmp_path / "f", camera=False))


def test_non_increasing_timestamps(tmp_path):
    with pytest.raises(InputError, match="not strictly increasing"):
        load_flight(_write_flight(tmp_path / "f", times=[0.0, 1.0, 1.0]))


def test_missing_image_file(tmp_path):
    root = _write_flight(tmp_path / "f")
    (root / "frames" / "img_1.jpg").unlink()
    with pytest.raises(InputError, match="image file not found"):
        load_flight(root)


def test_bad_camera_and_missing_frames(tmp_path):
    root = _write_flight(tmp_path / "f")
    (root / "camera.yaml").write_text(yaml.safe_dump(_camera_dict(fx=-1.0)))
    with pytest.raises(InputError, match="positive"):
        load_flight(root)
    bad = _camera_dict(T_body_gimbal=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    (root / "camera.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(InputError, match="orthonormal"):
        load_flight(root)
    (root / "camera.yaml").write_text(yaml.safe_dump(_camera_dict()))
    (root / "frames" / "frames.csv").unlink()
    with pytest.raises(InputError, match="frames file not found"):
        load_flight(root)
    with pytest.raises(InputError, match="not found"):
        load_flight(tmp_path / "nope")


def test_nadir_mount_conventions():
    cam = Camera.from_dict(_camera_dict(distortion=None))
    T_bc = cam.T_body_camera([0.0, 0.0, 0.0])
    # optical axis down, image right = body right (-y), image top = body forward (+x)
    assert np.allclose(T_bc[:3, 2], [0, 0, -1])
    assert np.allclose(T_bc[:3, 0], [0, -1, 0])
    assert np.allclose(-T_bc[:3, 1], [1, 0, 0])
    # a point ahead of and below the body projects into the upper half, one to the right into the right half
    T_cb = np.linalg.inv(T_bc)
    ahead = T_cb[:3, :3] @ np.array([10.0, 0.0, -50.0]) + T_cb[:3, 3]
    right = T_cb[:3, :3] @ np.array([0.0, -10.0, -50.0]) + T_cb[:3, 3]
    (ua, va), (ur, vr) = cam.project(np.stack([ahead, right]))[0]
    assert va < cam.cy and abs(ua - cam.cx) < 1e-6
    assert ur > cam.cx and abs(vr - cam.cy) < 1e-6


def test_gimbal_angles_round_trip_and_order():
    rpy = np.array([3.0, -7.0, 12.0])
    G = gimbal_rotation(*rpy)
    assert np.allclose(gimbal_angles(G), rpy)

    def R(axis, deg):
        from scipy.spatial.transform import Rotation

        return Rotation.from_euler(axis, deg, degrees=True).as_matrix()

    assert np.allclose(G, R("z", 12.0) @ R("y", -7.0) @ R("x", 3.0))


def test_undistortion_inverts_projection():
    cam = Camera.from_dict(_camera_dict())
    xy = cam.undistorted_grid()
    pts = np.concatenate([xy.reshape(-1, 2), np.ones((xy.size // 2, 1))], 1)
    uv, _ = cam.project(pts)
    uu, vv = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    assert np.allclose(uv, np.stack([uu.ravel(), vv.ravel()], 1), atol=1e-4)


def test_simulated_flight_round_trip(tiny_flight_dir):
    fl = load_flight(tiny_flight_dir)
    assert fl.gt is not None and fl.gnss is not None and fl.site_path is not None and fl.site_path.is_dir()
    assert all(f.depth_path is not None for f in fl.frames)
    d = fl.read_depth(fl.frames[0])
    assert np.nanmin(d) > 30 and np.nanmax(d) < 200
    # GNSS: noisy fixes of the GT positions in WGS84 (ellipsoidal heights)
    from aeromap_fg.site import load_site

    site = load_site(fl.site_path)
    e, n, u = site.frame.wgs84_to_enu(fl.gnss.lat, fl.gnss.lon, fl.gnss.h)
    k = np.searchsorted(fl.gt.timestamps, fl.gnss.t - 1e-6)
    err = np.linalg.norm(np.column_stack([e, n, u]) - fl.gt.positions[k], axis=1)
    assert 0.3 < np.median(err) < 6.0


@pytest.fixture(scope="module")
def tiny_flight_dir(tiny_simulation):
    # the session's tiny simulation (the preset's own seed), read only
    return tiny_simulation / "flights" / "tiny_flight"
