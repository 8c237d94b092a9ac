"""``flight import photos``: maker-style photos (written by aeromap_fg.sim.photos) back to a flight directory."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
import yaml

from aeromap_fg.errors import InputError
from aeromap_fg.flight import Camera, load_flight
from aeromap_fg.importers import conventions as cv
from aeromap_fg.importers.calibration import write_opencv_yaml
from aeromap_fg.importers.photos import import_photos
from aeromap_fg.sim.photos import SIM_EPOCH, flight_truth, write_photo, write_photos

from .conftest import GEOID_N, rotation_error_deg

CAM = Camera(64, 48, np.array([[52.0, 0, 31.5], [0, 52.0, 23.5], [0, 0, 1]]), np.array([-0.05, 0.01, 0.0, 0.0, 0.0]))


def _synthetic_photos(folder, site, headings, pitch, *, body=True, gps=True, absolute_offset=0.0, subsec_step=0.25):
    """Photos on a line north of the origin, camera at (heading, pitch); returns the true fixes and rotations."""
    from aeromap_fg.site import load_site

    s = load_site(site)
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    rng = np.random.default_rng(3)
    for i, hd in enumerate(headings):
        e, n = -50.0 + 12.0 * i, 20.0 + 3.0 * i
        h = float(s.height(e, n)) + 80.0
        lat, lon, _ = s.frame.enu_to_wgs84(e, n, h)
        body_ypr = np.array([hd + 3.0, 4.0, -2.0])
        cam_ypr = np.array([hd, pitch, 0.5])
        path = folder / f"IMG_{i:03d}.JPG"
        write_photo(path, rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), lat=float(lat) if gps else None, lon=float(lon),
                    absolute_altitude=h - absolute_offset, relative_altitude=80.0,
                    time=SIM_EPOCH + dt.timedelta(seconds=subsec_step * i), body_ypr_deg=body_ypr if body else None,
                    camera_ypr_deg=cam_ypr, camera=CAM)  # fmt: skip
        rows.append({"enu": np.array([e, n, h]), "R_wb": cv.R_world_body_from_body_attitude(*body_ypr),
                     "R_wc": cv.R_world_camera_from_camera_attitude(*cam_ypr)})  # fmt: skip
    write_opencv_yaml(folder / "cal.yaml", CAM)
    return rows


def _camera_rotations(fl):
    return np.stack([T[:3, :3] @ fl.camera.T_body_camera(f.gimbal_rpy_deg)[:3, :3] for T, f in zip(fl.gt.poses, fl.frames)])


@pytest.mark.parametrize("pitch", [-90.0, -60.0])
def test_headings_and_pitches(tmp_path, small_site, pitch):
    headings = [0.0, 90.0, 180.0, 270.0]
    truth = _synthetic_photos(tmp_path / "photos", small_site, headings, pitch)
    out = import_photos(tmp_path / "photos", small_site, tmp_path / "flight", height_datum="ellipsoid",
                        calibration=tmp_path / "photos" / "cal.yaml")
    fl = load_flight(out)
    assert [f.t for f in fl.frames] == pytest.approx([0.0, 0.25, 0.5, 0.75])
    R_wc = _camera_rotations(fl)
    for k, (hd, tr) in enumerate(zip(headings, truth)):
        np.testing.assert_allclose(fl.gt.poses[k, :3, 3], tr["enu"], atol=0.01)
        assert rotation_error_deg(fl.gt.poses[k, :3, :3], tr["R_wb"]) < 0.02
        assert rotation_error_deg(R_wc[k], tr["R_wc"]) < 0.02
        # independent of the inverse: the optical axis and the image top point where a compass says
        axis = R_wc[k][:, 2]
        assert np.degrees(np.arcsin(-axis[2])) == pytest.approx(-pitch, abs=0.05)
        top = -R_wc[k][:, 1] if pitch == -90.0 else axis
        az = np.degrees(np.arctan2(top[0], top[1]))
        assert abs((az - hd + 180.0) % 360.0 - 180.0) < 0.6  # roll 0.5 deg turns the top a little


def test_tiny_world_round_trip(tmp_path, tiny_world):
    site, flight = tiny_world
    photos = write_photos(flight, tmp_path / "photos", geoid_separation_m=GEOID_N)
    truth = flight_truth(flight)
    sim = truth["flight"]
    out = import_photos(photos, site, tmp_path / "imported", height_datum="orthometric", geoid_separation_m=GEOID_N,
                        calibration=photos / "calibration.yaml", gimbal_offset_m=sim.camera.T_body_gimbal[:3, 3])  # fmt: skip
    fl = load_flight(out)
    # intrinsics exactly
    assert (fl.camera.width, fl.camera.height) == (sim.camera.width, sim.camera.height)
    np.testing.assert_array_equal(fl.camera.K, sim.camera.K)
    np.testing.assert_array_equal(fl.camera.dist, sim.camera.dist)
    np.testing.assert_array_equal(fl.camera.T_body_gimbal, sim.camera.T_body_gimbal)
    # poses within 0.1 m and 0.1 deg: body (gt.tum), and the camera through the gimbal angles
    t = np.array([f.t for f in fl.frames])
    np.testing.assert_allclose(t, truth["t"] - truth["t"][0], atol=1e-3)
    assert np.abs(fl.gt.poses[:, :3, 3] - truth["T_world_body"][:, :3, 3]).max() < 0.1
    assert rotation_error_deg(fl.gt.poses[:, :3, :3], truth["T_world_body"][:, :3, :3]).max() < 0.1
    T_wc = np.stack([T @ fl.camera.T_body_camera(f.gimbal_rpy_deg) for T, f in zip(fl.gt.poses, fl.frames)])
    assert np.abs(T_wc[:, :3, 3] - truth["T_world_camera"][:, :3, 3]).max() < 0.1
    assert rotation_error_deg(T_wc[:, :3, :3], truth["T_world_camera"][:, :3, :3]).max() < 0.1
    meta = yaml.safe_load((out / "flight.yaml").read_text())
    assert meta["reference"]["source"] == "gnss" and fl.reference_source == "gnss"
    assert meta["heights"]["input_datum"] == "orthometric" and meta["heights"]["geoid_separation_m"] == GEOID_N
    assert sim.reference_source == "ground-truth"
    gnss = fl.gnss
    np.testing.assert_allclose(gnss.h, truth["h"], atol=0.01)


def test_tiny_world_relative_and_wrong_datum(tmp_path, tiny_world):
    site, flight = tiny_world
    photos = write_photos(flight, tmp_path / "photos", geoid_separation_m=GEOID_N)
    truth = flight_truth(flight)
    rel = load_flight(import_photos(photos, site, tmp_path / "rel", height_datum="relative-to-takeoff",
                                    calibration=photos / "calibration.yaml"))  # fmt: skip
    assert np.abs(rel.gt.poses[:, 2, 3] - truth["h"]).max() < 0.1
    # the failure this guards against: an orthometric altitude taken as ellipsoidal is N metres low
    wrong = load_flight(import_photos(photos, site, tmp_path / "wrong", height_datum="ellipsoid",
                                      calibration=photos / "calibration.yaml"))  # fmt: skip
    np.testing.assert_allclose(truth["h"] - wrong.gt.poses[:, 2, 3], GEOID_N, atol=0.1)


@pytest.mark.slow
def test_localize_same_success_as_simulated_flight(tmp_path, tiny_world, tiny_localized):
    from aeromap_fg.stages.localize import localize_flight

    site_dir, flight = tiny_world
    photos = write_photos(flight, tmp_path / "photos", geoid_separation_m=GEOID_N)
    sim = load_flight(flight)
    imported = load_flight(import_photos(photos, site_dir, tmp_path / "imported", height_datum="orthometric",
                                         geoid_separation_m=GEOID_N, calibration=photos / "calibration.yaml",
                                         gimbal_offset_m=sim.camera.T_body_gimbal[:3, 3]))  # fmt: skip
    site, config, a = tiny_localized  # the simulated flight, localized once for this and the video test
    b = localize_flight(site, imported, config, seed=0, progress=False)
    assert sum(m.status == "ok" for m in a) >= len(a) // 2  # the check is meaningful: the simulator's flight localizes
    assert [m.status for m in b] == [m.status for m in a]
    ok = [i for i, m in enumerate(a) if m.status == "ok"]
    d = [np.linalg.norm(a[i].T_world_body[:3, 3] - b[i].T_world_body[:3, 3]) for i in ok]
    assert max(d) < 2.0  # same frames (re-encoded JPEG), same priors: poses agree to the front end's noise


def test_priors_from_gnss_without_gt(tmp_path, small_site):
    import shutil

    truth = _synthetic_photos(tmp_path / "photos", small_site, [0.0, 0.0, 0.0], -90.0)
    out = import_photos(tmp_path / "photos", small_site, tmp_path / "flight", height_datum="ellipsoid", calibration=tmp_path / "photos" / "cal.yaml")
    (out / "gt.tum").unlink()
    fl = load_flight(out)
    assert fl.gt is None and fl.reference_source is None
    ref = fl.prior_reference()
    np.testing.assert_allclose(ref.poses[:, :3, 3], np.stack([r["enu"] for r in truth]), atol=0.01)
    course = np.degrees(np.arctan2(12.0, 3.0))  # the line's direction, clockwise from north
    np.testing.assert_allclose(cv.body_attitude_from_R_world_body(ref.poses[:, :3, :3])[:, 0], course, atol=0.01)
    shutil.rmtree(out / "frames")


def test_exif_intrinsics_fallback(tmp_path, small_site):
    _synthetic_photos(tmp_path / "photos", small_site, [0.0, 90.0], -90.0)
    out = import_photos(tmp_path / "photos", small_site, tmp_path / "flight", height_datum="ellipsoid")
    fl = load_flight(out)
    assert fl.camera.fx == pytest.approx(CAM.fx, rel=1e-4)  # FocalLength x FocalPlaneXResolution
    assert fl.camera.cx == pytest.approx(31.5) and not fl.camera.has_distortion
    cam = yaml.safe_load((out / "flight.yaml").read_text())["camera"]
    assert "FocalPlaneXResolution" in cam["source"] and cam["assumed"]["focal_sigma_rel"] > 0


def test_orthometric_uses_the_sites_geoid(tmp_path, orthometric_site):
    truth = _synthetic_photos(tmp_path / "photos", orthometric_site, [0.0, 90.0], -90.0, absolute_offset=GEOID_N)
    fl = load_flight(import_photos(tmp_path / "photos", orthometric_site, tmp_path / "flight", height_datum="orthometric",
                                   calibration=tmp_path / "photos" / "cal.yaml"))  # fmt: skip
    np.testing.assert_allclose(fl.gt.poses[:, 2, 3], [r["enu"][2] for r in truth], atol=0.01)


def test_orthometric_on_ellipsoidal_site_needs_n(tmp_path, small_site):
    _synthetic_photos(tmp_path / "photos", small_site, [0.0], -90.0)
    with pytest.raises(InputError, match="--geoid-separation"):
        import_photos(tmp_path / "photos", small_site, tmp_path / "flight", height_datum="orthometric")


def test_subseconds_separate_photos_within_a_second(tmp_path, small_site):
    _synthetic_photos(tmp_path / "photos", small_site, [0.0, 0.0, 0.0], -90.0, subsec_step=0.3)
    fl = load_flight(import_photos(tmp_path / "photos", small_site, tmp_path / "flight", height_datum="ellipsoid"))
    assert [f.t for f in fl.frames] == pytest.approx([0.0, 0.3, 0.6], abs=1e-3)


def test_photo_without_gps_is_refused_in_one_line(tmp_path, small_site, capsys):
    from aeromap_fg.cli import main

    _synthetic_photos(tmp_path / "photos", small_site, [0.0, 90.0], -90.0)
    write_photo(tmp_path / "photos" / "IMG_999.JPG", np.zeros((48, 64, 3), np.uint8), lat=None, lon=None, absolute_altitude=500.0,
                relative_altitude=80.0, time=SIM_EPOCH, camera_ypr_deg=(0, -90, 0), camera=CAM)  # fmt: skip
    rc = main(["flight", "import", "photos", str(tmp_path / "photos"), "--site", str(small_site), "--out", str(tmp_path / "f"),
               "--height-datum", "ellipsoid"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1
    assert "IMG_999.JPG" in err and "GPSLatitude" in err


def test_photo_without_attitude_needs_assume_nadir(tmp_path, small_site):
    from PIL import Image

    _synthetic_photos(tmp_path / "photos", small_site, [0.0, 90.0], -90.0)
    # strip the XMP of one photo (EXIF kept)
    p = tmp_path / "photos" / "IMG_001.JPG"
    im = Image.open(p)
    exif = im.getexif()
    im.save(tmp_path / "x.jpg", exif=exif)
    im.close()
    (tmp_path / "x.jpg").replace(p)
    with pytest.raises(InputError, match="IMG_001.JPG.*GimbalPitchDegree"):
        import_photos(tmp_path / "photos", small_site, tmp_path / "f", height_datum="ellipsoid")
    with pytest.raises(InputError, match="IMG_001.JPG.*RelativeAltitude"):  # EXIF has no relative altitude
        import_photos(tmp_path / "photos", small_site, tmp_path / "g", height_datum="relative-to-takeoff", assume_nadir=True)
    fl = load_flight(import_photos(tmp_path / "photos", small_site, tmp_path / "h", height_datum="ellipsoid", assume_nadir=True))
    assert len(fl.frames) == 2


def test_dji_calibrated_focal_length(tmp_path, small_site):
    """DJI enterprise XMP CalibratedFocalLength / CalibratedOpticalCenterX/Y (pixels) beat EXIF focal lengths."""
    _synthetic_photos(tmp_path / "photos", small_site, [0.0], -90.0)
    write_photo(tmp_path / "photos" / "IMG_000.JPG", np.zeros((48, 64, 3), np.uint8), lat=47.3769, lon=8.5417,
                absolute_altitude=540.0, relative_altitude=80.0, time=SIM_EPOCH, camera_ypr_deg=(0, -90, 0), camera=CAM,
                extra_xmp={"CalibratedFocalLength": "55.125", "CalibratedOpticalCenterX": "32.25", "CalibratedOpticalCenterY": "23.0"})
    fl = load_flight(import_photos(tmp_path / "photos", small_site, tmp_path / "f", height_datum="ellipsoid"))
    assert (fl.camera.fx, fl.camera.fy, fl.camera.cx, fl.camera.cy) == (55.125, 55.125, 32.25, 23.0)
    assert "CalibratedFocalLength" in fl.metadata["camera"]["source"]


@pytest.mark.slow
def test_run_on_a_flight_with_only_gnss(tmp_path, tiny_world):
    """``run`` takes its initial pose and ref-odom from gnss.csv when there is no gt.tum; no metrics then."""
    import json

    from aeromap_fg.pipeline.online import run_flight_online

    site, flight = tiny_world
    photos = write_photos(flight, tmp_path / "photos")
    out = import_photos(photos, site, tmp_path / "imported", height_datum="ellipsoid", calibration=photos / "calibration.yaml")
    (out / "gt.tum").unlink()
    run = run_flight_online(None, out, tmp_path / "run", estimator="ekf", frontend_overrides={"matcher": "sift"}, progress=False)
    info = json.loads((run / "run.json").read_text())
    assert info["gt"] is None and not (run / "metrics.json").exists()
    assert (run / "causal.tum").is_file()


def test_relative_to_an_explicit_takeoff_point(tmp_path, small_site):
    """RelativeAltitude 80 m above a take-off point where the DEM is 450 m: h = 530 m wherever the photo is."""
    from aeromap_fg.site import load_site

    _synthetic_photos(tmp_path / "photos", small_site, [0.0, 90.0, 180.0], -90.0)
    s = load_site(small_site)
    lat, lon, _ = s.frame.enu_to_wgs84(0.0, 0.0, 0.0)
    assert float(s.height(0.0, 0.0)) == pytest.approx(450.0, abs=1e-3)  # the fixture's plane at the origin
    fl = load_flight(import_photos(tmp_path / "photos", small_site, tmp_path / "f", height_datum="relative-to-takeoff",
                                   takeoff=(float(lat), float(lon))))  # fmt: skip
    np.testing.assert_allclose(fl.gt.poses[:, 2, 3], 530.0, atol=1e-3)
    assert fl.metadata["heights"]["takeoff"]["from"] == "--takeoff"
    # default take-off: below the first photo, where the slope puts the ground elsewhere
    first = load_flight(import_photos(tmp_path / "photos", small_site, tmp_path / "g", height_datum="relative-to-takeoff"))
    e0, n0 = first.gt.poses[0, 0, 3], first.gt.poses[0, 1, 3]
    np.testing.assert_allclose(first.gt.poses[:, 2, 3], 450.0 + 0.01 * e0 + 0.02 * n0 + 80.0, atol=1e-2)
