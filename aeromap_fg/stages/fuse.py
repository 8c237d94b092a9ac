"""Stage ``fuse``: pose measurements + odometry through one estimator -> a run directory.

:func:`main` is the one entry point (the CLI, the demo, the paper tables, sweeps): it
picks the initial pose, runs the estimator, records the accepted and rejected map updates
(the markers of the error-versus-distance plots) and writes the run directory
(``docs/formats.md``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from aeromap_fg.config import merge
from aeromap_fg.errors import InputError
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement

#: How the initial pose is chosen: ``auto`` = ``gt`` when a reference is given, else the
#: odometry's own first pose, else the first successful measurement.
INIT_CHOICES = ("auto", "gt", "odom", "measurement")


def initial_estimate(gt: Trajectory, steps: list[OdometryStep]) -> Estimate:
    """The reference pose at the first odometry time (the paper starts from a known pose)."""
    from aeromap_fg.lie import interpolate_poses

    t0 = steps[0].t_from
    T0, inside = interpolate_poses(gt.timestamps, gt.poses, np.array([t0]))
    if not inside[0]:
        raise InputError(f"the odometry starts at t={t0}, outside the reference trajectory")
    return Estimate(t0, T0[0])


def resolve_initial(init: str, steps: list[OdometryStep], gt: Trajectory | None, first_pose: np.ndarray | None,
                    measurements: list[PoseMeasurement]) -> tuple[str, Estimate]:
    """(the rule used, the initial estimate at the first odometry time)."""
    if init not in INIT_CHOICES:
        raise InputError(f"init must be one of {', '.join(INIT_CHOICES)}, not {init!r}")
    if init == "auto":
        init = "gt" if gt is not None else "odom" if first_pose is not None else "measurement"
    t0 = steps[0].t_from
    if init == "gt":
        if gt is None:
            raise InputError("init gt needs a reference trajectory")
        return init, initial_estimate(gt, steps)
    if init == "odom":
        if first_pose is None:
            raise InputError("init odom needs an odometry source that knows its first pose (a file)")
        return init, Estimate(t0, np.asarray(first_pose, float))
    ok = [m for m in measurements if m.status == "ok"]
    if not ok:
        raise InputError("init measurement: no successful measurement")
    return init, Estimate(t0, ok[0].T_world_body)


log = logging.getLogger(__name__)


def measurement_warnings(measurements: list[PoseMeasurement], steps: list[OdometryStep], updates: dict,
                         given: bool = True) -> list[str]:
    """Why a run is odometry only although measurements were given (``stats.json`` ``warnings``).

    Not an error: an odometry-only run is a valid baseline; but a user who passed a
    measurements CSV of another flight, or a clock offset, should hear of it rather than
    read an odometry-only trajectory as a fused one."""
    if not measurements:
        return ["the measurements file holds no successful (status ok) measurement: the run is odometry only"] if given else []
    t0, t1 = steps[0].t_from, steps[-1].t_to
    inside = [m for m in measurements if m.status == "ok" and t0 - 1e-9 <= m.t_capture <= t1 + 1e-9]
    if not inside:
        first, last = min(m.t_capture for m in measurements), max(m.t_capture for m in measurements)
        return [f"no measurement inside the odometry span {t0:.3f}..{t1:.3f} s (measurements {first:.3f}..{last:.3f} s): "
                "the run is odometry only"]
    if not updates.get("accepted"):
        return [f"none of the {len(inside)} measurements inside the odometry span was accepted "
                f"({len(updates.get('rejected', []))} rejected, {len(updates.get('late', []))} late): the run is odometry only"]
    return []


def update_record(estimator) -> dict:
    """Capture times of accepted, rejected and late (dropped) map updates, marked in the evaluation's figures."""
    def times(outcome):
        # by name: ``UpdateEvent``s, or the plain dicts of an estimator from outside this package
        return [e["t_capture"] for e in estimator.events if e.get("outcome") == outcome]

    return {"accepted": times("accepted"), "rejected": times("rejected"), "late": times("dropped_late")}


def main(estimator_name: str, measurements_csv: str | Path | None, steps: list[OdometryStep], out_dir: str | Path, *,
         backend: str | Path | dict | None = None, overrides: dict | None = None, gt_path: str | Path | None = None,
         init: str = "auto", first_pose: np.ndarray | None = None, label: str | None = None, flight: str | None = None,
         site: str | Path | None = None, inputs: dict | None = None, config_extra: dict | None = None,
         progress: bool = False, force: bool = True) -> Path:
    """Run one estimator on measurements + odometry steps and write its run directory.

    The run directory is written atomically (never torn, never mixed with an earlier run);
    ``force=False`` refuses a non-empty ``out_dir``, checked before any work.

    ``backend``: a preset name or YAML path (``aeromap_fg/configs/backend/``), a mapping, or
    None for the defaults; ``overrides`` are merged on top.  ``label`` names the method in
    tables (default: the estimator's name).
    """
    from aeromap_fg.backend import fuse, make_estimator
    from aeromap_fg.backend.config import load_backend_config
    from aeromap_fg.io.measurements import read_measurements
    from aeromap_fg.io.trajectory import read_tum
    from aeromap_fg.io.outdir import check_output_dir
    from aeromap_fg.io.rundir import write_run_dir

    check_output_dir(out_dir, force=force, what="run directory")
    if not steps:
        raise InputError("the odometry produced no steps")
    label = label or estimator_name
    config = load_backend_config(backend if isinstance(backend, (str, Path)) else None,
                                 merge(backend if isinstance(backend, dict) else {}, overrides or {}))
    gt = read_tum(gt_path) if gt_path is not None else None
    measurements = read_measurements(measurements_csv) if measurements_csv else []
    init, initial = resolve_initial(init, steps, gt, first_pose, measurements)
    estimator = make_estimator(estimator_name, config)
    result = fuse(measurements, steps, estimator, initial, gt=gt, progress=progress)
    result.stats["updates"] = update_record(estimator)
    warnings = measurement_warnings(measurements, steps, result.stats["updates"], given=bool(measurements_csv))
    for w in warnings:
        log.warning("%s: %s", measurements_csv, w)
    result.stats["warnings"] = warnings  # always present, [] when nothing to report
    return write_run_dir(out_dir, label=label, result=result, estimator=estimator, gt=gt_path, flight=flight, site=site,
                         measurements=measurements_csv, copy_measurements=measurements_csv is not None,
                         config={"label": label, "estimator": estimator_name, "init": init, "backend": config,
                                 **(config_extra or {})},
                         inputs={"gt": gt_path, "measurements": measurements_csv, **(inputs or {})}, force=force)
