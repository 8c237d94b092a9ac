"""The stages of an experiment as plain functions: simulate, localize, odometry, fuse.

The demo, the online runner and the paper-table sweep compose these; each takes paths
and plain configuration and writes files in the documented formats.
"""

from __future__ import annotations

import json
import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from aeromap_fg.config import load_yaml, merge, resolve_preset
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.measurements import read_measurements, write_measurements
from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.pipeline.hashing import sha256_json
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement

log = logging.getLogger(__name__)

SIM_MARKER = "simulation.json"


def simulate_world(preset, out_dir: str | Path, seed: int = 0, progress: bool = True) -> dict[str, dict[str, Path]]:
    """Simulate a preset (name, YAML path, mapping or SimConfig) into ``out_dir``, unless the
    same configuration and seed are already there.

    Returns ``{"sites": {name: path}, "flights": {name: path}}``.
    """
    from aeromap_fg.config import to_dict
    from aeromap_fg.sim import simulate
    from aeromap_fg.sim.config import SimConfig, load_sim_config, sim_config_from_dict

    out = Path(out_dir)
    if isinstance(preset, SimConfig):
        cfg = preset
    elif isinstance(preset, dict):
        cfg = sim_config_from_dict(preset)
    else:
        cfg = load_sim_config(preset)
    key = sha256_json({"config": to_dict(cfg), "seed": seed})
    marker = out / SIM_MARKER
    if marker.is_file():
        record = json.loads(marker.read_text())
        if record.get("key") == key:
            log.info("reusing the simulated world in %s", out)
            return {kind: {n: out / p for n, p in record[kind].items()} for kind in ("sites", "flights")}
    result = simulate(cfg, out, seed=seed, progress=progress)
    record = {"key": key, "name": cfg.name, "seed": seed,
              "sites": {n: str(Path(p).resolve().relative_to(out.resolve())) for n, p in result.sites.items()},
              "flights": {n: str(Path(p).resolve().relative_to(out.resolve())) for n, p in result.flights.items()}}
    marker.write_text(json.dumps(record, indent=2))
    return {kind: {n: out / p for n, p in record[kind].items()} for kind in ("sites", "flights")}


def frontend_config(preset: str | Path = "default", overrides: dict | None = None):
    """The front end's LocalizerConfig from a preset plus overrides."""
    from aeromap_fg.frontend.localizer import LocalizerConfig

    return LocalizerConfig.from_mapping(merge(load_yaml(resolve_preset(preset, "frontend")), overrides or {}))


def with_latency(measurements: list[PoseMeasurement], latency: str | float) -> list[PoseMeasurement]:
    """Arrival = capture + latency: the measured front-end wall time (``ms_total``) or a constant."""
    out = []
    for m in measurements:
        if latency == "measured":
            ms = m.extras.get("ms_total")
            delay = float(ms) / 1000.0 if isinstance(ms, (int, float)) and np.isfinite(ms) else 0.0
        else:
            try:
                delay = float(latency)
            except (TypeError, ValueError):
                raise ConfigError(f"latency must be 'measured' or seconds, not {latency!r}") from None
        out.append(replace(m, t_arrival=m.t_capture + delay))
    return out


def localize_flight(site, flight, config=None, *, prior_sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, seed: int = 0,
                    every: int = 1, limit: int | None = None, progress: bool = True, localizer=None) -> list[PoseMeasurement]:
    """The front end over a flight's map-update frames with offline priors (reference + seeded error).

    As in the paper, each frame's tile is centred at the reference pose at the frame time
    plus a horizontal error N(0, prior_sigma_m^2) per axis and a heading error; failed
    frames keep their timestamp and carry the reason in ``status``.  ``localizer``: any
    object with the Localizer's ``localize`` (e.g. a baseline); default ``Localizer(site,
    flight.camera, config)``.
    """
    from tqdm import tqdm

    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.frontend.priors import noisy_prior

    if every < 1:
        raise InputError("every must be >= 1")
    if prior_sigma_m < 0 or heading_sigma_deg < 0:
        raise InputError("prior sigmas must be >= 0")
    if flight.gt is None or len(flight.gt) == 0:
        raise InputError(f"{flight.path}: no reference trajectory (gt.tum) to draw the coarse priors from")
    frames = flight.frames[::every][:limit]
    if not frames:
        raise InputError(f"{flight.path}: no camera frames")
    if localizer is None:
        localizer = Localizer(site, flight.camera, config)
    refs, inside = interpolate_poses(flight.gt.timestamps, flight.gt.poses, np.array([f.t for f in frames]))
    if not inside.all():
        raise InputError(f"{flight.path}: frame at t={frames[int(np.argmin(inside))].t} is outside the reference trajectory")
    rng = np.random.default_rng(seed)
    out: list[PoseMeasurement] = []
    n_ok = 0
    bar = tqdm(frames, desc="localize", unit="frame", disable=not progress)
    for frame, T_ref in zip(bar, refs):
        prior = noisy_prior(T_ref, rng, prior_sigma_m, heading_sigma_deg)
        m = localizer.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, prior)
        out.append(m)
        n_ok += m.status == "ok"
        bar.set_postfix(ok=f"{n_ok}/{len(out)}")
    return out


def localize_to_csv(site_path: str | Path, flight_path: str | Path, out_csv: str | Path, *, frontend: str | Path = "default",
                    overrides: dict | None = None, prior_sigma_m: float = 20.0, heading_sigma_deg: float = 5.0,
                    seed: int = 0, every: int = 1, latency: str | float = "measured", limit: int | None = None,
                    progress: bool = True) -> Path:
    """Localize a flight's frames against its site (offline priors) into a measurements CSV."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.localizer import EXTRA_COLUMNS
    from aeromap_fg.site import load_site

    site = load_site(site_path)
    flight = load_flight(flight_path)
    config = frontend_config(frontend, overrides)
    measurements = localize_flight(site, flight, config, prior_sigma_m=prior_sigma_m, heading_sigma_deg=heading_sigma_deg,
                                   seed=seed, every=every, limit=limit, progress=progress)
    return write_measurements(out_csv, with_latency(measurements, latency), extra_columns=EXTRA_COLUMNS)


def odometry_steps(source: str, gt: Trajectory | None = None, *, flight: str | Path | None = None, **config: Any) -> list[OdometryStep]:
    """Steps of an odometry source (``ref-odom`` from the reference, ``orb-vo`` on a flight, ``file``)."""
    from aeromap_fg.odometry import make_odometry

    if source == "ref-odom":
        if gt is None:
            raise InputError("ref-odom needs the reference trajectory")
        return make_odometry("ref-odom", gt=gt, **config).steps()
    if source == "orb-vo":
        return make_odometry("orb-vo", flight=str(flight), **config).steps()
    return make_odometry(source, **config).steps()


def initial_estimate(gt: Trajectory, steps: list[OdometryStep]) -> Estimate:
    """The reference pose at the first odometry time (the paper starts from a known pose)."""
    from aeromap_fg.frontend.priors import interpolate_pose

    t0 = steps[0].t_from
    return Estimate(t0, interpolate_pose(gt.timestamps, gt.poses, t0))


def fuse_run(label: str, estimator_name: str, backend: str | Path | dict, measurements_csv: str | Path | None,
             steps: list[OdometryStep], gt_path: str | Path, out_dir: str | Path, *, flight: str | None = None,
             site: str | Path | None = None, overrides: dict | None = None, inputs: dict | None = None,
             config_extra: dict | None = None, progress: bool = False) -> Path:
    """Run one estimator on measurements + odometry and write its run directory."""
    from aeromap_fg.backend import fuse, make_estimator
    from aeromap_fg.backend.config import load_backend_config
    from aeromap_fg.io.trajectory import read_tum
    from aeromap_fg.pipeline.rundir import write_run_dir

    config = load_backend_config(backend if isinstance(backend, (str, Path)) else None,
                                 merge(backend if isinstance(backend, dict) else {}, overrides or {}))
    gt = read_tum(gt_path)
    measurements = read_measurements(measurements_csv) if measurements_csv else []
    estimator = make_estimator(estimator_name, config)
    result = fuse(measurements, steps, estimator, initial_estimate(gt, steps), gt=gt, progress=progress)
    result.stats["updates"] = update_record(estimator)
    return write_run_dir(out_dir, label=label, result=result, estimator=estimator, gt=gt_path, flight=flight, site=site,
                         measurements=measurements_csv, copy_measurements=measurements_csv is not None,
                         config={"label": label, "estimator": estimator_name, "backend": config, **(config_extra or {})},
                         inputs={"gt": gt_path, "measurements": measurements_csv, **(inputs or {})})


def update_record(estimator) -> dict:
    """Capture times of accepted and rejected map updates (for the error-vs-distance plot)."""
    accepted = [e["t_capture"] for e in estimator.events if e.get("outcome") == "accepted"]
    rejected = [e["t_capture"] for e in estimator.events if e.get("outcome") == "rejected"]
    return {"accepted": accepted, "rejected": rejected}
