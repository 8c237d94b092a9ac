"""The sweep runner: caching by content hash, resume after interruption, local and Dask execution."""

from __future__ import annotations

import json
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
    from aeromap_fg.pipeline.hashing import sha256_tree

    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "a.txt").write_text("one")
    first = sha256_tree(tmp_path / "d")
    assert sha256_tree(tmp_path / "d") == first
    (tmp_path / "d" / "a.txt").write_text("two")  # new size/mtime: hashed again
    assert sha256_tree(tmp_path / "d") != first
