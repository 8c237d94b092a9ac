"""``aeromap-fg demo``: simulate the embedded site, localize once, fuse with every estimator, evaluate.

The offline path of the paper's comparison: the front end runs once per frame (priors =
reference + seeded error), and the same measurements CSV and the same odometry feed
``ekf``, ``fixed-lag`` and ``isam2``, so the table compares estimators, not inputs.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aeromap_fg.config import from_dict, load_yaml, resolve_preset, save_resolved, to_dict
from aeromap_fg.errors import ConfigError

log = logging.getLogger(__name__)


@dataclass
class OdometryConfig:
    source: str = "ref-odom"
    seed: int = 0
    rate: float | None = None


@dataclass
class EvaluationConfig:
    lengths: list[float] = field(default_factory=lambda: [100.0, 200.0, 500.0, 1000.0, 1500.0, 2000.0])
    success_m: float = 50.0


@dataclass
class DemoConfig:
    """See ``configs/pipeline/demo.yaml`` for the meaning of each key."""

    sim: str = "default"
    seed: int = 0
    frontend: str = "default"
    frontend_overrides: dict = field(default_factory=dict)
    prior_sigma_m: float = 20.0
    heading_sigma_deg: float = 5.0
    prior_seed: int = 0
    every: int = 1
    latency: Any = "measured"
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    backend: str = "paper"
    estimators: dict = field(default_factory=lambda: {"ekf": {"estimator": "ekf"}, "isam2": {"estimator": "isam2"}})
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)


def load_demo_config(name_or_path: str | Path = "demo", overrides: dict | None = None) -> DemoConfig:
    """A pipeline preset (``configs/pipeline/``) or YAML file, then overrides."""
    from aeromap_fg.config import merge

    path = resolve_preset(name_or_path, "pipeline")
    config = from_dict(DemoConfig, merge(load_yaml(path), overrides or {}), str(path))
    for label, spec in config.estimators.items():
        if not isinstance(spec, dict) or "estimator" not in spec:
            raise ConfigError(f"{path}: estimators.{label} needs an 'estimator' name")
    return config


@dataclass
class DemoResult:
    out: Path
    report: Path
    metrics: dict
    seconds: dict


def run_demo(out_dir: str | Path, config: DemoConfig, progress: bool = True) -> DemoResult:
    """Run the whole demo into ``out_dir``; returns where the report is and the timings."""
    from aeromap_fg.evaluation.runs import evaluate_runs
    from aeromap_fg.flight import load_flight
    from aeromap_fg.stages import fuse, localize, odometry, simulate
    from aeromap_fg.site import load_site

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_resolved(config, out / "config.yaml")
    seconds: dict[str, float] = {}

    tick = time.perf_counter()
    world = simulate.main(config.sim, out / "world", seed=config.seed, progress=progress)
    seconds["simulate"] = time.perf_counter() - tick
    flight_name, flight_path = next(iter(world["flights"].items()))
    flight = load_flight(flight_path)
    site_path = flight.site_path
    if flight.gt is None:
        raise ConfigError(f"{flight_path}: the demo needs a flight with ground truth")
    gt_path = flight_path / "gt.tum"

    tick = time.perf_counter()
    measurements = out / "measurements.csv"
    localize.main(site_path, flight_path, measurements, frontend=config.frontend, overrides=config.frontend_overrides,
                    prior_sigma_m=config.prior_sigma_m, heading_sigma_deg=config.heading_sigma_deg,
                    seed=config.prior_seed, every=config.every, latency=config.latency, progress=progress)
    seconds["localize"] = time.perf_counter() - tick

    tick = time.perf_counter()
    odo = config.odometry
    steps = odometry.steps(odo.source, flight.gt, flight=flight_path, seed=odo.seed, rate=odo.rate) if odo.source == "ref-odom" \
        else odometry.steps(odo.source, flight.gt, flight=flight_path)
    runs = out / "runs"
    for label, spec in config.estimators.items():
        fuse.main(spec["estimator"], measurements, steps, runs / label, label=label, backend=config.backend, gt_path=gt_path,
                  flight=flight_name, site=site_path, overrides=spec.get("backend"), progress=progress,
                  config_extra={"odometry": to_dict(odo), "frontend_measurements": str(measurements)})
    # dead reckoning on the same odometry: what the map updates are worth
    fuse.main("ekf", None, steps, runs / "odometry-only", label="odometry-only", backend=config.backend, gt_path=gt_path,
              flight=flight_name, site=site_path, config_extra={"odometry": to_dict(odo)})
    seconds["fuse"] = time.perf_counter() - tick

    tick = time.perf_counter()
    site = load_site(site_path)
    ev = config.evaluation
    metrics = evaluate_runs(runs, out / "evaluation", lengths=ev.lengths, success_m=ev.success_m, site=site)
    seconds["evaluate"] = time.perf_counter() - tick
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float))
    report = write_demo_report(out, metrics, config, seconds, flight_name)
    return DemoResult(out, report, metrics, seconds)


def write_demo_report(out: Path, metrics: dict, config: DemoConfig, seconds: dict, flight_name: str) -> Path:
    """``report.md``: the table, the figures and how long each stage took."""
    flight_dir = f"evaluation/flights/{_safe(flight_name)}"
    table = (out / "evaluation" / "table.md").read_text() if (out / "evaluation" / "table.md").is_file() else ""
    lines = [
        "# aeromap-fg demo",
        "",
        f"Simulated preset `{config.sim}` (seed {config.seed}), flight `{flight_name}`; front end `{config.frontend}` "
        f"with offline priors (reference + N(0, {config.prior_sigma_m:g} m) per axis); odometry `{config.odometry.source}` "
        f"(seed {config.odometry.seed}); backend preset `{config.backend}`. Every estimator fuses the same "
        "`measurements.csv` and the same odometry.",
        "",
        table.strip(),
        "",
        "## Figures",
        "",
        "![RPE versus segment length](evaluation/rpe_vs_length.png)",
        "",
        f"![Trajectories over the satellite image]({flight_dir}/trajectories.png)",
        "",
        f"![Error against distance flown]({flight_dir}/error_vs_distance.png)",
        "",
        f"![Altitude]({flight_dir}/altitude.png)",
        "",
        "## Time",
        "",
        "| stage | seconds |",
        "|---|---|",
        *[f"| {k} | {v:.1f} |" for k, v in seconds.items()],
        f"| total | {sum(seconds.values()):.1f} |",
        "",
        "Files: `config.yaml` (resolved configuration), `measurements.csv` (front end), `runs/<estimator>/` "
        "(run directories: causal.tum, smoothed.tum, stats.json, run.json with input hashes), "
        "`evaluation/` and `metrics.json`.",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _safe(name: str) -> str:
    from aeromap_fg.io.files import safe_name

    return safe_name(name)
