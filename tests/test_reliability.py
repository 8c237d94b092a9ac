"""Reliability as a new user meets it (issue 14): OS errors are one line, output directories are
atomic, exclusive and fresh, no input gives a traceback or a silent wrong value.

Every CLI case runs ``aeromap_fg.cli.main`` and checks: exit status 1, one line on stderr, no
traceback, the offending file named. Root ignores permission bits, so an unwritable place is
``/proc`` (nobody may create files there) and a full disk is a monkeypatched write.
"""

from __future__ import annotations

import errno
import json
import pathlib
from pathlib import Path

import numpy as np
import pytest

from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
from aeromap_fg.cli import main
from aeromap_fg.errors import InputError
from aeromap_fg.io.measurements import write_measurements
from aeromap_fg.io.outdir import atomic_output_dir, output_lock
from aeromap_fg.io.trajectory import write_tum
from tests.cli_checks import cli_fails, fuse_argv

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)) * 4


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    gt = survey_flight(duration_s=20.0, rate_hz=10.0, leg_m=100.0, turn_radius_m=20.0)
    gt_path = write_tum(d / "gt.tum", gt.timestamps, gt.poses)
    meas = simulate_measurements(gt, sigma_pos_m=3.0, sigma_rot_deg=1.0, delay_s=0.2, seed=1, start_s=0.5)
    m_path = write_measurements(d / "m.csv", meas)
    (d / "binary.png").write_bytes(BINARY)
    (d / "latin1.tum").write_bytes("0 1 2 3 0 0 0 1 # caf\xe9\n".encode("latin-1"))
    return {"dir": d, "gt": gt_path, "m": m_path, "bin": d / "binary.png", "latin1": d / "latin1.tum"}


# ---------------------------------------------------------------- 1. OS errors are one line
def test_binary_or_undecodable_inputs_name_the_file(inputs, capsys, tmp_path):
    b, gt, m = str(inputs["bin"]), str(inputs["gt"]), str(inputs["m"])
    out = str(tmp_path / "run")
    cli_fails(capsys, ["fuse", "--odometry", "ref-odom", "--gt", gt, "--measurements", b, "--estimator", "ekf",
                    "--out", out], b, "binary")
    cli_fails(capsys, ["fuse", "--odometry", "ref-odom", "--gt", b, "--measurements", m, "--estimator", "ekf",
                    "--out", out], b, "binary")
    cli_fails(capsys, ["fuse", "--odometry", "file", "--odom", b, "--measurements", m, "--estimator", "ekf",
                    "--out", out], b, "binary")
    cli_fails(capsys, ["evaluate", "--gt", gt, "--est", f"x={b}", "--out", str(tmp_path / "ev")], b, "binary")
    cli_fails(capsys, ["evaluate", "--gt", b, "--est", f"x={gt}", "--format", "kitti", "--out", str(tmp_path / "ev")],
           b, "binary")
    latin1 = str(inputs["latin1"])
    cli_fails(capsys, ["fuse", "--odometry", "ref-odom", "--gt", latin1, "--measurements", m, "--estimator", "ekf",
                    "--out", out], f"{latin1}:1", "not UTF-8")
    cli_fails(capsys, ["fuse", "--odometry", "ref-odom", "--gt", gt, "--measurements", str(inputs["dir"]),
                    "--estimator", "ekf", "--out", out], str(inputs["dir"]), "is a directory")
    assert not (tmp_path / "run").exists()  # nothing written for a refused input


def test_zero_quaternion_in_an_odometry_file_is_refused(inputs, capsys, tmp_path):
    odom = tmp_path / "odom.tum"
    odom.write_text("0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 0\n0.2 2 0 0 0 0 0 1\n")
    cli_fails(capsys, ["fuse", "--odometry", "file", "--odom", str(odom), "--measurements", str(inputs["m"]),
                    "--estimator", "ekf", "--out", str(tmp_path / "run")], f"{odom}:2", "zero quaternion")


def test_unwritable_outputs_are_one_line(inputs, capsys, tmp_path):
    cli_fails(capsys, fuse_argv(inputs, "/proc/aeromap-nowhere/run"), "/proc/aeromap-nowhere")
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    cli_fails(capsys, fuse_argv(inputs, a_file), str(a_file), "not a directory")
    cli_fails(capsys, fuse_argv(inputs, a_file / "run"), str(a_file), "is a file")
    cli_fails(capsys, ["evaluate", "--gt", str(inputs["gt"]), "--est", f"x={inputs['gt']}", "--no-plots",
                    "--out", "/proc/aeromap-nowhere/ev"], "/proc/aeromap-nowhere")
    cli_fails(capsys, ["odometry", "ref-odom", "--gt", str(inputs["gt"]), "--out", "/proc/aeromap-nowhere/odom.tum"],
           "/proc/aeromap-nowhere")


def test_the_cli_turns_any_oserror_into_one_line(monkeypatch, capsys, tmp_path):
    import aeromap_fg.cli.sweep as sweep_cli

    def broken(args):
        raise PermissionError(errno.EACCES, "Permission denied", "/srv/somewhere/cache")

    monkeypatch.setattr(sweep_cli, "run", broken)
    cli_fails(capsys, ["sweep", "--spec", "x.yaml", "--out", str(tmp_path)], "/srv/somewhere/cache", "Permission denied")


def _full_disk_on(monkeypatch, name: str) -> None:
    real = pathlib.Path.write_text

    def write_text(self, *args, **kwargs):
        if self.name == name:
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "write_text", write_text)


def test_full_disk_leaves_the_previous_run_intact(inputs, capsys, tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert main(fuse_argv(inputs, out)) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    _full_disk_on(monkeypatch, "run.json")
    cli_fails(capsys, fuse_argv(inputs, out, "--estimator", "isam2", "--force"), str(out / "run.json"), "No space left")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary directory, no lock left


# ---------------------------------------------------------------- 2. atomic, exclusive, fresh
def test_a_rerun_is_refused_without_force_and_replaces_everything_with_it(inputs, capsys, tmp_path):
    out = tmp_path / "run"
    assert main(fuse_argv(inputs, out, "--estimator", "isam2")) == 0
    assert (out / "smoothed_cov.csv").is_file()
    (out / "stale.txt").write_text("from an older run")
    cli_fails(capsys, fuse_argv(inputs, out), str(out), "not empty", "--force")
    assert json.loads((out / "run.json").read_text())["estimator"] == "isam2"  # untouched
    assert main(fuse_argv(inputs, out, "--force")) == 0
    assert json.loads((out / "run.json").read_text())["estimator"] == "ekf"
    assert not (out / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_concurrent_writer_is_refused(inputs, capsys, tmp_path):
    out = tmp_path / "run"
    with output_lock(out):
        cli_fails(capsys, fuse_argv(inputs, out), str(out), "another process")
    assert not out.exists()
    assert main(fuse_argv(inputs, out)) == 0  # the lock went with its holder


def test_evaluate_replaces_its_output_as_a_whole(inputs, capsys, tmp_path):
    runs = tmp_path / "runs"
    assert main(fuse_argv(inputs, runs / "ekf")) == 0
    ev = tmp_path / "ev"
    ev.mkdir()
    (ev / "rpe_vs_length.png").write_bytes(b"an old figure")
    cli_fails(capsys, ["evaluate", "--runs", str(runs), "--no-plots", "--out", str(ev)], str(ev), "--force")
    assert main(["evaluate", "--runs", str(runs), "--no-plots", "--force", "--out", str(ev)]) == 0
    assert (ev / "metrics.json").is_file() and not (ev / "rpe_vs_length.png").exists()


def test_atomic_output_dir_keeps_the_target_on_any_failure(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.txt").write_text("old")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_output_dir(target, force=True) as tmp:
                (tmp / "new.txt").write_text("half")
                raise exc
        assert [p.name for p in target.iterdir()] == ["old.txt"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    with pytest.raises(InputError, match=r"cannot write .*out/deep/x\.txt: No space left"):
        with atomic_output_dir(target, force=True) as tmp:
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp / "deep" / "x.txt"))
    with atomic_output_dir(target, force=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert [p.name for p in target.iterdir()] == ["new.txt"]


# ---------------------------------------------------------------- site build
def _site(rasters, out, *extra: str) -> list[str]:
    return ["site", "build", "--satellite", str(rasters / "sat.tif"), "--dem", str(rasters / "dem.tif"),
            "--out", str(out), *extra]


def test_site_build_sizes_the_grid_before_allocating_it(rasters, capsys, tmp_path):
    err = cli_fails(capsys, _site(rasters, tmp_path / "s", "--gsd", "0.001"), "GiB", "px at 0.001 m", "--gsd")
    need = float(err.split("about ")[1].split(" GiB")[0].replace(",", ""))
    assert need > 300  # ~1.5e10 pixels: the figure has the real order of magnitude
    err = cli_fails(capsys, _site(rasters, tmp_path / "s", "--gsd", "1000"), "less than 2 x 2 pixels of 1000 m")
    assert "do not overlap" not in err
    assert not (tmp_path / "s").exists()


def test_site_build_is_atomic_and_refuses_a_non_empty_out(rasters, capsys, tmp_path, monkeypatch):
    out = tmp_path / "site"
    assert main(_site(rasters, out, "--gsd", "2")) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    cli_fails(capsys, _site(rasters, out, "--gsd", "4"), str(out), "--force")
    import aeromap_fg.site.build as build

    real_write_site = build.write_site

    def write_then_fill_the_disk(out_dir, **kwargs):  # the layers are written, then the disk is full
        real_write_site(out_dir, **kwargs)
        raise OSError(errno.ENOSPC, "No space left on device", str(Path(out_dir) / "site.yaml"))

    monkeypatch.setattr(build, "write_site", write_then_fill_the_disk)
    cli_fails(capsys, _site(rasters, out, "--gsd", "4", "--force"), str(out), "No space left")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the previous site survives
    monkeypatch.undo()
    assert main(_site(rasters, out, "--gsd", "4", "--force")) == 0
    from aeromap_fg.site import load_site

    assert load_site(out).grid.gsd_m == 4.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]
    cli_fails(capsys, _site(rasters, "/proc/aeromap-nowhere/site", "--gsd", "4"), "/proc/aeromap-nowhere")
    cli_fails(capsys, ["site", "build", "--satellite", str(tmp_path / "site" / "site.yaml"), "--dem",
                    str(rasters / "dem.tif"), "--out", str(tmp_path / "s2")], "site.yaml", "not a readable raster")



def test_leftovers_of_a_killed_writer_are_cleared_by_the_next(tmp_path):
    for name in (".out.tmp-dead1", ".out.old-dead2", ".other.tmp-live"):
        (tmp_path / name).mkdir()
    with atomic_output_dir(tmp_path / "out") as tmp:
        (tmp / "a.txt").write_text("a")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.tmp-live", "out"]


def test_run_refuses_a_non_empty_out_before_any_work(capsys, tmp_path):
    out = tmp_path / "online"
    out.mkdir()
    (out / "causal.tum").write_text("0 0 0 0 0 0 0 1\n")
    # the flight does not even exist: the output is checked first, before minutes of localization
    cli_fails(capsys, ["run", "--flight", str(tmp_path / "no-flight"), "--out", str(out)], str(out), "not empty", "--force")
    cli_fails(capsys, ["run", "--flight", str(tmp_path / "no-flight"), "--out", str(out), "--force"], "no-flight")
    assert [p.name for p in out.iterdir()] == ["causal.tum"]
