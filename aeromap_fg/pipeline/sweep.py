"""Fan out (flight x estimator x seed x configuration) jobs to local processes or a Dask cluster.

A job names a function by import path (``"package.module:function"``) and carries JSON
parameters; the function is called as ``fn(params, out_dir) -> dict``.  Each job's result
lives in ``cache_dir/<key>/`` where the key hashes the function, the parameters and the
contents of every input file the parameters name (keys listed in ``inputs``).  A finished
job leaves ``result.json``, written last and atomically, so a re-run skips finished work
and an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import shutil
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from tqdm import tqdm

from aeromap_fg.errors import AeromapError, ConfigError
from aeromap_fg.pipeline.hashing import sha256_json, sha256_path

log = logging.getLogger(__name__)

RESULT_FILE = "result.json"


@dataclass(frozen=True)
class Job:
    """One unit of work: ``function(params, out_dir)``; ``inputs`` lists the params that are paths."""

    function: str
    params: dict[str, Any]
    inputs: tuple[str, ...] = ()
    label: str = ""

    def key(self) -> str:
        """Cache key: function, parameters and the content hash of each input path."""
        hashes = {}
        for name in self.inputs:
            value = self.params.get(name)
            if value is None:
                continue
            path = Path(value)
            if not path.exists():
                raise AeromapError(f"job {self.label or self.function}: input {name}={path} does not exist")
            hashes[name] = sha256_path(path)
        return sha256_json({"function": self.function, "params": self.params, "inputs": hashes})[:20]


@dataclass
class JobResult:
    """What a job returned (or why it failed) and where its files are."""

    job: Job
    key: str
    out_dir: Path
    result: dict[str, Any] | None = None
    error: str | None = None
    cached: bool = False
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass
class SweepSummary:
    results: list[JobResult] = field(default_factory=list)

    @property
    def n_cached(self) -> int:
        return sum(r.cached for r in self.results)

    @property
    def failures(self) -> list[JobResult]:
        return [r for r in self.results if not r.ok]


def resolve_function(path: str) -> Callable[[dict, Path], dict]:
    """Import ``package.module:function``."""
    module_name, _, attr = path.partition(":")
    if not attr:
        raise ConfigError(f"job function must be 'module:function', got {path!r}")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"cannot import job function {path!r}: {exc}") from None


def execute_job(job: Job, key: str, cache_dir: str) -> dict[str, Any]:
    """Run one job into ``cache_dir/key`` (runs in a worker process or a Dask worker)."""
    out_dir = Path(cache_dir) / key
    done = out_dir / RESULT_FILE
    if done.is_file():
        return {"result": json.loads(done.read_text()), "cached": True, "seconds": 0.0, "error": None}
    if out_dir.exists():
        shutil.rmtree(out_dir)  # a half-written job from an interrupted sweep
    out_dir.mkdir(parents=True)
    start = time.perf_counter()
    try:
        result = resolve_function(job.function)(dict(job.params), out_dir)
    except Exception as exc:  # a failed job is reported, the sweep goes on
        return {"result": None, "cached": False, "seconds": time.perf_counter() - start,
                "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"}
    seconds = time.perf_counter() - start
    record = {"job": {"function": job.function, "params": job.params, "label": job.label}, "seconds": seconds,
              "value": result}
    tmp = out_dir / (RESULT_FILE + ".tmp")
    tmp.write_text(json.dumps(record, indent=2, default=str))
    os.replace(tmp, done)
    return {"result": record, "cached": False, "seconds": seconds, "error": None}


def run_sweep(jobs: Iterable[Job], cache_dir: str | Path, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True) -> SweepSummary:
    """Run jobs, skipping cached ones; ``scheduler`` is a Dask scheduler address (else local processes)."""
    cache_dir = Path(cache_dir).resolve()
    cache_dir.mkdir(parents=True, exist_ok=True)
    jobs = list(jobs)
    keyed = [(job, job.key()) for job in jobs]
    summary = SweepSummary()
    pending = []
    for job, key in keyed:
        if (cache_dir / key / RESULT_FILE).is_file():
            record = json.loads((cache_dir / key / RESULT_FILE).read_text())
            summary.results.append(JobResult(job, key, cache_dir / key, record, cached=True))
        else:
            pending.append((job, key))
    bar = tqdm(total=len(keyed), initial=len(keyed) - len(pending), desc="sweep", unit="job", disable=not progress)

    def collect(job: Job, key: str, outcome: dict) -> None:
        summary.results.append(JobResult(job, key, cache_dir / key, outcome["result"], outcome["error"],
                                         outcome["cached"], outcome["seconds"]))
        if outcome["error"]:
            log.warning("job %s failed: %s", job.label or key, outcome["error"].splitlines()[0])
        bar.update(1)

    if pending:
        if scheduler:
            _run_dask(pending, cache_dir, scheduler, collect)
        else:
            _run_local(pending, cache_dir, workers, collect)
    bar.close()
    order = {key: i for i, (_, key) in enumerate(keyed)}
    summary.results.sort(key=lambda r: order[r.key])
    return summary


def _run_local(pending, cache_dir: Path, workers: int | None, collect) -> None:
    workers = workers or max(1, min(len(pending), os.cpu_count() or 1))
    if workers == 1:
        for job, key in pending:
            collect(job, key, execute_job(job, key, str(cache_dir)))
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(execute_job, job, key, str(cache_dir)): (job, key) for job, key in pending}
        for future in as_completed(futures):
            job, key = futures[future]
            collect(job, key, future.result())


def _run_dask(pending, cache_dir: Path, scheduler: str, collect) -> None:
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install 'aeromap-fg[distributed]'") from None
    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise AeromapError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        futures = {}
        for job, key in pending:
            # pure=False: the on-disk cache decides what is redone, not Dask's memoisation
            future = client.submit(execute_job, job, key, str(cache_dir), key=f"aeromap-{key}", pure=False)
            futures[future] = (job, key)
        for future in dask_completed(list(futures)):
            job, key = futures[future]
            collect(job, key, future.result())
    finally:
        client.close()
