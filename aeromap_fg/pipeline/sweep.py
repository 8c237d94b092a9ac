"""Fan out (flight x estimator x seed x configuration) jobs to local processes or a Dask cluster.

A job names a function by import path (``"package.module:function"``) and carries JSON
parameters; the function is called as ``fn(params, out_dir) -> dict``.  Each job's result
lives in ``cache_dir/<key>/`` where the key hashes the function, the parameters and the
contents of every input file the parameters name (keys listed in ``inputs``).  A finished
job leaves ``result.json``, written last and atomically, so a re-run skips finished work
and an interrupted sweep resumes where it stopped.

The cache checks itself: ``result.json`` records the size and SHA-256 of every file the
job wrote, and an entry is reused only when ``result.json`` parses and every file is
there with its recorded hash. A missing, truncated or edited entry is named in a warning
and recomputed (docs/formats.md, "Sweep cache").

Local workers run in their own process group (Ctrl-C reaches only the parent, which stops
them at once) and die with the parent (``PR_SET_PDEATHSIG`` on Linux, and a watch on the
parent's pid elsewhere), so a killed sweep leaves no worker running its queued jobs.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from tqdm import tqdm

from aeromap_fg.errors import AeromapError, ConfigError
from aeromap_fg.io.hashing import sha256_file, sha256_json, sha256_path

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
    recomputed: str | None = None  # why a cache entry was found damaged and redone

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

    def raise_failures(self) -> None:
        """Raise AeromapError naming the first failed job (and how many failed), if any did."""
        if self.failures:
            first = self.failures[0]
            raise AeromapError(f"{len(self.failures)} job(s) failed; first: {first.job.label or first.key}: "
                               f"{first.error.splitlines()[0]}")


def output_hashes(out_dir: Path) -> dict[str, dict[str, Any]]:
    """``{relative path: {"size", "sha256"}}`` of every file a job wrote (``result.json`` aside)."""
    files = {}
    for f in sorted(p for p in out_dir.rglob("*") if p.is_file()):
        rel = f.relative_to(out_dir).as_posix()
        if rel in (RESULT_FILE, RESULT_FILE + ".tmp"):
            continue
        files[rel] = {"size": f.stat().st_size, "sha256": sha256_file(f)}
    return files


def check_entry(out_dir: Path) -> tuple[dict | None, str | None]:
    """(the cached record, None) for a sound entry; (None, why) for a damaged one; (None, None) when absent."""
    done = out_dir / RESULT_FILE
    if not done.exists():
        return None, None
    try:
        record = json.loads(done.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"{RESULT_FILE} cannot be read ({type(exc).__name__}: {exc})"
    if not isinstance(record, dict) or "value" not in record or not isinstance(record.get("outputs"), dict):
        return None, f"{RESULT_FILE} is incomplete (no value or no output hashes)"
    for rel, entry in record["outputs"].items():
        f = out_dir / rel
        if not isinstance(entry, dict) or "sha256" not in entry or "size" not in entry:
            return None, f"{RESULT_FILE} has a malformed hash entry for {rel}"
        if not f.is_file():
            return None, f"{rel} is missing"
        size = f.stat().st_size
        if size != entry["size"]:
            return None, f"{rel} has {size} bytes, {entry['size']} were written (truncated or edited)"
        if sha256_file(f) != entry["sha256"]:
            return None, f"{rel} was modified after the job wrote it (hash differs)"
    return record, None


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
    record, problem = check_entry(out_dir)
    if record is not None:
        return {"result": record, "cached": True, "seconds": 0.0, "error": None, "recomputed": None}
    if out_dir.exists():
        shutil.rmtree(out_dir)  # a half-written or damaged job
    out_dir.mkdir(parents=True)
    start = time.perf_counter()
    try:
        result = resolve_function(job.function)(dict(job.params), out_dir)
    except Exception as exc:  # a failed job is reported, the sweep goes on
        return {"result": None, "cached": False, "seconds": time.perf_counter() - start, "recomputed": problem,
                "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"}
    seconds = time.perf_counter() - start
    record = {"job": {"function": job.function, "params": job.params, "label": job.label}, "seconds": seconds,
              "value": result, "outputs": output_hashes(out_dir)}
    tmp = out_dir / (RESULT_FILE + ".tmp")
    tmp.write_text(json.dumps(record, indent=2, default=str))
    os.replace(tmp, out_dir / RESULT_FILE)
    return {"result": record, "cached": False, "seconds": seconds, "error": None, "recomputed": problem}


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
        record, problem = check_entry(cache_dir / key)
        if record is not None:
            summary.results.append(JobResult(job, key, cache_dir / key, record, cached=True))
            continue
        if problem:
            log.warning("cache entry of job %s (%s) is damaged: %s; recomputing it", job.label or key,
                        cache_dir / key, problem)
        pending.append((job, key))
    bar = tqdm(total=len(keyed), initial=len(keyed) - len(pending), desc="sweep", unit="job", disable=not progress)

    def collect(job: Job, key: str, outcome: dict) -> None:
        summary.results.append(JobResult(job, key, cache_dir / key, outcome["result"], outcome["error"],
                                         outcome["cached"], outcome["seconds"], outcome.get("recomputed")))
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


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: own process group (no terminal Ctrl-C), and exit when the parent dies."""
    os.setpgrp()  # the parent alone gets SIGINT and stops the workers; none prints its own traceback
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            PR_SET_PDEATHSIG = 1
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no libc prctl: the watch below still works
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:
        # PDEATHSIG fires when the parent *thread* that forked us exits; the pid watch covers
        # platforms without prctl and any fork from another thread
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel queued jobs and kill the running ones now (Ctrl-C, or the parent failing)."""
    # the executor keeps its processes in a private dict (3.14 adds kill_workers()); take them
    # before shutdown(), which forgets them
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=5)


def _run_local(pending, cache_dir: Path, workers: int | None, collect) -> None:
    workers = workers or max(1, min(len(pending), os.cpu_count() or 1))
    if workers == 1:
        for job, key in pending:
            collect(job, key, execute_job(job, key, str(cache_dir)))
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_die_with_parent, initargs=(os.getpid(),))
    try:
        futures = {pool.submit(execute_job, job, key, str(cache_dir)): (job, key) for job, key in pending}
        for future in as_completed(futures):
            job, key = futures[future]
            collect(job, key, future.result())
    except BrokenProcessPool:
        _stop_pool(pool)
        raise AeromapError("a sweep worker process died (killed by the OS, out of memory?); "
                           "finished jobs are cached, run the sweep again to resume") from None
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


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
