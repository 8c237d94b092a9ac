"""End to end on the simulator's tiny world: demo, online run, paper tables, retrieval baseline."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from aeromap_fg.io.measurements import read_measurements


@pytest.fixture(scope="module")
def world(tiny_world_seed0):
    return tiny_world_seed0  # the session's (tests/conftest.py): simulated once, copied where written to


def _copy_world(world, dest):
    src, _ = world
    shutil.copytree(src / "world", dest / "world")


def test_demo_on_tiny_world(world, tmp_path):
    from aeromap_fg.pipeline.demo import load_demo_config, run_demo

    _copy_world(world, tmp_path)
    config = load_demo_config("demo", {"sim": "tiny", "frontend_overrides": {"matcher": "sift"},
                                       "evaluation": {"lengths": [50, 100]}})
    result = run_demo(tmp_path, config, progress=False)
    assert result.seconds["simulate"] < 2.0  # the copied world is reused, not simulated again
    methods = result.metrics["methods"]
    for label in ("ekf/causal", "isam2/causal", "isam2/smoothed", "fixed-lag-5s/smoothed", "odometry-only/causal"):
        assert label in methods
    mean = {k: v["ape"]["mean"] for k, v in methods.items()}
    # the map updates bound the odometry's drift, and smoothing uses them in hindsight
    assert mean["ekf/causal"] < mean["odometry-only/causal"]
    assert mean["isam2/smoothed"] <= mean["ekf/causal"] + 1e-6
    report = (tmp_path / "report.md").read_text()
    assert "isam2/smoothed" in report and "rpe_vs_length.png" in report
    run = json.loads((tmp_path / "runs" / "ekf" / "run.json").read_text())
    assert run["inputs"]["measurements"]["sha256"] and (tmp_path / "runs" / "ekf" / "measurements.csv").is_file()
    assert (tmp_path / "config.yaml").is_file() and (tmp_path / "metrics.json").is_file()


def test_online_run_cli(world, tmp_path):
    import yaml

    from aeromap_fg.cli import main
    from aeromap_fg.io.measurements import read_measurements

    _, paths = world
    flight = next(iter(paths["flights"].values()))
    rc = main(["run", "--flight", str(flight), "--estimator", "isam2", "--matcher", "sift", "--latency", "0.5",
               "--wide-search", "--out", str(tmp_path / "online")])
    assert rc == 0
    header = (tmp_path / "online" / "measurements.csv").read_text().splitlines()[0]
    assert header.endswith(",search,search_rank,wide_candidates,wide_cpu_ms")  # the lost mode's columns
    assert yaml.safe_load((tmp_path / "online" / "config.yaml").read_text())["online"]["wide"]["enabled"] is True
    ms = read_measurements(tmp_path / "online" / "measurements.csv", include_failed=True)
    # a configured latency counts each localize call: the prior's search, then each wide candidate tried
    assert ms and all(abs(m.t_arrival - m.t_capture - 0.5 * (1 + m.extras.other["wide_candidates"])) < 1e-6 for m in ms)
    assert sum(m.status == "ok" for m in ms) >= len(ms) // 2
    metrics = json.loads((tmp_path / "online" / "metrics.json").read_text())
    assert metrics["isam2/causal"]["success_rate"] > 0.9


def test_retrieval_geometry_on_the_map_itself(world):
    """A nadir view cut from the map at a known pose and heading is retrieved to the stride."""
    from aeromap_fg.baselines.retrieval import RetrievalLocalizer
    from aeromap_fg.flight import Camera
    from aeromap_fg.lie import make_T
    from aeromap_fg.site import load_site

    _, paths = world
    site = load_site(next(iter(paths["sites"].values())))
    fx, n = 400.0, 480
    camera = Camera(n, n, np.array([[fx, 0, (n - 1) / 2], [0, fx, (n - 1) / 2], [0, 0, 1.0]]))
    loc = RetrievalLocalizer(site, camera)
    rng = np.random.default_rng(1)
    for _ in range(5):
        E, N = rng.uniform(-120, 120, 2)
        psi = rng.uniform(-np.pi, np.pi)
        ground = site.lift(np.array([E]), np.array([N]))[0, 2]
        agl = 120.0
        image = site.tile((E, N), n * agl / fx, n, yaw_rad=psi).image[..., :3]
        forward, left = np.array([np.sin(psi), np.cos(psi), 0]), np.array([-np.cos(psi), np.sin(psi), 0])
        T = make_T(np.column_stack([forward, left, [0, 0, 1]]), [E, N, ground + agl])
        prior = T.copy()
        prior[:2, 3] += rng.uniform(-35, 35, 2)
        m = loc.localize(image, 0.0, (0.0, 0.0, 0.0), prior)
        assert m.status == "ok"
        assert np.linalg.norm(m.T_world_body[:2, 3] - T[:2, 3]) < 1.5 * loc.config.stride_m  # within a grid cell


def test_retrieval_on_rendered_frames_beats_the_prior(world):
    from aeromap_fg.baselines.retrieval import RetrievalLocalizer
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.priors import interpolate_pose
    from aeromap_fg.site import load_site

    _, paths = world
    flight = load_flight(next(iter(paths["flights"].values())))
    loc = RetrievalLocalizer(load_site(flight.site_path), flight.camera)
    errors_prior, errors = [], []
    rng = np.random.default_rng(0)
    for frame in flight.frames:
        T = interpolate_pose(flight.gt.timestamps, flight.gt.poses, frame.t)
        prior = T.copy()
        prior[:2, 3] += rng.normal(0, 20.0, 2)
        m = loc.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, prior)
        errors_prior.append(np.linalg.norm(prior[:2, 3] - T[:2, 3]))
        errors.append(np.linalg.norm(m.T_world_body[:2, 3] - T[:2, 3]) if m.status == "ok" else np.inf)
    # a weak baseline across the appearance gap, but better than the prior it starts from
    assert np.median(errors) < np.median(errors_prior)


def test_paper_tables_quick_on_tiny(world, tmp_path):
    from aeromap_fg.pipeline.paper import PaperConfig, run_paper_tables

    _copy_world(world, tmp_path)
    # no figures: this test checks the tables (the evaluation's figures have their own tests)
    config = PaperConfig(sim="tiny", vo=False, lags_s=(2.0,), frontend_overrides={"matcher": "sift"}, single_frame_every=4,
                         plots=False)
    summary = run_paper_tables(config, tmp_path, workers=1, progress=False)
    assert set(summary["single_frame"]) == {"homography (2D map)", "footprint DEM-PnP", "dense DEM-PnP, no OSM mask",
                                            "ours (OSM mask)", "retrieval"}
    # every single-frame row is on the same frames; the trajectory rows fuse ours at every frame
    assert len({s["frames"] for s in summary["single_frame"].values()}) == 1
    fused = read_measurements(tmp_path / "runs" / "tiny_flight" / "ours-ekf" / "measurements.csv", include_failed=True)
    assert len(fused) > summary["single_frame"]["ours (OSM mask)"]["frames"]
    rows = summary["trajectory"]
    assert {"Ref-Odom/causal", "ours + EKF/causal", "ours + iSAM2/smoothed", "ours + fixed-lag 2 s/smoothed",
            "retrieval + EKF/causal"} <= set(rows)
    assert rows["ours + EKF/causal"]["ape"]["mean"] < rows["Ref-Odom/causal"]["ape"]["mean"]
    # a re-run is served from the cache
    again = run_paper_tables(config, tmp_path, workers=1, progress=False)
    assert again["trajectory"]["ours + EKF/causal"]["ape"]["mean"] == pytest.approx(rows["ours + EKF/causal"]["ape"]["mean"])


def test_sweep_cli_on_a_dask_local_cluster(world, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed ([test] extra)")
    import yaml

    from aeromap_fg.cli import main

    _copy_world(world, tmp_path)
    spec = {"world": "tiny", "frontend_overrides": {"matcher": "sift"}, "seeds": [0, 1],
            "configs": {"paper": {"preset": "paper"}, "loose-gate": {"preset": "paper", "overrides": {"gate": {"chi2": 30.0}}}},
            "estimators": {"ekf": {"estimator": "ekf"}, "isam2": {"estimator": "isam2"}},
            # tables and metrics only: this test checks the fan-out and the cache; the figures of a
            # runs tree (most of the evaluation's time, twice here) are tested in tests/evaluation
            "evaluation": {"lengths": [50, 100], "plots": False}}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        rc = main(["sweep", "--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path), "--scheduler", cluster.scheduler_address])
    assert rc == 0
    metrics = json.loads((tmp_path / "evaluation" / "metrics.json").read_text())
    assert {"ekf [paper]/causal", "isam2 [loose-gate]/smoothed"} <= set(metrics["methods"])
    assert len(metrics["flights"]) == 2  # one flight x two odometry seeds
    assert len(list((tmp_path / "runs").glob("*/*/*/*/run.json"))) == 1 * 2 * 2 * 2
    # the same sweep again, locally: everything comes from the cache
    rc = main(["sweep", "--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path), "--workers", "1"])
    assert rc == 0
