"""A wheel of the package carries its presets and runs the demo outside the source tree."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_installs_and_runs_the_demo_on_the_tiny_preset(tmp_path, tiny_world_seed0):
    dist = tmp_path / "dist"
    # built from a copy of what a source distribution holds, so no stale build/ of the checkout
    # leaks into the wheel; no build isolation and no dependencies: the build back end and the
    # dependencies are installed here, so the test needs no network and checks only the wheel
    src = tmp_path / "src"
    shutil.copytree(REPO / "aeromap_fg", src / "aeromap_fg", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(REPO / name, src / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(dist), str(src)],
                   check=True, capture_output=True)
    wheel = next(dist.glob("aeromap_fg-*.whl"))
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=False)
    python = env_dir / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", str(wheel)],
                   check=True, capture_output=True)
    work = tmp_path / "elsewhere"  # not the checkout: presets must come from the installed package
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run([str(python), "-c", "import aeromap_fg; print(aeromap_fg.__file__)"], cwd=work, env=env,
                           check=True, capture_output=True, text=True).stdout.strip()
    assert Path(where).is_relative_to(env_dir), where
    # the session's tiny world (seed 0, the demo's): the installed simulate stage reuses it only when
    # its marker's key, the hash of the tiny preset as the wheel loads it, matches the checkout's
    shutil.copytree(tiny_world_seed0[0] / "world", work / "demo" / "world")
    marker = work / "demo" / "world" / "simulation.json"
    marker_written = marker.stat().st_mtime_ns
    config = work / "demo_tiny.yaml"
    config.write_text("sim: tiny\nfrontend_overrides: {matcher: sift}\nevaluation: {lengths: [50, 100]}\n")
    run = subprocess.run([str(env_dir / "bin" / "aeromap-fg"), "demo", "--config", str(config), "--out", str(work / "demo")],
                         cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "report" in run.stdout and (work / "demo" / "report.md").is_file()
    assert marker.stat().st_mtime_ns == marker_written  # the world was reused, not simulated again
