"""``aeromap-fg sweep``: (flight x estimator x seed x configuration) fusion jobs from a YAML spec.

The front end runs once per flight (a cached job); every fusion job reads those shared
measurements, so a table compares estimators and configurations on identical inputs.  A
flight listed under ``measurements`` (flight name -> a ``measurements.csv`` the front end
wrote before) is not localized at all: a back-end study re-runs only the back end.
Jobs run in local processes or on a Dask cluster (``scheduler``), cached on disk by the
hash of their inputs and parameters: a re-run skips finished work, an interrupted sweep
resumes. The run directories are collected under ``OUT/runs/<flight>/<config>/<seed>/<estimator>``
and evaluated together (``OUT/evaluation``): each (flight, seed) is one trajectory, methods
are ``<estimator> [<config>]/<output>``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from aeromap_fg.config import from_dict, load_yaml
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.files import slug
from aeromap_fg.io.outdir import atomic_output_dir
from aeromap_fg.io.rundir import copy_run_dir
from aeromap_fg.odometry.ref_odom import check_noise_model
from aeromap_fg.pipeline.paper import resolved_configs
from aeromap_fg.pipeline.sweep import Job, run_sweep


@dataclass
class SweepSpec:
    world: str | None = None
    world_seed: int = 0
    flights: list[str] = field(default_factory=list)
    frontend: str = "default"
    frontend_overrides: dict = field(default_factory=dict)
    prior_sigma_m: float = 20.0
    heading_sigma_deg: float = 5.0
    every: int = 1
    latency: float | str = "measured"
    #: flight name -> measurements CSV already made for it (the front end is then skipped)
    measurements: dict = field(default_factory=dict)
    seeds: list[int] = field(default_factory=lambda: [0])
    #: ref-odom's constant terms: density (per sqrt(s), the default) or per_step (the published figures)
    odometry_noise_model: str = "density"
    configs: dict = field(default_factory=lambda: {"paper": {"preset": "paper"}})
    estimators: dict = field(default_factory=lambda: {"ekf": {"estimator": "ekf"}, "isam2": {"estimator": "isam2"}})
    evaluation: dict = field(default_factory=lambda: {"lengths": [100, 200, 500, 1000, 1500, 2000], "success_m": 50.0})

    def validate(self, where: str) -> "SweepSpec":
        if not self.world and not self.flights:
            raise ConfigError(f"{where}: give a simulation preset under 'world' or flight directories under 'flights'")
        try:
            check_noise_model(self.odometry_noise_model)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if not self.seeds or not self.configs or not self.estimators:
            raise ConfigError(f"{where}: seeds, configs and estimators must not be empty")
        for label, spec in self.estimators.items():
            if not isinstance(spec, dict) or "estimator" not in spec:
                raise ConfigError(f"{where}: estimators.{label} needs an 'estimator' name")
        for label, spec in self.configs.items():
            if not isinstance(spec, dict):
                raise ConfigError(f"{where}: configs.{label} must be a mapping with 'preset' and/or 'overrides'")
        for name, csv in self.measurements.items():
            if not Path(csv).is_file():
                raise ConfigError(f"{where}: measurements.{name}: {csv} is not a file")
        return self


def load_sweep_spec(path: str | Path) -> SweepSpec:
    return from_dict(SweepSpec, load_yaml(path), str(path)).validate(str(path))


def _flights(spec: SweepSpec, out: Path, progress: bool) -> list[tuple[str, Path, Path]]:
    from aeromap_fg.flight import load_flight
    from aeromap_fg.stages.simulate import main as simulate_world

    paths = [Path(p) for p in spec.flights]
    if spec.world:
        paths += sorted(simulate_world(spec.world, out / "world", seed=spec.world_seed, progress=progress)["flights"].values())
    flights = []
    for path in paths:
        flight = load_flight(path)
        if flight.site_path is None:
            raise InputError(f"{path}: flight.yaml names no site")
        if flight.gt is None:
            raise InputError(f"{path}: a sweep needs the flight's reference trajectory (gt.tum)")
        flights.append((flight.name, Path(path), Path(flight.site_path)))
    return flights


def run_sweep_spec(spec: SweepSpec, out_dir: str | Path, scheduler: str | None = None, workers: int | None = None,
                   progress: bool = True) -> dict:
    """Localize each flight once, fuse every combination, evaluate all runs together."""
    from aeromap_fg.evaluation.runs import evaluate_runs

    out = Path(out_dir)
    cache = out / "cache"
    flights = _flights(spec, out, progress)
    unknown = sorted(set(spec.measurements) - {name for name, _, _ in flights})
    if unknown:  # a misspelt name would silently localize that flight again
        raise ConfigError(f"sweep measurements: no flight named {', '.join(unknown)}; "
                          f"flights: {', '.join(name for name, _, _ in flights)}")
    localize = [Job("aeromap_fg.pipeline.paper:localize_job",
                    {"site": str(site), "flight": str(flight), "frontend": spec.frontend, "overrides": spec.frontend_overrides,
                     "prior_sigma_m": spec.prior_sigma_m, "heading_sigma_deg": spec.heading_sigma_deg, "seed": spec.world_seed,
                     "every": spec.every, "latency": spec.latency,
                     "resolved": resolved_configs(frontend=spec.frontend, frontend_overrides=spec.frontend_overrides)},
                    inputs=("site", "flight"), label=name)
                for name, flight, site in flights if name not in spec.measurements]
    s1 = run_sweep(localize, cache, scheduler=scheduler, workers=workers, progress=progress)
    s1.raise_failures()
    located = {r.job.label: r.out_dir / "measurements.csv" for r in s1.results}
    fuse = []
    for name, flight, site in flights:
        csv = Path(spec.measurements[name]).resolve() if name in spec.measurements else located[name]
        for config_label, config in spec.configs.items():
            for seed in spec.seeds:
                for label, est in spec.estimators.items():
                    overrides = {**(config.get("overrides") or {})}
                    for key, value in (est.get("overrides") or {}).items():
                        overrides[key] = {**overrides.get(key, {}), **value} if isinstance(value, dict) else value
                    params = {"gt": str(flight / "gt.tum"), "flight": str(flight), "site": str(site),
                              "flight_name": f"{name} seed {seed}",
                              "backend": config.get("preset", "paper"), "overrides": overrides, "odometry": "ref-odom",
                              "odometry_seed": int(seed), "label": f"{label} [{config_label}]",
                              # in the job's key: a cache made with the other noise model is never reused
                              "odometry_noise_model": spec.odometry_noise_model,
                              "estimator": est["estimator"], "measurements": str(csv),
                              "resolved": resolved_configs(backend=config.get("preset", "paper"), backend_overrides=overrides)}
                    fuse.append(Job("aeromap_fg.pipeline.paper:fuse_job", params, inputs=("gt", "measurements"),
                                    label=f"{name}/{config_label}/seed{seed}/{label}"))
    s2 = run_sweep(fuse, cache, scheduler=scheduler, workers=workers, progress=progress)
    s2.raise_failures()
    runs = out / "runs"
    # swapped in whole: an interrupted collection never leaves runs of two sweeps side by side
    with atomic_output_dir(runs, force=True, what="runs directory") as tmp:
        for r in s2.results:
            copy_run_dir(r.out_dir / "run", tmp / Path(*[slug(p) for p in r.job.label.split("/")]))
    # each (flight, seed) is one trajectory of the pooled table and one trace of the drift figure
    ev = spec.evaluation
    # ``plots: false``: tables and metrics only (a study of many runs reads the table; the
    # figures cost most of a back-end sweep's time)
    metrics = evaluate_runs(runs, out / "evaluation", lengths=ev.get("lengths", [100, 200, 500, 1000]),
                            success_m=float(ev.get("success_m", 50.0)), plots=bool(ev.get("plots", True)))
    return {"jobs": len(s1.results) + len(s2.results), "cached": s1.n_cached + s2.n_cached, "metrics": metrics}
