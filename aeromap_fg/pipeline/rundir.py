"""Run directories: everything one estimator run produced, with what made it (docs/formats.md).

``RUN/`` holds ``causal.tum``, ``smoothed.tum``, ``stats.json``, ``config.yaml`` (the
resolved configuration), ``run.json`` (estimator label, flight, reference trajectory,
measurements and the SHA-256 of every input), optionally ``causal_cov.csv`` and a copy
of the measurements, and ``metrics.json`` once evaluated.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from aeromap_fg import __version__
from aeromap_fg.config import save_resolved
from aeromap_fg.io.trajectory import write_tum
from aeromap_fg.pipeline.hashing import sha256_path


def relpath(path: str | Path, base: str | Path) -> str:
    """``path`` relative to ``base`` where possible (portable run directories), else absolute."""
    try:
        return os.path.relpath(Path(path).resolve(), Path(base).resolve())
    except ValueError:
        return str(Path(path).resolve())


def write_covariances(path: Path, timestamps: np.ndarray, covariances: np.ndarray) -> Path:
    """``t,cov_00..cov_55`` per row (the evaluation's covariance CSV)."""
    header = "t," + ",".join(f"cov_{i}{j}" for i in range(6) for j in range(6))
    data = np.column_stack([np.asarray(timestamps, float), np.asarray(covariances, float).reshape(len(timestamps), 36)])
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.9g")
    return path


def write_run_dir(out: str | Path, *, label: str, result, config: Any, inputs: dict[str, str | Path],
                  gt: str | Path | None = None, measurements: str | Path | None = None, flight: str | None = None,
                  site: str | Path | None = None, estimator=None, copy_measurements: bool = False,
                  extra: dict | None = None) -> Path:
    """Write a run directory from a ``FuseResult`` (``causal``, ``smoothed``, ``stats``).

    ``label`` names the method in tables (``ekf``, ``fixed-lag-5s``, ...); ``inputs`` maps
    a role to a path whose content hash is recorded; ``estimator`` (optional) supplies
    the marginal covariances (``causal_cov.csv``, ``smoothed_cov.csv``, at the times the
    estimator recorded them) for NEES in the evaluation.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    header = f"aeromap-fg {label}"
    write_tum(out / "causal.tum", result.causal.timestamps, result.causal.poses, header=header + " (causal)")
    write_tum(out / "smoothed.tum", result.smoothed.timestamps, result.smoothed.poses, header=header + " (smoothed)")
    (out / "stats.json").write_text(json.dumps(result.stats, indent=2, default=float))
    save_resolved(config, out / "config.yaml")
    outputs = {"causal": "causal.tum", "smoothed": "smoothed.tum", "stats": "stats.json", "config": "config.yaml"}
    if estimator is not None:
        for output, covs in (("causal", estimator.causal_covariances()), ("smoothed", estimator.smoothed_covariances())):
            if covs is not None and len(covs[0]):
                write_covariances(out / f"{output}_cov.csv", *covs)
                outputs[f"{output}_cov"] = f"{output}_cov.csv"
    measurements_ref = None
    if measurements is not None:
        if copy_measurements:
            shutil.copyfile(measurements, out / "measurements.csv")
            measurements_ref = "measurements.csv"
        else:
            measurements_ref = relpath(measurements, out)
    info = {
        "estimator": label,
        "flight": flight,
        "gt": relpath(gt, out) if gt is not None else None,
        "site": relpath(site, out) if site is not None else None,
        "measurements": measurements_ref,
        "outputs": outputs,
        "inputs": {role: {"path": relpath(p, out), "sha256": sha256_path(p)} for role, p in inputs.items() if p is not None},
        "command": ["aeromap-fg", *sys.argv[1:]] if os.path.basename(sys.argv[0]).startswith("aeromap") else None,
        "version": __version__,
        **(extra or {}),
    }
    (out / "run.json").write_text(json.dumps(info, indent=2, default=str))
    return out


def copy_run_dir(src: str | Path, dst: str | Path) -> Path:
    """Copy a run directory, re-anchoring the relative paths in its run.json at the new place."""
    src, dst = Path(src), Path(dst)
    shutil.copytree(src, dst)
    info = json.loads((src / "run.json").read_text())

    def moved(value):
        if isinstance(value, str) and value and not Path(value).is_absolute() and (src / value).exists():
            return relpath(src / value, dst)
        return value

    for key in ("gt", "site", "measurements"):
        info[key] = moved(info.get(key))
    for entry in (info.get("inputs") or {}).values():
        if isinstance(entry, dict):
            entry["path"] = moved(entry.get("path"))
    (dst / "run.json").write_text(json.dumps(info, indent=2, default=str))
    return dst
