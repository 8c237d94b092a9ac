"""``flight import video``: the simulator's vo stream as a video + DJI SRT, back to a flight directory."""

from __future__ import annotations

import re

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.flight import load_flight
from aeromap_fg.importers.calibration import write_opencv_yaml
from aeromap_fg.importers.video import import_video, parse_srt
from aeromap_fg.sim.photos import flight_truth, write_video

from .conftest import GEOID_N, rotation_error_deg


@pytest.fixture(scope="module")
def video(tmp_path_factory, tiny_world):
    _, flight = tiny_world
    d = tmp_path_factory.mktemp("video")
    v, s = write_video(flight, d / "DJI_0001.AVI", geoid_separation_m=GEOID_N)
    truth = flight_truth(flight, "vo")
    write_opencv_yaml(d / "cal.yaml", truth["flight"].camera)
    return v, s, d / "cal.yaml", truth


def test_video_round_trip(tmp_path, tiny_world, video):
    site, _ = tiny_world
    v, s, cal, truth = video
    sim = truth["flight"]
    fps = 1.0 / np.diff(truth["t"])[0]
    out = import_video(v, s, site, tmp_path / "flight", rate_hz=fps / 2, height_datum="orthometric",
                       geoid_separation_m=GEOID_N, calibration=cal, gimbal_offset_m=sim.camera.T_body_gimbal[:3, 3])  # fmt: skip
    fl = load_flight(out)
    n = len(truth["t"])
    assert len(fl.vo_frames) == n
    np.testing.assert_allclose([f.t for f in fl.vo_frames], truth["t"] - truth["t"][0], atol=1e-6)  # vo at the video rate
    np.testing.assert_allclose([f.t for f in fl.frames], (truth["t"] - truth["t"][0])[::2], atol=1e-6)
    np.testing.assert_array_equal(fl.camera.K, sim.camera.K)
    np.testing.assert_array_equal(fl.camera.dist, sim.camera.dist)
    # the GNSS antenna (body origin) within 0.1 m; the camera's attitude within 0.1 deg
    assert np.abs(fl.gt.poses[:, :3, 3] - truth["T_world_body"][:, :3, 3]).max() < 0.1
    R_wc = np.stack([T[:3, :3] @ fl.camera.T_body_camera(f.gimbal_rpy_deg)[:3, :3] for T, f in zip(fl.gt.poses, fl.vo_frames)])
    assert rotation_error_deg(R_wc, truth["T_world_camera"][:, :3, :3]).max() < 0.1
    assert fl.reference_source == "gnss"
    img = fl.read_image(fl.vo_frames[3])
    ref = sim.read_image(truth["frames"][3])
    assert img.shape == ref.shape and np.abs(img.astype(float) - ref).mean() < 12  # MJPG re-encoding only


def test_srt_fields(video):
    _, s, _, truth = video
    tel = parse_srt(s)
    np.testing.assert_allclose(tel["latitude"], truth["lat"], atol=1e-8)
    np.testing.assert_allclose(tel["abs_alt"], truth["h"] - GEOID_N, atol=1e-3)
    assert np.isfinite(tel["gb_pitch"]).all() and len(tel["start"]) == len(truth["t"])


def test_srt_out_of_step_is_refused(tmp_path, tiny_world, video):
    site, _ = tiny_world
    v, s, cal, _ = video
    blocks = s.read_text().split("\n\n")
    short = tmp_path / "short.SRT"
    short.write_text("\n\n".join(blocks[: len(blocks) // 2]))
    with pytest.raises(InputError) as err:
        import_video(v, short, site, tmp_path / "f", rate_hz=0.25, height_datum="ellipsoid", calibration=cal)
    msg = str(err.value)
    assert "short.SRT" in msg and "field time" in msg and "out of step" in msg and "\n" not in msg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.SRT"]  # refused before writing anything


def test_srt_out_of_step_via_cli_is_one_line(tmp_path, tiny_world, video, capsys):
    from aeromap_fg.cli import main

    site, _ = tiny_world
    v, s, cal, _ = video
    other = tmp_path / "other.SRT"
    blocks = s.read_text().split("\n\n")
    other.write_text("\n\n".join(blocks + [b.replace(b.split("\n")[0], str(int(b.split("\n")[0]) + len(blocks)), 1)
                                            .replace("00:00:", "00:01:") for b in blocks]))  # a longer flight's SRT
    rc = main(["flight", "import", "video", str(v), "--srt", str(other), "--rate", "0.25", "--site", str(site), "--out",
               str(tmp_path / "f"), "--height-datum", "ellipsoid", "--calibration", str(cal)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 1 and len(err.splitlines()) == 1 and "other.SRT" in err and "out of step" in err


def test_srt_without_gimbal_needs_assume_nadir(tmp_path, tiny_world, video):
    site, _ = tiny_world
    v, s, cal, truth = video
    plain = tmp_path / "plain.SRT"
    plain.write_text(re.sub(r" \[gb_yaw:[^\]]*\]", "", s.read_text()))
    with pytest.raises(InputError, match="plain.SRT.*gb_pitch"):
        import_video(v, plain, site, tmp_path / "f", rate_hz=0.25, height_datum="ellipsoid", calibration=cal)
    fl = load_flight(import_video(v, plain, site, tmp_path / "g", rate_hz=0.25, height_datum="relative-to-takeoff",
                                  calibration=cal, assume_nadir=True))  # fmt: skip
    axis = np.stack([T[:3, :3] @ fl.camera.T_body_camera(f.gimbal_rpy_deg)[:3, 2] for T, f in zip(fl.gt.poses, fl.vo_frames)])
    np.testing.assert_allclose(axis, np.tile([0, 0, -1.0], (len(axis), 1)), atol=1e-9)
    assert np.abs(fl.gt.poses[:, 2, 3] - truth["h"]).max() < 0.1  # relative-to-takeoff: the DEM under the first fix


def test_cli_video(tmp_path, tiny_world, video, capsys):
    from aeromap_fg.cli import main

    site, _ = tiny_world
    v, s, cal, _ = video
    rc = main(["flight", "import", "video", str(v), "--srt", str(s), "--rate", "0.25", "--site", str(site), "--out",
               str(tmp_path / "f"), "--height-datum", "orthometric", "--geoid-separation", str(GEOID_N), "--calibration", str(cal)])  # fmt: skip
    assert rc == 0 and "vo frames" in capsys.readouterr().out


@pytest.mark.slow
def test_localize_same_success_as_simulated_flight(tmp_path, tiny_world, tiny_localized, video):
    from aeromap_fg.stages.localize import localize_flight

    site_dir, flight = tiny_world
    _, _, cal, _ = video
    sim = load_flight(flight)
    # the video of the map-update frames themselves (the vo stream is rendered separately, with its own sensor noise),
    # lossless (MJPG's ~2 grey levels flip a frame the simulator's own images localize with 13 inliers): what is
    # compared is the importer, not a codec
    v, s = write_video(flight, tmp_path / "frames.AVI", stream="frames", geoid_separation_m=GEOID_N, codec="FFV1")
    fps = 1.0 / (sim.frames[1].t - sim.frames[0].t)
    imported = load_flight(import_video(v, s, site_dir, tmp_path / "f", rate_hz=fps, height_datum="orthometric",
                                        geoid_separation_m=GEOID_N, calibration=cal,
                                        gimbal_offset_m=sim.camera.T_body_gimbal[:3, 3]))  # fmt: skip
    # the map-update frames fall at the simulator's own frame times
    np.testing.assert_allclose([f.t for f in imported.frames], [f.t - sim.frames[0].t for f in sim.frames], atol=1e-6)
    site, config, a = tiny_localized  # the simulated flight, localized once for this and the photo test
    b = localize_flight(site, imported, config, seed=0, progress=False)
    assert sum(m.status == "ok" for m in a) >= len(a) // 2
    assert [m.status for m in b] == [m.status for m in a]


def test_cli_to_drone(tmp_path, tiny_world, capsys):
    from aeromap_fg.cli import main

    _, flight = tiny_world
    assert main(["flight", "to-drone", str(flight), "--photos", str(tmp_path / "p"), "--video", str(tmp_path / "v.AVI")]) == 0
    assert (tmp_path / "p" / "calibration.yaml").is_file() and len(list((tmp_path / "p").glob("*.JPG"))) == len(load_flight(flight).frames)
    assert (tmp_path / "v.SRT").is_file()
    assert main(["flight", "to-drone", str(flight)]) == 1


def test_parse_older_dji_srt(tmp_path):
    """Older DJI SRTs: one subtitle per second, ``GPS (lon, lat, alt)`` and a barometer height."""
    p = tmp_path / "old.SRT"
    p.write_text("1\n00:00:00,000 --> 00:00:01,000\nHOME(8.5417,47.3769) 2018.05.01 10:00:00\n"
                 "GPS(8.5420,47.3770,19) ISO:100 Shutter:60 EV: F-Num:2.2\n\n"
                 "2\n00:00:01,000 --> 00:00:02,000\nHOME(8.5417,47.3769) 2018.05.01 10:00:01\n"
                 "GPS(8.5421,47.3771,20) ISO:100 Shutter:60 EV: F-Num:2.2\n")  # fmt: skip
    tel = parse_srt(p)
    np.testing.assert_allclose(tel["latitude"], [47.3770, 47.3771])
    np.testing.assert_allclose(tel["longitude"], [8.5420, 8.5421])
    np.testing.assert_allclose(tel["altitude"], [19, 20])
    np.testing.assert_allclose(tel["end"], [1.0, 2.0])


def test_srt_without_positions_is_refused(tmp_path):
    p = tmp_path / "bad.SRT"
    p.write_text("1\n00:00:00,000 --> 00:00:01,000\n[iso: 100]\n")
    with pytest.raises(InputError, match="bad.SRT: subtitle 1: field latitude missing"):
        parse_srt(p)
    p.write_text("1\nnot a time\n[latitude: 1] [longitude: 2]\n")
    with pytest.raises(InputError, match="bad.SRT.*field time"):
        parse_srt(p)
