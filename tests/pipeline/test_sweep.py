"""The sweep runner: caching by content hash, resume after interruption, local and Dask execution."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from aeromap_fg.pipeline.sweep import RESULT_FILE, Job, run_sweep

CALLS = Path("calls.log")


def square_job(params: dict, out_dir: Path) -> dict:
    """A job that records each real execution in a log next to its input."""
    data = json.loads(Path(params["input"]).read_text())
    with Path(params["log"]).open("a") as fh:
        fh.write(f"{params['x']}\n")
    if params.get("fail"):
        raise RuntimeError("asked to fail")
    (out_dir / "out.txt").write_text(str(params["x"] ** 2 + data["offset"]))
    return {"value": params["x"] ** 2 + data["offset"]}


def _jobs(tmp_path: Path, xs, **extra) -> list[Job]:
    inp = tmp_path / "input.json"
    if not inp.exists():
        inp.write_text(json.dumps({"offset": 1}))
    return [Job("tests.pipeline.test_sweep:square_job", {"x": x, "input": str(inp), "log": str(tmp_path / "calls.log"), **extra},
                inputs=("input",), label=f"x={x}") for x in xs]


def _calls(tmp_path: Path) -> list[int]:
    log = tmp_path / "calls.log"
    return [int(v) for v in log.read_text().split()] if log.exists() else []


def test_cache_skips_finished_work_and_tracks_input_content(tmp_path):
    cache = tmp_path / "cache"
    summary = run_sweep(_jobs(tmp_path, [1, 2, 3]), cache, workers=1, progress=False)
    assert [r.result["value"]["value"] for r in summary.results] == [2, 5, 10]
    assert sorted(_calls(tmp_path)) == [1, 2, 3]
    again = run_sweep(_jobs(tmp_path, [1, 2, 3, 4]), cache, workers=1, progress=False)
    assert again.n_cached == 3
    assert sorted(_calls(tmp_path)) == [1, 2, 3, 4]
    # changing an input file's content invalidates every job that reads it
    (tmp_path / "input.json").write_text(json.dumps({"offset": 10}))
    changed = run_sweep(_jobs(tmp_path, [1]), cache, workers=1, progress=False)
    assert changed.n_cached == 0 and changed.results[0].result["value"]["value"] == 11


def test_interrupted_job_is_redone(tmp_path):
    cache = tmp_path / "cache"
    job = _jobs(tmp_path, [5])[0]
    half = cache / job.key()
    half.mkdir(parents=True)
    (half / "out.txt").write_text("partial")  # no result.json: the sweep died here
    summary = run_sweep([job], cache, workers=1, progress=False)
    assert not summary.results[0].cached
    assert (half / RESULT_FILE).is_file() and (half / "out.txt").read_text() == "26"


def test_failures_are_reported_not_cached(tmp_path):
    cache = tmp_path / "cache"
    summary = run_sweep(_jobs(tmp_path, [7], fail=True), cache, workers=1, progress=False)
    assert len(summary.failures) == 1 and "asked to fail" in summary.failures[0].error
    assert not (cache / summary.results[0].key / RESULT_FILE).exists()


def test_local_processes(tmp_path):
    summary = run_sweep(_jobs(tmp_path, [1, 2, 3, 4]), tmp_path / "cache", workers=2, progress=False)
    assert [r.result["value"]["value"] for r in summary.results] == [2, 5, 10, 17]


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed ([test] extra)")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        summary = run_sweep(_jobs(tmp_path, [2, 3, 4]), tmp_path / "cache", scheduler=cluster.scheduler_address, progress=False)
        assert [r.result["value"]["value"] for r in summary.results] == [5, 10, 17]
        again = run_sweep(_jobs(tmp_path, [2, 3, 4]), tmp_path / "cache", scheduler=cluster.scheduler_address, progress=False)
        assert again.n_cached == 3


def test_directory_hash_follows_content_and_is_memoised(tmp_path):
    from aeromap_fg.io.hashing import sha256_tree

    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "a.txt").write_text("one")
    first = sha256_tree(tmp_path / "d")
    assert sha256_tree(tmp_path / "d") == first
    (tmp_path / "d" / "a.txt").write_text("two")  # new size/mtime: hashed again
    assert sha256_tree(tmp_path / "d") != first


# ------------------------------------------------------------------ a cache that checks itself
def _entry(tmp_path: Path, x: int = 3):
    cache = tmp_path / "cache"
    job = _jobs(tmp_path, [x])[0]
    first = run_sweep([job], cache, workers=1, progress=False)
    assert not first.results[0].cached
    return cache, job, cache / job.key()


@pytest.mark.parametrize("damage, named", [
    (lambda d: (d / RESULT_FILE).write_text((d / RESULT_FILE).read_text()[:40]), "result.json cannot be read"),
    (lambda d: (d / RESULT_FILE).write_text("{}"), "result.json is incomplete"),
    (lambda d: (d / "out.txt").unlink(), "out.txt is missing"),
    (lambda d: (d / "out.txt").write_text("1"), "out.txt has 1 bytes, 2 were written"),
    (lambda d: (d / "out.txt").write_text("99"), "out.txt was modified"),
])
def test_damaged_cache_entry_is_named_and_recomputed(tmp_path, caplog, damage, named):
    cache, job, entry = _entry(tmp_path)
    record = json.loads((entry / RESULT_FILE).read_text())
    assert record["outputs"]["out.txt"]["size"] == 2 and len(record["outputs"]["out.txt"]["sha256"]) == 64
    damage(entry)
    with caplog.at_level("WARNING"):
        again = run_sweep([job], cache, workers=1, progress=False)
    r = again.results[0]
    assert not r.cached and r.ok and r.result["value"]["value"] == 10
    assert named in r.recomputed and named in caplog.text and job.label in caplog.text
    assert _calls(tmp_path) == [3, 3]  # really recomputed
    assert (entry / "out.txt").read_text() == "10"
    third = run_sweep([job], cache, workers=1, progress=False)  # and now sound again
    assert third.n_cached == 1 and _calls(tmp_path) == [3, 3]


def test_damaged_entry_is_recomputed_by_workers_too(tmp_path):
    cache, job, entry = _entry(tmp_path)
    (entry / "out.txt").write_text("77")
    jobs = [job] + _jobs(tmp_path, [4])
    again = run_sweep(jobs, cache, workers=2, progress=False)
    assert [r.cached for r in again.results] == [False, False]
    assert "modified" in again.results[0].recomputed and (entry / "out.txt").read_text() == "10"


def test_raise_failures_names_the_job(tmp_path):
    from aeromap_fg.errors import AeromapError

    summary = run_sweep(_jobs(tmp_path, [7], fail=True), tmp_path / "cache", workers=1, progress=False)
    with pytest.raises(AeromapError, match=r"1 job\(s\) failed; first: x=7: RuntimeError: asked to fail"):
        summary.raise_failures()


# ------------------------------------------------------------------ no orphan workers, prompt Ctrl-C
def sleep_job(params: dict, out_dir: Path) -> dict:
    """Record that the job started (with the worker's pid), then sleep."""
    import os
    import time

    # written aside and renamed: the test polls for the name and must never read a half-written file
    final = Path(params["dir"]) / f"started-{params['x']}"
    partial = final.with_name(f".partial-{params['x']}")
    partial.write_text(str(os.getpid()))
    os.replace(partial, final)
    time.sleep(params["sleep"])
    return {}


_SWEEP_SCRIPT = """
import signal
import sys
from pathlib import Path
# a shell started in the background (CI, this test's parent) may ignore SIGINT; a terminal does not
signal.signal(signal.SIGINT, signal.default_int_handler)
from aeromap_fg.pipeline.sweep import Job, run_sweep
d = Path(sys.argv[1])
jobs = [Job("tests.pipeline.test_sweep:sleep_job", {"x": x, "dir": str(d), "sleep": 60}, label=f"s{x}") for x in range(6)]
try:
    run_sweep(jobs, d / "cache", workers=2, progress=False)
except KeyboardInterrupt:
    sys.exit(130)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has stopped running; whoever adopted it reaps it


def _start_sweep(tmp_path: Path):
    import subprocess
    import sys
    import time

    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-c", _SWEEP_SCRIPT, str(tmp_path)], cwd=repo, start_new_session=True,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(list(tmp_path.glob("started-*"))) < 2:
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the sweep did not start two workers: {proc.stderr.read()}")
        time.sleep(0.1)
    pids = [int(p.read_text()) for p in tmp_path.glob("started-*")]
    return proc, pids


def _wait_gone(pids, seconds: float) -> list[int]:
    import time

    deadline = time.monotonic() + seconds
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_sigkill_of_the_parent_leaves_no_worker(tmp_path):
    import os
    import signal
    import time

    proc, pids = _start_sweep(tmp_path)
    assert proc.pid not in pids
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    left = _wait_gone(pids, 10)
    for pid in left:  # clean up before failing
        os.kill(pid, signal.SIGKILL)
    assert not left, f"workers {left} outlived their parent"
    time.sleep(1.0)
    assert len(list(tmp_path.glob("started-*"))) == 2, "a queued job started after the parent died"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
def test_ctrl_c_stops_the_sweep_and_its_workers_promptly(tmp_path):
    import os
    import signal
    import time

    import subprocess

    proc, pids = _start_sweep(tmp_path)
    start = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    try:
        rc = proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        for pid in pids:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        pytest.fail("the sweep did not stop within 20 s of Ctrl-C")
    seconds = time.monotonic() - start
    left = _wait_gone(pids, 5)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    stderr = proc.stderr.read()
    assert rc == 130 and seconds < 10, (rc, seconds, stderr)
    assert not left, f"workers {left} still running after Ctrl-C"
    assert "Traceback" not in stderr, stderr  # the workers got no SIGINT of their own


def test_spec_with_cached_measurements_names_a_missing_file(tmp_path):
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.pipeline.sweeps import load_sweep_spec

    csv = tmp_path / "m.csv"
    csv.write_text("t_capture\n")
    spec = tmp_path / "s.yaml"
    spec.write_text(f"flights: [f]\nmeasurements: {{f: {csv}}}\n")
    assert load_sweep_spec(spec).measurements == {"f": str(csv)}
    spec.write_text(f"flights: [f]\nmeasurements: {{f: {tmp_path / 'absent.csv'}}}\n")
    with pytest.raises(ConfigError, match="measurements.f"):
        load_sweep_spec(spec)


def test_cached_measurements_for_a_flight_the_sweep_does_not_have_are_refused(tmp_path, tiny_world_seed0):
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.pipeline.sweeps import load_sweep_spec, run_sweep_spec

    shutil.copytree(tiny_world_seed0[0] / "world", tmp_path / "out" / "world")  # the stage reuses it
    csv = tmp_path / "m.csv"
    csv.write_text("t_capture\n")
    spec = tmp_path / "s.yaml"
    spec.write_text(f"world: tiny\nmeasurements: {{tiny_flihgt: {csv}}}\n")  # misspelt
    with pytest.raises(ConfigError, match="no flight named tiny_flihgt; flights: tiny_flight"):
        run_sweep_spec(load_sweep_spec(spec), tmp_path / "out", workers=1, progress=False)
    assert not (tmp_path / "out" / "cache").exists()  # refused before any job ran


def test_spec_odometry_noise_model_is_checked(tmp_path):
    from aeromap_fg.errors import ConfigError
    from aeromap_fg.pipeline.sweeps import load_sweep_spec

    spec = tmp_path / "s.yaml"
    spec.write_text("world: tiny\n")
    assert load_sweep_spec(spec).odometry_noise_model == "density"
    spec.write_text("world: tiny\nodometry_noise_model: per_step\n")
    assert load_sweep_spec(spec).odometry_noise_model == "per_step"
    spec.write_text("world: tiny\nodometry_noise_model: per-step\n")
    with pytest.raises(ConfigError, match="noise_model must be one of density, per_step"):
        load_sweep_spec(spec)


def test_job_keys_follow_the_resolved_configs_not_only_preset_names(tmp_path):
    """The same preset name with other contents (an edited preset, a changed default) is another
    cache key: the paper and sweep jobs carry digests of the resolved configurations."""
    from aeromap_fg.pipeline.paper import resolved_configs

    front, back = tmp_path / "front.yaml", tmp_path / "back.yaml"
    front.write_text("matcher: sift\n")
    back.write_text("isam2: {causal_window_s: 60.0}\n")
    a = resolved_configs(frontend=str(front), backend=str(back))
    assert a == resolved_configs(frontend=str(front), backend=str(back))  # deterministic
    assert a == resolved_configs(frontend=str(front), frontend_overrides={"matcher": "sift"}, backend=str(back))
    front.write_text("matcher: sift\nmin_matches: 20\n")
    back.write_text("isam2: {causal_window_s: null}\n")
    b = resolved_configs(frontend=str(front), backend=str(back))
    assert a["frontend"] != b["frontend"] and a["backend"] != b["backend"]
    job = lambda r: Job("aeromap_fg.pipeline.paper:localize_job", {"frontend": str(front), "resolved": r})
    assert job(a).key() != job(b).key()
