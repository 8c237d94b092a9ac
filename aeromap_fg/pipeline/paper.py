"""The paper's tables on a simulated UAV-Terra3D-like world, as a cached sweep of jobs.

Stage 1 (per flight): the front end with each single-frame method (ours = OSM-masked
dense DEM-PnP; dense DEM-PnP without the mask; planar homography; footprint PnP) and the
retrieval baseline, each writing a measurements CSV.  Stage 2 (per flight x estimator x
configuration): fusion of those measurements with the same odometry into run
directories.  Every job is cached by the hash of its inputs and parameters
(``aeromap_fg.pipeline.sweep``), so re-runs skip finished work and an interrupted
sweep resumes; ``scheduler`` sends the jobs to a Dask cluster.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aeromap_fg.io.rundir import copy_run_dir
from aeromap_fg.pipeline.sweep import Job, run_sweep

log = logging.getLogger(__name__)


def resolved_configs(frontend: str | None = None, frontend_overrides: dict | None = None, backend: str | None = None,
                     backend_overrides: dict | None = None) -> dict:
    """Digests of the configurations a job resolves from its preset names and overrides.  A job's
    cache key holds them, so that a changed preset file or config default (not only a changed
    name or override) is a new key, never a stale cached result."""
    from aeromap_fg.backend.config import load_backend_config
    from aeromap_fg.config import to_dict
    from aeromap_fg.io.hashing import sha256_json
    from aeromap_fg.stages.localize import frontend_config

    out = {}
    if frontend is not None:
        out["frontend"] = sha256_json(to_dict(frontend_config(frontend, frontend_overrides)))[:16]
    if backend is not None:
        out["backend"] = sha256_json(to_dict(load_backend_config(backend, backend_overrides)))[:16]
    return out

#: single-frame methods of the paper's table: label -> front-end overrides
SINGLE_FRAME_METHODS = {
    "homography (2D map)": {"pose_solver": "homography"},
    "footprint DEM-PnP": {"pose_solver": "footprint-pnp"},
    "dense DEM-PnP, no OSM mask": {"osm_mask": False},
    "ours (OSM mask)": {},
}
OURS = "ours (OSM mask)"
RETRIEVAL = "retrieval"
#: label suffix of the stage-1 jobs run at the trajectory rows' frame rate (when it is not the single-frame rows')
TRAJECTORY = " [trajectory frames]"


def subset_sim_config(preset: str = "terra3d", n_flights: int = 2, max_length_m: float | None = 600.0):
    """The first ``n_flights`` flights of a preset with only the sites they use, each capped
    at ``max_length_m``: the ``--quick`` world."""

    from aeromap_fg.sim.config import load_sim_config

    cfg = load_sim_config(preset)
    flights = cfg.flights[:n_flights]
    if max_length_m is not None:
        flights = [dataclasses.replace(f, length_m=min(f.length_m, max_length_m)) for f in flights]
    used = {f.site for f in flights}
    return dataclasses.replace(cfg, name=f"{cfg.name}-subset{n_flights}", flights=flights,
                               sites=[s for s in cfg.sites if s.name in used])


@dataclass
class PaperConfig:
    sim: object = "terra3d"  # preset name, YAML path, mapping or SimConfig
    seed: int = 0
    frontend: str = "default"
    frontend_overrides: dict = field(default_factory=dict)
    prior_sigma_m: float = 20.0
    heading_sigma_deg: float = 5.0
    every: int = 1                 # map-update frames used by the trajectory rows
    single_frame_every: int = 5    # frames used by the single-frame rows
    latency: float | str = "measured"
    odometry_seed: int = 0
    # ref-odom's constant terms: density (per sqrt(s), rate-consistent) or per_step (the
    # published figures before December 2026); aeromap_fg.odometry.ref_odom
    odometry_noise_model: str = "density"
    backend: str = "paper"
    lags_s: tuple = (1.0, 5.0, 20.0)
    vo: bool = True                # ORB-VO dead-reckoning row (needs the flights' vo/ stream)
    max_flights: int | None = None
    max_frames: int | None = None  # cap per flight (quick runs)
    plots: bool = True             # the trajectory evaluation's figures (off: tables and metrics only)


# ---------------------------------------------------------------- job functions (run in workers)
def localize_job(params: dict, out_dir: Path) -> dict:
    """Front end over one flight -> ``measurements.csv`` plus single-frame error statistics."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.io.measurements import read_measurements
    from aeromap_fg.stages.localize import main as localize_to_csv

    csv = localize_to_csv(params["site"], params["flight"], out_dir / "measurements.csv", frontend=params["frontend"],
                          overrides=params["overrides"], prior_sigma_m=params["prior_sigma_m"],
                          heading_sigma_deg=params["heading_sigma_deg"], seed=params["seed"], every=params["every"],
                          latency=params["latency"], limit=params.get("limit"), progress=False)
    flight = load_flight(params["flight"])
    return single_frame_stats(read_measurements(csv, include_failed=True), flight.gt)


def retrieval_job(params: dict, out_dir: Path) -> dict:
    """Retrieval baseline over one flight -> ``measurements.csv`` (position-only poses)."""
    from aeromap_fg.baselines.retrieval import RetrievalLocalizer
    from aeromap_fg.flight import load_flight
    from aeromap_fg.io.measurements import write_measurements
    from aeromap_fg.stages.localize import localize_flight, with_latency
    from aeromap_fg.site import load_site

    site, flight = load_site(params["site"]), load_flight(params["flight"])
    out = localize_flight(site, flight, localizer=RetrievalLocalizer(site, flight.camera),
                          prior_sigma_m=params["prior_sigma_m"], heading_sigma_deg=params["heading_sigma_deg"],
                          seed=params["seed"], every=params["every"], limit=params.get("limit"), progress=False)
    write_measurements(out_dir / "measurements.csv", with_latency(out, 0.1))
    return single_frame_stats(out, flight.gt)


def fuse_job(params: dict, out_dir: Path) -> dict:
    """One estimator on one flight's measurements (or none: dead reckoning) -> a run directory."""
    from aeromap_fg.io.trajectory import read_tum
    from aeromap_fg.stages import fuse
    from aeromap_fg.stages.odometry import steps as odometry_steps

    gt = read_tum(params["gt"])
    odo = params["odometry"]
    noise_model = params.get("odometry_noise_model", "density")
    steps = odometry_steps(odo, gt, flight=params["flight"],
                           **({"seed": params["odometry_seed"], "noise_model": noise_model} if odo == "ref-odom" else {}))
    fuse.main(params["estimator"], params.get("measurements"), steps, out_dir / "run", label=params["label"],
              backend=params["backend"], gt_path=params["gt"], flight=params["flight_name"], site=params["site"],
              overrides=params.get("overrides"), config_extra={"odometry": odo, "odometry_seed": params["odometry_seed"],
                                                               "odometry_noise_model": noise_model})
    stats = json.loads((out_dir / "run" / "stats.json").read_text())
    return {"run": "run", "accepted": stats.get("accepted"), "rejected": stats.get("rejected"), "wall_s": stats.get("wall_s")}


def single_frame_stats(measurements, gt, success_m: float = 50.0) -> dict:
    """Success within ``success_m`` over all frames (failures count as failures), errors over successes."""
    from aeromap_fg.lie import interpolate_poses

    refs, _ = interpolate_poses(gt.timestamps, gt.poses, np.array([m.t_capture for m in measurements]))
    e = np.array([np.linalg.norm(m.T_world_body[:3, 3] - T[:3, 3]) if m.status == "ok" else np.inf
                  for m, T in zip(measurements, refs)])
    ok = e < success_m
    return {"n_frames": int(e.size), "n_success": int(ok.sum()), "errors": [x if np.isfinite(x) else None for x in e.tolist()]}


# ---------------------------------------------------------------- orchestration
def _flights(world: dict, max_flights: int | None) -> list[tuple[str, Path, Path]]:
    from aeromap_fg.flight import load_flight

    out = []
    for name, path in sorted(world["flights"].items())[:max_flights]:
        out.append((name, Path(path), Path(load_flight(path).site_path)))
    return out


def _stage1_jobs(config: PaperConfig, common: dict, name: str, flight: Path, site: Path) -> list[Job]:
    """One flight's front-end jobs: every single-frame method and retrieval on the same frames
    (``single_frame_every``, same seeded priors), and ours and retrieval again at the trajectory
    rows' ``every`` when that differs."""

    def job(label: str, every: int, suffix: str = "") -> Job:
        params = {**common, "site": str(site), "flight": str(flight), "every": every}
        if label == RETRIEVAL:
            return Job("aeromap_fg.pipeline.paper:retrieval_job", params, inputs=("site", "flight"), label=f"{name}/{label}{suffix}")
        params["overrides"] = {**config.frontend_overrides, **SINGLE_FRAME_METHODS[label]}
        params["resolved"] = resolved_configs(frontend=config.frontend, frontend_overrides=params["overrides"])
        return Job("aeromap_fg.pipeline.paper:localize_job", params, inputs=("site", "flight"), label=f"{name}/{label}{suffix}")

    jobs = [job(label, config.single_frame_every) for label in [*SINGLE_FRAME_METHODS, RETRIEVAL]]
    if config.every != config.single_frame_every:
        jobs += [job(label, config.every, TRAJECTORY) for label in (OURS, RETRIEVAL)]
    return jobs


def _trajectory_job(by_label: dict, name: str, label: str):
    """The stage-1 result the trajectory rows fuse for ``label`` on flight ``name``."""
    return by_label.get(f"{name}/{label}{TRAJECTORY}") or by_label[f"{name}/{label}"]


def run_paper_tables(config: PaperConfig, out_dir: str | Path, scheduler: str | None = None, workers: int | None = None,
                     progress: bool = True) -> dict:
    """Simulate (cached), localize, fuse and evaluate; write ``results/`` tables and figures."""
    from aeromap_fg.stages.simulate import main as simulate_world

    out = Path(out_dir)
    world = simulate_world(config.sim, out / "world", seed=config.seed, progress=progress)
    flights = _flights(world, config.max_flights)
    cache = out / "cache"
    common = {"frontend": config.frontend, "prior_sigma_m": config.prior_sigma_m, "heading_sigma_deg": config.heading_sigma_deg,
              "seed": config.seed, "latency": config.latency, "limit": config.max_frames}

    stage1: list[Job] = []
    for name, flight, site in flights:
        stage1 += _stage1_jobs(config, common, name, flight, site)
    s1 = run_sweep(stage1, cache, scheduler=scheduler, workers=workers, progress=progress)
    _raise_failures(s1)
    by_label = {r.job.label: r for r in s1.results}

    stage2: list[Job] = []
    for name, flight, site in flights:
        base = {"gt": str(flight / "gt.tum"), "flight": str(flight), "flight_name": name, "site": str(site),
                "backend": config.backend, "odometry_seed": config.odometry_seed,
                "odometry_noise_model": config.odometry_noise_model}
        ours, retrieval = (str(_trajectory_job(by_label, name, label).out_dir / "measurements.csv") for label in (OURS, RETRIEVAL))
        specs = [("Ref-Odom", "ekf", None, "ref-odom", None)]
        if config.vo:
            specs.append(("ORB-VO", "ekf", None, "orb-vo", None))
        specs += [("retrieval + EKF", "ekf", retrieval, "ref-odom", None), ("ours + EKF", "ekf", ours, "ref-odom", None)]
        specs += [(f"ours + fixed-lag {lag:g} s", "fixed-lag", ours, "ref-odom", {"fixed_lag": {"lag_s": float(lag)}})
                  for lag in config.lags_s]
        specs.append(("ours + iSAM2", "isam2", ours, "ref-odom", None))
        for label, estimator, meas, odo, overrides in specs:
            params = {**base, "label": label, "estimator": estimator, "measurements": meas, "odometry": odo,
                      "overrides": overrides, "resolved": resolved_configs(backend=config.backend, backend_overrides=overrides)}
            inputs = ("gt", "measurements") + (("flight",) if odo == "orb-vo" else ())
            stage2.append(Job("aeromap_fg.pipeline.paper:fuse_job", params, inputs=inputs, label=f"{name}/{label}"))
    s2 = run_sweep(stage2, cache, scheduler=scheduler, workers=workers, progress=progress)
    _raise_failures(s2)
    return write_paper_tables(out, config, flights, s1, s2)


def _raise_failures(summary) -> None:
    summary.raise_failures()


def write_paper_tables(out: Path, config: PaperConfig, flights, s1, s2) -> dict:
    """Collect the run directories, evaluate them together, and write the single-frame table."""
    from aeromap_fg.evaluation.runs import evaluate_runs
    from aeromap_fg.evaluation.tables import write_tables

    runs = out / "runs"
    if runs.exists():
        shutil.rmtree(runs)
    for r in s2.results:
        name, label = r.job.label.split("/", 1)
        copy_run_dir(r.out_dir / "run", runs / name / _slug(label))
    trajectory = evaluate_runs(runs, out / "trajectory", lengths=[100, 200, 500, 1000, 1500, 2000], success_m=50.0,
                              plots=config.plots)
    # single-frame rows: pooled over every frame of every flight
    rows = []
    single = {}
    for label in [*SINGLE_FRAME_METHODS, RETRIEVAL]:
        errors = []
        for r in s1.results:
            if r.job.label.split("/", 1)[1] == label:
                errors += [np.inf if e is None else e for e in r.result["value"]["errors"]]
        e = np.asarray(errors, float)
        ok = e < 50.0
        stats = {"frames": int(e.size), "success_pct": 100.0 * float(ok.mean()) if e.size else None,
                 "mean_m": float(e[ok].mean()) if ok.any() else None, "p95_m": float(np.percentile(e[ok], 95)) if ok.any() else None}
        single[label] = stats
        rows.append({"method": label, "frames": stats["frames"], "success <50 m (%)": _r(stats["success_pct"]),
                     "mean 3D (m)": _r(stats["mean_m"]), "p95 3D (m)": _r(stats["p95_m"])})
    write_tables(rows, out / "single_frame", title="Single-frame localization (success within 50 m; errors over successes)")
    km = sum(float(s["path_length_m"]) for f in trajectory["flights"].values() for s in list(f.values())[:1]) / 1000.0
    world_record = json.loads((Path(flights[0][1]).parent.parent / "simulation.json").read_text()) if flights else {}
    summary = {"config": _jsonable(config), "flights": [f[0] for f in flights], "total_km": km,
               "world": {k: world_record.get(k) for k in ("name", "key", "seed")},
               "single_frame": single, "trajectory": trajectory["methods"]}
    (out / "paper_tables.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary


def _slug(label: str) -> str:
    from aeromap_fg.io.files import slug

    return slug(label)


def _r(v):
    return None if v is None else round(v, 2)


def _jsonable(config: PaperConfig) -> dict:
    from aeromap_fg.config import to_dict

    return to_dict(config)


# ---------------------------------------------------------------- the online tables (issue 13)
#: seconds above this error count as lost time in the per-flight rows
LOST_M = 50.0


@dataclass
class OnlinePaperConfig:
    """The trajectory rows in the loop of ``aeromap-fg run``: each map-update frame is localized
    on a tile centred on the loop estimator's own prediction (its covariance handed to the front
    end), and its measurement arrives ``latency_s`` after capture (None: the front end's measured
    wall time), as a delayed update.  The smoothers' rows replay the loop's measurements (the
    same arrival times) offline: a smoother's prediction would centre the tiles within
    centimetres of the EKF's (their causal outputs agree), at three times the front-end cost."""

    sim: object = "terra3d"
    seed: int = 0
    frontend: str = "default"
    frontend_overrides: dict = field(default_factory=lambda: {"matcher": "sift"})
    every: int = 3                  # map updates: every N-th 1 Hz frame
    latency_s: float | None = 1.0
    odometry_seed: int = 0
    odometry_noise_model: str = "density"  # as PaperConfig.odometry_noise_model
    backend: str = "paper"
    loop_estimator: str = "ekf"
    lags_s: tuple = (5.0,)
    max_flights: int | None = None
    world: str | None = None        # an already simulated world directory, used as it is
    #: the loop's lost mode (``pipeline.online.WideSearchConfig`` fields; None: off)
    wide_search: dict | None = None


def load_world(path: str | Path) -> dict:
    """An already simulated world (its ``simulation.json``), whatever configuration made it."""
    from aeromap_fg.errors import InputError
    from aeromap_fg.stages.simulate import SIM_MARKER

    out = Path(path)
    marker = out / SIM_MARKER
    if not marker.is_file():
        raise InputError(f"{out}: not a simulated world (no {SIM_MARKER})")
    record = json.loads(marker.read_text())
    return {kind: {n: out / p for n, p in record[kind].items()} for kind in ("sites", "flights")}


def simulate_site_job(params: dict, out_dir: Path) -> dict:
    """One site of a world and its flights -> ``world/`` (paths relative to ``out_dir``)."""
    from aeromap_fg.sim.config import sim_config_from_dict
    from aeromap_fg.stages.simulate import SIM_MARKER
    from aeromap_fg.stages.simulate import main as simulate_world

    world = simulate_world(sim_config_from_dict(params["sim"]), out_dir / "world", seed=params["seed"], progress=False)
    key = json.loads((out_dir / "world" / SIM_MARKER).read_text())["key"]
    return {"key": key, **{kind: {n: str(Path(p).relative_to(out_dir)) for n, p in world[kind].items()}
                           for kind in ("sites", "flights")}}


def simulate_by_site(sim, cache: Path, seed: int = 0, scheduler: str | None = None, workers: int | None = None,
                     progress: bool = True) -> tuple[dict, dict]:
    """A world simulated one site (with its flights) per cached sweep job, so that sites run in
    parallel and a world that shares sites with an earlier one reuses them.  Each site's random
    streams are named by site and flight (``aeromap_fg.sim.simulate.stream_seed``), so the sites
    are those of the whole world simulated at once.  Returns (world paths, record)."""

    from aeromap_fg.config import to_dict
    from aeromap_fg.io.hashing import sha256_json
    from aeromap_fg.sim.config import SimConfig, load_sim_config, sim_config_from_dict

    cfg = sim if isinstance(sim, SimConfig) else sim_config_from_dict(sim) if isinstance(sim, dict) else load_sim_config(sim)
    jobs = []
    for site in cfg.sites:
        flights = [f for f in cfg.flights if f.site == site.name]
        if flights:
            sub = dataclasses.replace(cfg, name=f"{cfg.name}-{site.name}", sites=[site], flights=flights)
            jobs.append(Job("aeromap_fg.pipeline.paper:simulate_site_job", {"sim": to_dict(sub), "seed": seed},
                            label=f"simulate/{site.name}"))
    summary = run_sweep(jobs, cache, scheduler=scheduler, workers=workers, progress=progress)
    _raise_failures(summary)
    world: dict = {"sites": {}, "flights": {}}
    keys = {}
    for r in summary.results:
        value = r.result["value"]
        keys[r.job.label.split("/", 1)[1]] = value["key"]
        for kind in ("sites", "flights"):
            world[kind].update({n: r.out_dir / rel for n, rel in value[kind].items()})
    return world, {"name": cfg.name, "seed": seed, "key": sha256_json(keys), "site_keys": keys}


def online_job(params: dict, out_dir: Path) -> dict:
    """The online loop on one flight -> a run directory with the loop's ``measurements.csv``."""
    from aeromap_fg.pipeline.online import OnlineConfig, WideSearchConfig, run_flight_online

    wide = params.get("wide_search")
    wide = WideSearchConfig.from_dict({k: v for k, v in wide.items() if k != "retrieval"}) if wide is not None \
        else WideSearchConfig()
    run = run_flight_online(params["site"], params["flight"], out_dir / "run", estimator=params["estimator"],
                            label=params["label"], backend=params["backend"], frontend=params["frontend"],
                            frontend_overrides=params["overrides"], odometry="ref-odom",
                            odometry_seed=params["odometry_seed"],
                            odometry_noise_model=params.get("odometry_noise_model", "density"),
                            config=OnlineConfig(latency_s=params["latency_s"], every=params["every"], wide=wide),
                            evaluate=False, progress=False)
    stats = json.loads((run / "stats.json").read_text())
    return {"run": "run", "accepted": stats.get("accepted"), "rejected": stats.get("rejected"),
            "reanchors": stats.get("reanchors"), "wall_s": stats.get("wall_s"), "latency_s": stats.get("latency_s")}


def _resolved_wide_search(values: dict | None) -> dict | None:
    """The lost mode's resolved fields (``WideSearchConfig``, on) for a job key; None: off.
    An unknown key or a bad value is a ``ConfigError`` here, before any job runs."""
    if values is None:
        return None
    from aeromap_fg.baselines.retrieval import WideRetrievalConfig
    from aeromap_fg.pipeline.online import WideSearchConfig

    wide = dataclasses.asdict(WideSearchConfig.from_dict({"enabled": True, **values}))
    # flight_wide_fn's retrieval runs on its defaults: they are part of what a loop computes
    return {**wide, "retrieval": dataclasses.asdict(WideRetrievalConfig())}


def lost_seconds(traj, gt, threshold_m: float = LOST_M) -> float:
    """Seconds of ``traj`` with position error above ``threshold_m`` (each sample holds until the next)."""
    from aeromap_fg.lie import interpolate_poses

    ref, inside = interpolate_poses(gt.timestamps, gt.poses, traj.timestamps)
    err = np.linalg.norm(traj.positions - ref[:, :3, 3], axis=1)
    dt = np.diff(traj.timestamps, append=traj.timestamps[-1])
    return float(dt[(err > threshold_m) & inside].sum())


def run_paper_tables_online(config: OnlinePaperConfig, work_dir: str | Path, scheduler: str | None = None,
                            workers: int | None = None, progress: bool = True) -> dict:
    """Simulate (cached), run the online loop per flight, replay its measurements through the
    smoothers, evaluate; per-flight rows with lost time.  Everything is cached under ``work_dir``."""
    from aeromap_fg.stages.simulate import SIM_MARKER

    work = Path(work_dir)
    cache = work / "cache"
    if config.world:
        world = load_world(config.world)
        world_record = json.loads((Path(config.world) / SIM_MARKER).read_text())
    else:
        world, world_record = simulate_by_site(config.sim, cache, seed=config.seed, scheduler=scheduler, workers=workers,
                                               progress=progress)
    flights = _flights(world, config.max_flights)
    wide = _resolved_wide_search(config.wide_search)
    loop_label = {"ekf": "ours + EKF", "isam2": "ours + iSAM2"}.get(config.loop_estimator, f"ours + {config.loop_estimator}")
    stage1 = [Job("aeromap_fg.pipeline.paper:online_job",
                  {"site": str(site), "flight": str(flight), "estimator": config.loop_estimator, "label": loop_label,
                   "backend": config.backend, "frontend": config.frontend, "overrides": dict(config.frontend_overrides),
                   "odometry_seed": config.odometry_seed, "odometry_noise_model": config.odometry_noise_model,
                   "latency_s": config.latency_s, "every": config.every,
                   # only when on, so that the loops without it keep their cache keys; resolved,
                   # so that a change of a default recomputes
                   **({"wide_search": wide} if wide is not None else {}),
                   "resolved": resolved_configs(config.frontend, config.frontend_overrides, config.backend)},
                  inputs=("site", "flight"), label=f"{name}/{loop_label}")
              for name, flight, site in flights]
    s1 = run_sweep(stage1, cache, scheduler=scheduler, workers=workers, progress=progress)
    _raise_failures(s1)
    by_flight = {r.job.label.split("/", 1)[0]: r for r in s1.results}
    stage2: list[Job] = []
    for name, flight, site in flights:
        meas = str(by_flight[name].out_dir / "run" / "measurements.csv")
        base = {"gt": str(flight / "gt.tum"), "flight": str(flight), "flight_name": name, "site": str(site),
                "backend": config.backend, "odometry_seed": config.odometry_seed, "odometry": "ref-odom",
                "odometry_noise_model": config.odometry_noise_model}
        specs = [("Ref-Odom", "ekf", None, None)]
        specs += [(f"ours + fixed-lag {lag:g} s", "fixed-lag", meas, {"fixed_lag": {"lag_s": float(lag)}})
                  for lag in config.lags_s]
        if config.loop_estimator != "isam2":
            specs.append(("ours + iSAM2", "isam2", meas, None))
        for label, estimator, m, overrides in specs:
            stage2.append(Job("aeromap_fg.pipeline.paper:fuse_job",
                              {**base, "label": label, "estimator": estimator, "measurements": m, "overrides": overrides,
                               "resolved": resolved_configs(backend=config.backend, backend_overrides=overrides)},
                              inputs=("gt", "measurements"), label=f"{name}/{label}"))
    s2 = run_sweep(stage2, cache, scheduler=scheduler, workers=workers, progress=progress)
    _raise_failures(s2)
    return _online_summary(work, config, flights, s1, s2, world_record)


def evaluate_online_runs(runs: Path, out: Path) -> tuple[dict, dict[str, dict], dict[str, float]]:
    """The online tables' evaluation of the run directories ``runs/<flight>/<method>``
    (written under ``out``): the evaluation (pooled ``methods`` and per-``flights``), the
    per-flight rows (within 50 m, mean, seconds above 50 m) and the seconds above 50 m per method."""
    from aeromap_fg.evaluation.runs import evaluate_runs, find_runs, load_run
    from aeromap_fg.io.trajectory import read_tum

    trajectory = evaluate_runs(runs, out, lengths=[100, 200, 500, 1000], success_m=LOST_M)
    per_flight: dict[str, dict] = {}
    lost_total: dict[str, float] = {}
    for path in find_runs(runs):
        run = load_run(path)
        gt = read_tum(run.gt_path)
        for method, traj in run.trajectories.items():
            m = trajectory["flights"].get(run.flight, {}).get(method, {})
            ape = m.get("ape_successful") or {}
            row = {"success_pct": None if m.get("success_rate") is None else 100.0 * m["success_rate"],
                   "mean_m": ape.get("mean"), "lost_s": lost_seconds(traj, gt),
                   "duration_s": float(gt.timestamps[-1] - gt.timestamps[0])}
            per_flight.setdefault(run.flight, {})[method] = row
            lost_total[method] = lost_total.get(method, 0.0) + row["lost_s"]
    return trajectory, per_flight, lost_total


def _online_summary(work: Path, config: OnlinePaperConfig, flights, s1, s2, world_record: dict) -> dict:
    runs = work / "runs_online"
    if runs.exists():
        shutil.rmtree(runs)
    for r in [*s1.results, *s2.results]:
        name, label = r.job.label.split("/", 1)
        copy_run_dir(r.out_dir / "run", runs / name / _slug(label))
    trajectory, per_flight, lost_total = evaluate_online_runs(runs, work / "trajectory_online")
    from aeromap_fg.io.measurements import read_measurements

    loop = {}
    for r in s1.results:
        ms = read_measurements(r.out_dir / "run" / "measurements.csv", include_failed=True)
        statuses: dict[str, int] = {}
        for m in ms:
            statuses[m.status] = statuses.get(m.status, 0) + 1
        loop[r.job.label.split("/", 1)[0]] = {**r.result["value"], "frames": len(ms), "statuses": statuses}
    # a smoother that accepted nothing has a smoothed output equal to its causal one, which the
    # evaluation lists once (as causal): say where, since the pooled smoothed rows then lack it
    missing = {f: sorted({m.replace("/causal", "/smoothed") for m in rows if m.endswith("/causal")}
                         - set(rows) - {"ours + EKF/smoothed", "Ref-Odom/smoothed"})
               for f, rows in per_flight.items()}
    km = sum(float(s["path_length_m"]) for f in trajectory["flights"].values() for s in list(f.values())[:1]) / 1000.0
    summary = {"config": _jsonable(config), "flights": [f[0] for f in flights], "total_km": km,
               "world": {k: world_record.get(k) for k in ("name", "key", "seed", "site_keys") if k in world_record},
               "trajectory": trajectory["methods"], "per_flight": per_flight, "lost_s_total": lost_total,
               "loop": loop, "smoothed_equal_to_causal": {f: m for f, m in missing.items() if m}}
    return summary
