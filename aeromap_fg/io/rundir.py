"""Run directories: everything one estimator run produced, with what made it (docs/formats.md).

``RUN/`` holds ``causal.tum``, ``smoothed.tum``, ``stats.json``, ``config.yaml`` (the
resolved configuration), ``run.json`` (estimator label, flight, reference trajectory,
measurements and the SHA-256 of every input), optionally ``causal_cov.csv`` /
``smoothed_cov.csv`` and a copy of the measurements, and ``metrics.json`` once evaluated.

Written by :func:`write_run_dir` (atomically: a run directory is never torn, and never
mixes the files of two runs), read by :func:`read_run_info` and :func:`read_run_outputs`.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.covariance import read_covariances, write_covariances
from aeromap_fg.io.files import copy_file, os_reason, read_text, write_text
from aeromap_fg.io.hashing import sha256_path
from aeromap_fg.io.outdir import atomic_output_dir
from aeromap_fg.io.trajectory import Trajectory, read_tum, tum_text, write_tum_text

RUN_FILE = "run.json"
OUTPUTS = ("causal", "smoothed")


def relpath(path: str | Path, base: str | Path) -> str:
    """``path`` relative to ``base`` where possible (portable run directories), else absolute."""
    try:
        return os.path.relpath(Path(path).resolve(), Path(base).resolve())
    except ValueError:
        return str(Path(path).resolve())


def write_run_dir(out: str | Path, *, label: str, result, config: Any, inputs: dict[str, str | Path],
                  gt: str | Path | None = None, measurements: str | Path | None = None, flight: str | None = None,
                  site: str | Path | None = None, estimator=None, copy_measurements: bool = False,
                  extra: dict | None = None, force: bool = True) -> Path:
    """Write a run directory from a ``FuseResult`` (``causal``, ``smoothed``, ``stats``), atomically.

    ``label`` names the method in tables (``ekf``, ``fixed-lag-5s``, ...); ``inputs`` maps
    a role to a path whose content hash is recorded; ``estimator`` (optional) supplies
    the marginal covariances (``causal_cov.csv``, ``smoothed_cov.csv``, at the times the
    estimator recorded them) for NEES in the evaluation. ``force=False`` refuses an
    existing non-empty ``out`` (the commands without ``--force``); with ``force`` the
    previous content is replaced as a whole.
    """
    out = Path(out)
    with atomic_output_dir(out, force=force, what="run directory") as tmp:
        write_run_files(tmp, anchor=out, label=label, result=result, config=config, inputs=inputs, gt=gt,
                        measurements=measurements, flight=flight, site=site, estimator=estimator,
                        copy_measurements=copy_measurements, extra=extra)
    return out


def write_run_files(directory: str | Path, *, label: str, result, config: Any, inputs: dict[str, str | Path],
                    anchor: str | Path | None = None, gt: str | Path | None = None,
                    measurements: str | Path | None = None, flight: str | None = None, site: str | Path | None = None,
                    estimator=None, copy_measurements: bool = False, extra: dict | None = None) -> Path:
    """The files of a run directory, written into the existing ``directory``.

    For callers that add files of their own and make the whole directory atomic with
    :func:`aeromap_fg.io.outdir.atomic_output_dir`; relative paths in ``run.json`` are
    taken from ``anchor`` (the final place; default ``directory``). A measurements file
    inside ``directory`` is recorded by its name.
    """
    from aeromap_fg import __version__
    from aeromap_fg.config import save_resolved

    directory = Path(directory)
    anchor = Path(anchor) if anchor is not None else directory

    def rel(path) -> str:
        p = Path(path)
        if p.resolve().parent == directory.resolve():
            return p.name  # a file of the run itself
        return relpath(p, anchor)

    header = f"aeromap-fg {label}"
    causal, smoothed = result.causal, result.smoothed
    rows = tum_text(causal.timestamps, causal.poses)
    write_tum_text(directory / "causal.tum", rows, header=header + " (causal)")
    # a filter's smoothed output is its causal one: the same rows, formatted once
    same = smoothed is causal or (np.array_equal(smoothed.timestamps, causal.timestamps)
                                  and np.array_equal(smoothed.poses, causal.poses))
    write_tum_text(directory / "smoothed.tum", rows if same else tum_text(smoothed.timestamps, smoothed.poses),
                   header=header + " (smoothed)")
    write_text(directory / "stats.json", json.dumps(result.stats, indent=2, default=float))
    save_resolved(config, directory / "config.yaml")
    outputs = {"causal": "causal.tum", "smoothed": "smoothed.tum", "stats": "stats.json", "config": "config.yaml"}
    if estimator is not None:
        written = None  # (covariances, file) of the causal output
        for output, covs in (("causal", estimator.causal_covariances()), ("smoothed", estimator.smoothed_covariances())):
            if covs is not None and len(covs[0]):
                path = directory / f"{output}_cov.csv"
                if written is not None and all(np.array_equal(a, b) for a, b in zip(covs, written[0])):
                    copy_file(written[1], path)  # a filter's: the causal file's bytes, formatted once
                else:
                    write_covariances(path, *covs)
                written = (covs, path)
                outputs[f"{output}_cov"] = f"{output}_cov.csv"
    measurements_ref = None
    if measurements is not None:
        if copy_measurements:
            copy_file(measurements, directory / "measurements.csv", what="measurements")
            measurements_ref = "measurements.csv"
        else:
            measurements_ref = rel(measurements)
    info = {
        "estimator": label,
        "flight": flight,
        "gt": relpath(gt, anchor) if gt is not None else None,
        "site": relpath(site, anchor) if site is not None else None,
        "measurements": measurements_ref,
        "outputs": outputs,
        "inputs": {role: {"path": rel(p), "sha256": sha256_path(p)} for role, p in inputs.items() if p is not None},
        "command": ["aeromap-fg", *sys.argv[1:]] if os.path.basename(sys.argv[0]).startswith("aeromap") else None,
        "version": __version__,
        **(extra or {}),
    }
    write_text(directory / RUN_FILE, json.dumps(info, indent=2, default=str))
    return directory


def copy_run_dir(src: str | Path, dst: str | Path) -> Path:
    """Copy a run directory (atomically, replacing ``dst``), re-anchoring the relative paths of its run.json."""
    src, dst = Path(src), Path(dst)
    info = read_run_info(src)

    def moved(value):
        if isinstance(value, str) and value and not Path(value).is_absolute() and (src / value).exists():
            if (src / value).resolve().parent == src.resolve():
                return value  # a file inside the run travels with it
            return relpath(src / value, dst)
        return value

    for key in ("gt", "site", "measurements"):
        info[key] = moved(info.get(key))
    for entry in (info.get("inputs") or {}).values():
        if isinstance(entry, dict):
            entry["path"] = moved(entry.get("path"))
    with atomic_output_dir(dst, force=True, what="run directory") as tmp:
        try:
            shutil.copytree(src, tmp, dirs_exist_ok=True)
        except OSError as exc:  # shutil.Error too: its message lists the files that failed
            raise InputError(f"cannot copy run directory {src} to {dst}: {os_reason(exc) if exc.strerror else exc}") from None
        write_text(tmp / RUN_FILE, json.dumps(info, indent=2, default=str))
    return dst


def read_run_info(path: str | Path) -> dict:
    """``run.json`` of a run directory; InputError unless it is a JSON object with a string ``estimator``."""
    meta_path = Path(path) / RUN_FILE
    if not meta_path.exists():
        raise InputError(f"{path}: no {RUN_FILE}")
    try:
        meta = json.loads(read_text(meta_path, RUN_FILE))
    except json.JSONDecodeError as exc:
        raise InputError(f"{meta_path}: not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("estimator"), str) or not meta["estimator"]:
        raise InputError(f"{meta_path}: needs a string 'estimator'")
    return meta


def run_gt_path(path: str | Path, meta: dict) -> Path | None:
    """The reference trajectory a run names (``gt`` is relative to the run directory or absolute), or None."""
    gt = meta.get("gt")
    if gt is None:
        return None
    if not isinstance(gt, str) or not gt:
        raise InputError(f"{Path(path) / RUN_FILE}: 'gt' must be a path or null")
    return Path(gt) if Path(gt).is_absolute() else Path(path) / gt


@dataclass(frozen=True)
class RunOutput:
    """One output of a run (``causal`` or ``smoothed``) and its recorded covariances, if any."""

    name: str
    trajectory: Trajectory
    covariances: tuple[np.ndarray, np.ndarray] | None  # (times, (N, 6, 6)) at a subset of the trajectory's times
    covariance_file: Path | None


def read_run_outputs(path: str | Path) -> list[RunOutput]:
    """The outputs present in a run directory, in the order ``causal``, ``smoothed``."""
    path = Path(path)
    found = []
    for output in OUTPUTS:
        f = path / f"{output}.tum"
        if not f.exists():
            continue
        cov_file = path / f"{output}_cov.csv"
        covs = read_covariances(cov_file) if cov_file.exists() else None
        found.append(RunOutput(output, read_tum(f), covs, cov_file if covs is not None else None))
    return found


def read_stats(path: str | Path) -> dict | None:
    """``stats.json`` of a run directory (None when absent or not a JSON object)."""
    stats_path = Path(path)
    if stats_path.is_dir():
        stats_path = stats_path / "stats.json"
    if not stats_path.exists():
        return None
    try:
        stats = json.loads(read_text(stats_path, "stats file"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{stats_path}: not valid JSON ({exc})") from None
    return stats if isinstance(stats, dict) else None
