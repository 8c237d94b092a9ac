"""The online paper tables' lost-time column."""

from __future__ import annotations

import numpy as np

from aeromap_fg.io.trajectory import Trajectory
from aeromap_fg.lie import make_T
from aeromap_fg.pipeline.paper import lost_seconds


def _line(t, offset):
    return Trajectory(t, np.stack([make_T(np.eye(3), [10.0 * ti + o, 0.0, 100.0]) for ti, o in zip(t, offset)]))


def test_lost_seconds_counts_the_time_above_50_m():
    t = np.arange(0.0, 100.0, 0.5)
    gt = _line(t, np.zeros_like(t))
    off = np.where((t >= 20.0) & (t < 32.0), 80.0, 10.0)  # 12 s at 80 m, the rest at 10 m
    assert abs(lost_seconds(_line(t, off), gt) - 12.0) < 1e-9
    assert lost_seconds(_line(t, np.full_like(t, 49.0)), gt) == 0.0
    # an estimate at other times than the reference is compared at its own times
    t2 = np.arange(0.0, 99.0, 0.1)
    assert abs(lost_seconds(_line(t2, np.where(t2 < 30.0, 60.0, 0.0)), gt) - 30.0) < 1e-6


def _two_site_tiny():
    """The tiny preset with a second site (a copy under another name) and a flight over it."""
    import dataclasses

    from aeromap_fg.sim.config import load_sim_config

    cfg = load_sim_config("tiny")
    site2 = dataclasses.replace(cfg.sites[0], name="tiny_site_b")
    flight2 = dataclasses.replace(cfg.flights[0], name="tiny_flight_b", site="tiny_site_b")
    return dataclasses.replace(cfg, sites=[*cfg.sites, site2], flights=[*cfg.flights, flight2])


def test_a_world_simulated_by_site_is_the_whole_world_and_cached(tmp_path):
    from aeromap_fg.io.hashing import sha256_file
    from aeromap_fg.pipeline.paper import simulate_by_site
    from aeromap_fg.stages.simulate import main as simulate_world

    sim = _two_site_tiny()
    world, record = simulate_by_site(sim, tmp_path / "cache", workers=1, progress=False)
    assert set(world["flights"]) == {"tiny_flight", "tiny_flight_b"} and set(record["site_keys"]) == {"tiny_site", "tiny_site_b"}
    # random streams are named by site and flight, so a site simulated alone is the whole world's
    whole = simulate_world(sim, tmp_path / "whole", seed=0, progress=False)
    for kind, files in (("flights", ("gt.tum", "frames/frames.csv")), ("sites", ("dem.tif", "satellite.tif"))):
        for name, path in whole[kind].items():
            for f in files:
                assert sha256_file(world[kind][name] / f) == sha256_file(path / f), (name, f)
    # again: every site from the cache, no job added
    jobs = sorted(p.name for p in (tmp_path / "cache").iterdir())
    again, record2 = simulate_by_site(sim, tmp_path / "cache", workers=1, progress=False)
    assert again == world and record2 == record and sorted(p.name for p in (tmp_path / "cache").iterdir()) == jobs


def test_the_online_tables_on_the_tiny_world_then_again_from_the_cache(tmp_path):
    from aeromap_fg.pipeline.paper import OnlinePaperConfig, run_paper_tables_online

    config = OnlinePaperConfig(sim="tiny", every=1, lags_s=(2.0,))
    summary = run_paper_tables_online(config, tmp_path, workers=1, progress=False)
    rows = summary["per_flight"]["tiny_flight"]
    assert {"ours + EKF/causal", "ours + iSAM2/smoothed", "Ref-Odom/causal"} <= set(rows)
    assert all(r["lost_s"] >= 0.0 and r["duration_s"] > 20.0 for r in rows.values())
    loop = summary["loop"]["tiny_flight"]
    assert sum(loop["statuses"].values()) == loop["frames"] > 0 and summary["world"]["site_keys"].keys() == {"tiny_site"}
    jobs = sorted(p.name for p in (tmp_path / "cache").iterdir())
    again = run_paper_tables_online(config, tmp_path, workers=1, progress=False)
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == jobs and again["per_flight"] == summary["per_flight"]


def test_the_odometry_noise_model_reaches_the_replays_and_their_record(tmp_path):
    import yaml

    from aeromap_fg.backend.simulate import survey_flight
    from aeromap_fg.io.trajectory import read_tum, write_tum
    from aeromap_fg.pipeline.paper import fuse_job

    gt = survey_flight(duration_s=30.0, rate_hz=30.0)
    write_tum(tmp_path / "gt.tum", gt.timestamps, gt.poses)
    ends = {}
    for model in ("density", "per_step"):
        out = tmp_path / model
        params = {"gt": str(tmp_path / "gt.tum"), "flight": None, "flight_name": "f", "site": None, "backend": "paper",
                  "odometry_seed": 0, "odometry_noise_model": model, "label": "Ref-Odom", "estimator": "ekf",
                  "measurements": None, "odometry": "ref-odom", "overrides": None}
        fuse_job(params, out)
        assert yaml.safe_load((out / "run" / "config.yaml").read_text())["odometry_noise_model"] == model
        ends[model] = np.linalg.norm(read_tum(out / "run" / "causal.tum").positions[-1] - gt.positions[-1])
    # 900 steps at 30 Hz: per step, beta drifts sqrt(30) times as far as the density model's
    assert ends["per_step"] > ends["density"]


def test_the_lift_flags_become_front_end_overrides_only_off_their_default():
    import argparse

    from aeromap_fg.benchmarks.paper_tables import _lift
    from aeromap_fg.frontend.config import LocalizerConfig

    assert _lift(argparse.Namespace(building_lift="drop", vegetation_lift="drop")) == {}  # the defaults add no override
    both = _lift(argparse.Namespace(building_lift="dsm", vegetation_lift="dsm"))
    assert both == {"building_lift": "dsm", "vegetation_lift": "dsm"}
    assert _lift(argparse.Namespace(building_lift="drop", vegetation_lift="dsm")) == {"vegetation_lift": "dsm"}
    assert LocalizerConfig.from_mapping(both).vegetation_lift == "dsm"


def test_the_wide_search_flag_and_its_resolved_job_key(monkeypatch, tmp_path):
    import dataclasses

    import pytest

    from aeromap_fg.baselines.retrieval import WideRetrievalConfig
    from aeromap_fg.benchmarks import paper_tables
    from aeromap_fg.errors import ConfigError, InputError
    from aeromap_fg.pipeline import paper
    from aeromap_fg.pipeline.online import WideSearchConfig

    # the key holds every resolved field (a changed default recomputes), the retrieval's too
    key = paper._resolved_wide_search({"candidates": 2})
    assert key == {**dataclasses.asdict(WideSearchConfig(enabled=True, candidates=2)),
                   "retrieval": dataclasses.asdict(WideRetrievalConfig())}
    assert paper._resolved_wide_search(None) is None
    with pytest.raises(ConfigError, match="unknown"):
        paper._resolved_wide_search({"radius_m": 5.0})
    seen = []

    def record(config, work, **kwargs):
        seen.append(config.wide_search)
        raise InputError("stop here")

    monkeypatch.setattr(paper, "run_paper_tables_online", record)
    for flag, wide in (([], None), (["--wide-search"], {})):
        assert paper_tables.main(["--online", "--out", str(tmp_path), *flag]) == 1 and seen[-1] == wide
