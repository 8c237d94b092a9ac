"""Reliability (issue 14, items 4 and 5): no silent wrong value, and one bad frame is one bad row.

Each refusal exits 1 with one line on stderr naming the option (no traceback), through the CLI
and through the library entry point; each warning is on stderr and recorded in the output
(``stats.json`` / ``metrics.json`` ``warnings``). The zero-quaternion odometry case is in
``tests/test_reliability.py`` (``test_zero_quaternion_in_an_odometry_file_is_refused``).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
from aeromap_fg.cli import main
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.measurements import read_measurements, write_measurements
from aeromap_fg.io.trajectory import read_tum, write_tum
from tests.cli_checks import cli_fails, fuse_argv


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("values")
    gt = survey_flight(duration_s=20.0, rate_hz=10.0, leg_m=100.0, turn_radius_m=20.0)
    gt_path = write_tum(d / "gt.tum", gt.timestamps, gt.poses)
    meas = simulate_measurements(gt, sigma_pos_m=3.0, sigma_rot_deg=1.0, delay_s=0.2, seed=1, start_s=0.5)
    m_path = write_measurements(d / "m.csv", meas)
    # the same measurements 1000 s later: none inside the odometry span (another flight, a clock offset)
    late = [replace(m, t_capture=m.t_capture + 1000.0, t_arrival=m.arrival + 1000.0) for m in meas]
    late_path = write_measurements(d / "late.csv", late)
    # a gate no measurement passes and no re-acquisition: every measurement is refused
    (d / "shut.yaml").write_text("gate: {chi2: 1.0e-9}\nreacquire: {enabled: false}\n")
    return {"dir": d, "gt": gt_path, "m": m_path, "late": late_path, "shut": d / "shut.yaml"}


# ---------------------------------------------------------------- 4. options that gave a silent wrong value
@pytest.mark.parametrize("lag", ["nan", "inf", "-inf"])
def test_a_non_finite_lag_is_refused(inputs, capsys, tmp_path, lag):
    cli_fails(capsys, fuse_argv(inputs, tmp_path / "run", f"--lag={lag}"), "--lag", "finite")
    assert not (tmp_path / "run").exists()
    from aeromap_fg.backend.config import load_backend_config

    with pytest.raises(ConfigError, match="lag_s"):  # library callers too
        load_backend_config(None, {"fixed_lag": {"lag_s": float(lag)}})


def test_nan_anywhere_in_the_backend_config_is_refused_by_name():
    from aeromap_fg.backend.config import as_config, load_backend_config

    with pytest.raises(ConfigError, match=r"gate\.chi2 must be a number, not nan"):
        load_backend_config(None, {"gate": {"chi2": float("nan")}})
    with pytest.raises(ConfigError, match=r"measurement\.cov_scale"):
        as_config({"measurement": {"cov_scale": float("nan")}})
    assert load_backend_config(None, {"fixed_lag": {"lag_s": 2.5}}).fixed_lag.lag_s == 2.5


@pytest.mark.parametrize("flag,value,match", [
    ("--prior-sigma", "nan", "--prior-sigma"), ("--prior-sigma", "inf", "--prior-sigma"),
    ("--heading-sigma", "nan", "--heading-sigma"), ("--prior-sigma", "-1", "--prior-sigma"),
    ("--limit", "-1", "--limit"), ("--limit", "0", "--limit"), ("--every", "0", "--every"), ("--every", "-2", "--every"),
])
def test_localize_refuses_bad_options_before_reading_the_flight(capsys, tmp_path, flag, value, match):
    # the flight does not exist: the option is checked first, so its error is the one reported
    cli_fails(capsys, ["localize", "--flight", str(tmp_path / "no-flight"), f"{flag}={value}", "--out", str(tmp_path / "m.csv")],
           match)
    assert not (tmp_path / "m.csv").exists()


def test_localize_flight_refuses_bad_options_for_library_callers():
    from aeromap_fg.stages.localize import localize_flight

    for kwargs in ({"prior_sigma_m": float("nan")}, {"heading_sigma_deg": float("nan")}, {"limit": -1}, {"every": 0}):
        with pytest.raises(InputError):
            localize_flight(None, None, **kwargs)  # refused before the site or the flight is touched


# ---------------------------------------------------------------- 4. fuse with nothing to fuse warns
def _stats(out: Path) -> dict:
    return json.loads((out / "stats.json").read_text())


def test_fuse_records_no_warning_when_measurements_are_used(inputs, capsys, tmp_path):
    assert main(fuse_argv(inputs, tmp_path / "run")) == 0
    assert "WARNING" not in capsys.readouterr().err
    stats = _stats(tmp_path / "run")
    assert stats["warnings"] == [] and stats["updates"]["accepted"]


def test_fuse_warns_when_no_measurement_is_inside_the_odometry_span(inputs, capsys, tmp_path, caplog):
    with caplog.at_level("WARNING"):
        assert main(fuse_argv(inputs, tmp_path / "run", measurements="late")) == 0
    assert any("no measurement inside the odometry span" in r.getMessage() and str(inputs["late"]) in r.getMessage()
               for r in caplog.records)
    (warning,) = _stats(tmp_path / "run")["warnings"]
    assert "no measurement inside the odometry span 0.000..20.000 s" in warning and "odometry only" in warning


def test_fuse_warns_when_no_measurement_is_accepted(inputs, capsys, tmp_path, caplog):
    with caplog.at_level("WARNING"):
        assert main(fuse_argv(inputs, tmp_path / "run", "--config", str(inputs["shut"]))) == 0
    assert any("was accepted" in r.getMessage() for r in caplog.records)
    stats = _stats(tmp_path / "run")
    (warning,) = stats["warnings"]
    assert stats["updates"]["accepted"] == [] and f"{len(stats['updates']['rejected'])} rejected" in warning


def test_fuse_warns_when_the_file_has_no_successful_row(inputs, tmp_path):
    from aeromap_fg.stages import fuse, odometry

    failed = [replace(m, status="too_few_matches") for m in read_measurements(inputs["m"])]
    path = write_measurements(tmp_path / "failed.csv", failed)
    steps = odometry.open_source("ref-odom", gt=inputs["gt"], seed=0).steps()
    out = fuse.main("ekf", path, steps, tmp_path / "run", gt_path=inputs["gt"])
    assert "no successful" in " ".join(_stats(out)["warnings"])
    out = fuse.main("ekf", None, steps, tmp_path / "odom-only", gt_path=inputs["gt"])
    assert _stats(out)["warnings"] == []  # no measurements asked for: an odometry-only baseline, nothing to report


# ---------------------------------------------------------------- 4. evaluate on a sliver of the reference
def test_evaluate_warns_and_records_the_coverage_of_a_partial_estimate(inputs, capsys, tmp_path, caplog):
    gt = read_tum(inputs["gt"])
    one = write_tum(tmp_path / "one.tum", gt.timestamps[100:101], gt.poses[100:101])
    third = write_tum(tmp_path / "third.tum", gt.timestamps[:67], gt.poses[:67])
    with caplog.at_level("WARNING"):
        assert main(["evaluate", "--gt", str(inputs["gt"]), "--est", f"one={one}", f"third={third}",
                     f"all={inputs['gt']}", "--no-plots", "--out", str(tmp_path / "ev")]) == 0
    methods = json.loads((tmp_path / "ev" / "metrics.json").read_text())["methods"]
    assert methods["one"]["success_rate"] == 1.0  # what it reported before, alone
    assert methods["one"]["coverage"] == 0.0 and "covers 0.0 %" in methods["one"]["warnings"][0]
    assert methods["third"]["coverage"] == pytest.approx(6.6 / 20.0) and len(methods["third"]["warnings"]) == 1
    assert methods["all"]["coverage"] == 1.0 and methods["all"]["warnings"] == []
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any(w.startswith("one: covers") for w in warned) and not any(w.startswith("all:") for w in warned)


def test_coverage_is_the_associated_span_over_the_reference_span():
    from aeromap_fg.evaluation.evaluator import MIN_COVERAGE, coverage

    t = np.arange(0.0, 10.5, 0.5)
    assert coverage(t, np.array([0, 20])) == 1.0
    assert coverage(t, np.array([4, 5, 6])) == pytest.approx(0.1)
    assert coverage(np.array([3.0]), np.array([0])) == 1.0
    assert 0 < MIN_COVERAGE < 1


# ---------------------------------------------------------------- 4. site build --origin far from the layers
def _site(rasters, out, *extra: str) -> list[str]:
    return ["site", "build", "--satellite", str(rasters / "sat.tif"), "--dem", str(rasters / "dem.tif"),
            "--gsd", "4", "--out", str(out), *extra]


def test_site_build_refuses_an_origin_far_from_the_layers(rasters, capsys, tmp_path):
    # swapped LAT LON, and a mistyped latitude ~55 km north
    cli_fails(capsys, _site(rasters, tmp_path / "s", "--origin", "8.0", "47.0"), "--origin")
    err = cli_fails(capsys, _site(rasters, tmp_path / "s", "--origin", "47.5", "8.0"), "--origin 47.5 8", "more than 10 km")
    assert 50 < float(err.split(" is ")[1].split(" km")[0]) < 60
    assert not (tmp_path / "s").exists()
    # an origin off the map but near it (a take-off point 2 km away) is a legitimate choice
    assert main(_site(rasters, tmp_path / "near", "--origin", "47.018", "8.0")) == 0
    assert main(_site(rasters, tmp_path / "inside", "--origin", "47.0001", "8.0001")) == 0


# ---------------------------------------------------------------- 5. one bad frame is one bad row
@pytest.fixture(scope="module")
def tiny_flight(tiny_simulation, tmp_path_factory):
    """The simulator's tiny flight with frame 1 a JPEG cut in half and frame 2 not an image at all."""
    import shutil

    from aeromap_fg.flight import load_flight

    out = tmp_path_factory.mktemp("tiny") / "world"
    shutil.copytree(tiny_simulation, out)  # the session's simulation stays intact for other tests
    flight_dir = next((out / "flights").iterdir())
    flight = load_flight(flight_dir)
    cut, junk = flight.frames[1].image_path, flight.frames[2].image_path
    data = cut.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    junk.write_bytes(b"\x00\x01not a jpeg" * 10)
    return flight_dir


def test_a_truncated_jpeg_is_detected_where_opencv_decodes_it_silently(tiny_flight, tmp_path):
    import cv2

    from aeromap_fg.flight import UnreadableImage, load_flight, read_rgb_image

    flight = load_flight(tiny_flight)
    cut = flight.frames[1].image_path
    assert cv2.imread(str(cut)) is not None  # OpenCV alone returns a half-grey image
    with pytest.raises(UnreadableImage, match=f"{cut}.*truncated JPEG"):
        flight.read_image(flight.frames[1])
    with pytest.raises(UnreadableImage, match="not a decodable image"):
        flight.read_image(flight.frames[2])
    with pytest.raises(UnreadableImage, match="empty file"):
        (tmp_path / "empty.jpg").write_bytes(b"")
        read_rgb_image(tmp_path / "empty.jpg")
    good = flight.frames[0].image_path
    extra = tmp_path / "extra.jpg"  # bytes after the end-of-image marker (some cameras append data): still readable
    extra.write_bytes(good.read_bytes() + b"trailer")
    assert np.array_equal(read_rgb_image(extra), flight.read_image(flight.frames[0]))
    assert flight.read_image(flight.frames[0]).shape[2] == 3


def _statuses(rows) -> list[str]:
    return [r.status for r in rows]


def test_localize_marks_unreadable_frames_and_goes_on(tiny_flight, capsys, tmp_path, caplog):
    from aeromap_fg.flight import load_flight

    out = tmp_path / "m.csv"
    with caplog.at_level("WARNING"):
        assert main(["localize", "--flight", str(tiny_flight), "--matcher", "sift", "--limit", "5", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    rows = read_measurements(out, include_failed=True)
    frames = load_flight(tiny_flight).frames[:5]
    assert [r.t_capture for r in rows] == [f.t for f in frames]  # every timestamp kept, in order
    assert _statuses(rows)[1:3] == ["unreadable_image", "unreadable_image"]
    assert _statuses(rows).count("ok") >= 2  # the frames after the bad ones were localized
    assert np.isnan(rows[1].T_world_body).all()
    assert "unreadable_image: 2" in captured.out
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]  # stderr outside pytest
    assert any("truncated JPEG" in w and str(frames[1].image_path) in w and "t=4.0" in w for w in warned), warned


def test_run_marks_unreadable_frames_and_goes_on(tiny_flight, capsys, tmp_path):
    from aeromap_fg.flight import load_flight

    out = tmp_path / "online"
    assert main(["run", "--flight", str(tiny_flight), "--matcher", "sift", "--out", str(out)]) == 0
    rows = read_measurements(out / "measurements.csv", include_failed=True)
    frames = load_flight(tiny_flight).frames
    assert [r.t_capture for r in rows] == [f.t for f in frames]
    assert _statuses(rows)[1:3] == ["unreadable_image", "unreadable_image"]
    assert _statuses(rows)[0] == "ok" and "ok" in _statuses(rows)[3:]
    assert (out / "causal.tum").is_file()


def test_run_refuses_every_zero_and_a_nan_lag(tiny_flight, capsys, tmp_path):
    cli_fails(capsys, ["run", "--flight", str(tiny_flight), "--every", "0", "--out", str(tmp_path / "a")], "every")
    cli_fails(capsys, ["run", "--flight", str(tiny_flight), "--lag", "nan", "--out", str(tmp_path / "b")], "--lag")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_the_status_enum_has_unreadable_image():
    from aeromap_fg.types import Status

    assert Status.UNREADABLE_IMAGE == "unreadable_image"
