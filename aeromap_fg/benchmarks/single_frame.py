"""Single-frame benchmark: the paper's single-frame rows, success within 50 m, mean and p95 3D
error, per method (``python -m aeromap_fg.benchmarks.single_frame``, ``aeromap-fg bench single_frame``).

Methods (one ``Localizer`` config each, same frames, same seeded priors):
``homography`` (flat-map homography decomposed with K), ``footprint-pnp`` (four lifted
footprint corners), ``dem-pnp`` (dense DEM-PnP without the OSM mask) and ``ours`` (dense
DEM-PnP with the OSM mask; ``ours+lean-sweep``: the mask also swept along the map's
building lean for 30 m roofs, for sites that declare their ``satellite_view``).  A frame counts as a success when it is localized and its
3D position error is at most ``success_m``; mean / median / p95 are over localized frames.

    python -m aeromap_fg.benchmarks.single_frame flights --flight runs/terra3d/flight_* --every 5 --out runs/single_frame.json
    python -m aeromap_fg.benchmarks.single_frame solvers --out results/single_frame/pnp_solvers.json   # the PnP solver choice
    python -m aeromap_fg.benchmarks.single_frame subset --out runs/terra3d_subset          # simulate the documented subset

``subset`` simulates a documented, time-bounded subset of the ``terra3d`` preset: the
sites named by ``--sites`` cut to ``--site-m`` metres, the first flight of each cut to
``--length-m`` metres, map-update frames at ``--frame-rate`` Hz (all else as in the preset).

``solvers`` compares the RANSAC-PnP back ends (``aeromap_fg.frontend.pnp.SOLVERS``) on
synthetic 2D-3D sets (a nadir camera 300 m over relief, ``--sigma`` px noise, ``--outliers`` ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from aeromap_fg.benchmarks._frames import load_frames
from aeromap_fg.io.files import write_json

METHODS = {
    "homography": {"pose_solver": "homography"},
    "footprint-pnp": {"pose_solver": "footprint-pnp"},
    "dem-pnp": {"osm_mask": False, "vegetation_mask": False},
    "ours": {"osm_mask": True},
    # the OSM mask swept along the orthophoto's building lean (site satellite_view) for 30 m roofs
    "ours+lean-sweep": {"osm_mask": True, "osm_lean_height_m": 30.0},
}


def vegetation_from_truth(site) -> np.ndarray | None:
    """The simulator's tree crowns (truth/: surface - DEM - buildings > 1.5 m) as a vegetation
    raster, for sites written before the simulator wrote ``vegetation.tif``; None without truth/."""
    import rasterio

    def read_raster(path):
        with rasterio.open(path) as src:
            return src.read(1).astype(np.float64)

    truth = Path(site.path) / "truth" if getattr(site, "path", None) else None
    if truth is None or not (truth / "dsm.tif").is_file() or not (truth / "building_height.tif").is_file():
        return None
    dsm, bh = read_raster(truth / "dsm.tif"), read_raster(truth / "building_height.tif")
    return (np.asarray(dsm) - np.asarray(site.dem) - np.nan_to_num(np.asarray(bh)) > 1.5) & ~(np.nan_to_num(np.asarray(bh)) > 0)


#: tighter success radii reported next to ``success_m``: a pose 40 m off still "succeeds" at 50 m
SUCCESS_RADII_M = (5.0, 10.0, 20.0)
#: a localized frame further off than this is a wrong answer
WRONG_RADII_M = (20.0,)


def stats(errors: np.ndarray, n_frames: int, success_m: float) -> dict:
    """Success (over all frames) at ``success_m`` and the tighter radii, wrong answers, error statistics over localized frames."""
    ok = errors[np.isfinite(errors)]
    return {
        "frames": n_frames,
        "localized": int(len(ok)),
        "success_rate": float(np.sum(ok <= success_m) / max(n_frames, 1)),
        "success_rate_at_m": {f"{r:g}": float(np.sum(ok <= r) / max(n_frames, 1)) for r in (*SUCCESS_RADII_M, success_m)},
        # wrong answers: poses handed to the back end although they are this far off (a refusal would be better)
        "wrong_rate_beyond_m": {f"{r:g}": float(np.sum(ok > r) / max(n_frames, 1)) for r in WRONG_RADII_M},
        "mean_m": float(np.mean(ok)) if len(ok) else None,
        "median_m": float(np.median(ok)) if len(ok) else None,
        "p95_m": float(np.percentile(ok, 95)) if len(ok) else None,
        "mean_success_m": float(np.mean(ok[ok <= success_m])) if np.any(ok <= success_m) else None,
    }


def shared_matcher(name: str, threads: int | None, settings: dict):
    """The one matcher every method uses (its caches are shared), with the settings'
    ``matcher_config`` (a Localizer handed a matcher ignores its own config's) and ``threads``."""
    from aeromap_fg.frontend.matchers import make_matcher

    return make_matcher(name, **{"num_threads": threads, **(settings.get("matcher_config") or {})})


def bench_settings(args) -> dict:
    """The front-end settings every method starts from: the ``--config`` preset's keys, then
    ``--set``; fills ``args.matcher`` / ``args.adapter`` from them when not given (else sift / none)."""
    from aeromap_fg.config import load_yaml, resolve_preset
    from aeromap_fg.stages.localize import merge_frontend

    preset = load_yaml(resolve_preset(args.config, "frontend")) if args.config else {}
    # another --matcher than the preset's starts from its own defaults (merge_frontend)
    settings = merge_frontend(preset, {**({"matcher": args.matcher} if args.matcher else {}), **dict(args.set or [])})
    args.matcher = args.matcher or settings.get("matcher", "sift")
    args.adapter = args.adapter or settings.get("adapter", "none")
    return settings


def run_flights(args) -> dict:
    """Every method (one Localizer config each) over the same frames and seeded priors."""
    from aeromap_fg.frontend.localizer import Localizer

    groups = load_frames(args.flight, args.every, args.limit, args.prior_sigma, args.heading_sigma, args.seed, args.site, args.offset,
                         args.metadata_heading)
    settings = bench_settings(args)
    matcher = shared_matcher(args.matcher, args.threads, settings)
    methods = {name: dict(cfg) for name, cfg in METHODS.items() if name in args.methods}
    for solver in args.solvers or []:
        methods[f"ours[{solver}]"] = {"osm_mask": True, "pnp_solver": solver}
    from aeromap_fg.frontend.covariance import nees

    results = {}
    for name, cfg in methods.items():
        errors, statuses, ms, nees_values, per_frame = [], {}, [], [], []
        cpu = []
        for flight, site, items in groups:
            if args.vegetation_from_truth and not np.any(getattr(site, "vegetation", None)):
                veg = vegetation_from_truth(site)
                if veg is not None:
                    site.vegetation = veg
            base = {**settings, "matcher": args.matcher, "adapter": args.adapter}
            if args.osm_dilate_m is not None:
                base["osm_dilate_m"] = args.osm_dilate_m
            loc = Localizer(site, flight.camera, {**base, **cfg}, matcher=matcher)
            for frame, T_true, prior in items:
                image = flight.read_image(frame)
                c0 = time.process_time()
                kwargs = {}
                if args.prior_cov:  # as the offline ``localize`` passes it
                    from aeromap_fg.frontend.priors import prior_covariance

                    kwargs["prior_cov"] = prior_covariance(prior, args.prior_sigma, args.heading_sigma)
                m = loc.localize(image, frame.t, frame.gimbal_rpy_deg, prior, **kwargs)
                cpu.append(1000 * (time.process_time() - c0))
                statuses[m.status] = statuses.get(m.status, 0) + 1
                ms.append(m.extras.get("ms_total", 0.0))
                errors.append(np.linalg.norm(m.T_world_body[:3, 3] - T_true[:3, 3]) if m.status == "ok" else np.inf)
                per_frame.append({"flight": flight.name, "t": float(frame.t), "status": m.status,
                                  "error_m": float(errors[-1]) if np.isfinite(errors[-1]) else None,
                                  **{k: int(m.extras.get(k, 0) or 0) for k in ("n_raw", "n_masked", "n_inliers")},
                                  **{k: m.extras.get(k) for k in ("match_gsd_m", "search_mode", "search_tiles", "yaw_hypotheses", "rectification",
                                                                   "yaw_offset_deg", "n_vegetation", "ms_matching", "ms_total") if k in m.extras},
                                  "cpu_ms": cpu[-1]})
                if m.status == "ok":
                    nees_values.append(nees(m.T_world_body, T_true, m.cov_xi))
        r = stats(np.array(errors), len(errors), args.success_m)
        # NEES of the raw covariance (6 = consistent): the factor the back end has to calibrate
        r.update(statuses=statuses, ms_per_frame=float(np.mean(ms)), cpu_ms_per_frame=float(np.mean(cpu)) if cpu else None,
                 median_nees=float(np.median(nees_values)) if nees_values else None, per_frame=per_frame)
        results[name] = r
        print(f"{name:22s} success {r['success_rate']:6.1%}  mean {r['mean_m'] or float('nan'):7.2f} m  p95 {r['p95_m'] or float('nan'):7.2f} m  "
              f"{r['ms_per_frame']:5.0f} ms/frame  {statuses}", flush=True)
    return {"dataset": "flights", "load_average": list(os.getloadavg()), "flights": [str(f) for f in args.flight], "every": args.every, "offset": args.offset, "limit": args.limit,
            "matcher": args.matcher, "adapter": args.adapter, "config": args.config, "settings": settings, "osm_dilate_m": args.osm_dilate_m, "prior_sigma_m": args.prior_sigma,
            "heading_sigma_deg": args.heading_sigma, "prior_cov": args.prior_cov, "metadata_heading": args.metadata_heading,
            "vegetation_from_truth": args.vegetation_from_truth, "success_m": args.success_m, "seed": args.seed, "results": results}


def synthetic_scene(rng, n, outliers, sigma):
    """A nadir camera 300 m over relief, ``n`` 2D-3D matches with ``sigma`` px noise, the first ``outliers`` share replaced."""
    from scipy.spatial.transform import Rotation

    from aeromap_fg.lie import make_T

    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    R = Rotation.from_euler("xyz", [np.pi + rng.normal(0, 0.05), rng.normal(0, 0.05), rng.uniform(0, 2 * np.pi)]).as_matrix()
    T = make_T(R, np.array([1500.0, -2300.0, 700.0]) + rng.normal(0, 5, 3))
    uv = np.c_[rng.uniform(0, 640, n), rng.uniform(0, 480, n)]
    depth = 300 + rng.normal(0, 20, n)
    X = np.c_[(uv[:, 0] - 319.5) / 500 * depth, (uv[:, 1] - 239.5) / 500 * depth, depth] @ R.T + T[:3, 3]
    obs = uv + rng.normal(0, sigma, (n, 2))
    k = int(outliers * n)
    obs[:k] = np.c_[rng.uniform(0, 640, k), rng.uniform(0, 480, k)]
    return K, T, X, obs


def run_solvers(args) -> dict:
    """Each RANSAC-PnP solver on the same synthetic scenes per outlier ratio."""
    from aeromap_fg.frontend.covariance import nees, pose_error_xi
    from aeromap_fg.frontend.pnp import SOLVERS, solve_pnp

    results = {}
    for outliers in args.outliers:
        for solver in SOLVERS:
            rng = np.random.default_rng(args.seed)
            fails, errs, rots, nes, ms = 0, [], [], [], []
            for trial in range(args.trials):
                K, T, X, obs = synthetic_scene(rng, args.points, outliers, args.sigma)
                t0 = time.perf_counter()
                r = solve_pnp(obs, X, K, solver=solver, seed=trial)
                ms.append(1000 * (time.perf_counter() - t0))
                if r is None or np.linalg.norm(r.T_world_camera[:3, 3] - T[:3, 3]) > 10.0:
                    fails += 1
                    continue
                errs.append(np.linalg.norm(r.T_world_camera[:3, 3] - T[:3, 3]))
                rots.append(np.degrees(np.linalg.norm(pose_error_xi(r.T_world_camera, T)[:3])))
                nes.append(nees(r.T_world_camera, T, r.cov_camera))
            key = f"{solver}|{outliers:.2f}"
            results[key] = {"solver": solver, "outlier_ratio": outliers, "trials": args.trials, "failures": fails,
                            "mean_position_error_m": float(np.mean(errs)) if errs else None,
                            "mean_rotation_error_deg": float(np.mean(rots)) if rots else None,
                            "mean_nees": float(np.mean(nes)) if nes else None, "ms_per_solve": float(np.mean(ms))}
            r = results[key]
            print(f"{solver:14s} outliers {outliers:4.0%}  failures {fails:3d}/{args.trials}  pos {r['mean_position_error_m'] or float('nan'):6.3f} m  "
                  f"NEES {r['mean_nees'] or float('nan'):5.2f}  {r['ms_per_solve']:6.1f} ms", flush=True)
    return {"dataset": "synthetic-pnp", "points": args.points, "sigma_px": args.sigma, "trials": args.trials, "seed": args.seed,
            "results": results}


SUBSET_SITES = "t3d_dense_core,t3d_old_town,t3d_hills_town,t3d_sparse_rural"


def simulate_subset(args) -> dict:
    """Write a cut-down terra3d config (see the module docstring) and simulate it."""
    import yaml

    from aeromap_fg.cli import main as cli_main
    from aeromap_fg.config import load_yaml, resolve_preset

    cfg = load_yaml(resolve_preset("terra3d", "sim"))
    keep = args.sites
    sites = [dict(s, size_m=[args.site_m, args.site_m]) for s in cfg["sites"] if s["name"] in keep]
    flights = []
    for site in sites:
        first = next(f for f in cfg["flights"] if f["site"] == site["name"])
        flights.append(dict(first, length_m=args.length_m, frame_rate_hz=args.frame_rate))
    cfg.update(name="terra3d_subset", sites=sites, flights=flights)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "terra3d_subset.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    rc = cli_main(["simulate", "--config", str(path), "--out", str(args.out), "--no-progress"])
    return {"config": str(path), "rc": rc, "flights": [f["name"] for f in flights]}


def print_table(report: dict) -> None:
    """The markdown table of a flights or solvers report."""
    if report["dataset"] == "synthetic-pnp":
        print("\n| solver | outliers | failures | mean pos. error (m) | mean NEES (6 = consistent) | ms/solve |")
        print("|---|---|---|---|---|---|")
        for r in report["results"].values():
            f = lambda v, d=3: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
            print(f"| {r['solver']} | {r['outlier_ratio']:.0%} | {r['failures']}/{r['trials']} | {f(r['mean_position_error_m'])} | "
                  f"{f(r['mean_nees'], 2)} | {r['ms_per_solve']:.1f} |")
        return
    radii = " | ".join(f"<= {r:g} m" for r in SUCCESS_RADII_M)
    wrong = " | ".join(f"localized, > {r:g} m off" for r in WRONG_RADII_M)
    print(f"\n| method | success (<= {report['success_m']:g} m) | {radii} | localized | {wrong} | mean 3D error (m) | p95 (m) | median NEES | ms/frame |")
    print("|---|---|" + "---|" * (len(SUCCESS_RADII_M) + len(WRONG_RADII_M)) + "---|---|---|---|---|")
    for name, r in report["results"].items():
        f = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        at = " | ".join(f"{r['success_rate_at_m'][f'{x:g}']:.1%}" for x in SUCCESS_RADII_M) if "success_rate_at_m" in r else " | ".join("-" for _ in SUCCESS_RADII_M)
        off = " | ".join(f"{r['wrong_rate_beyond_m'][f'{x:g}']:.1%}" if "wrong_rate_beyond_m" in r else "-" for x in WRONG_RADII_M)
        print(f"| {name} | {r['success_rate']:.2%} | {at} | {r['localized']}/{r['frames']} | {off} | {f(r['mean_m'])} | {f(r['p95_m'])} | "
              f"{f(r.get('median_nees'))} | {r['ms_per_frame']:.0f} |")


def frontend_setting(text: str) -> tuple[str, object]:
    """``"KEY=VALUE"`` -> (key, YAML-parsed value), for ``--set``."""
    import yaml

    key, eq, value = text.partition("=")
    if not eq or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), yaml.safe_load(value)


def main(argv: list[str] | None = None) -> int:
    """Run one sub-command (flights, solvers, subset)."""
    p = argparse.ArgumentParser(prog="python -m aeromap_fg.benchmarks.single_frame", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    f = sub.add_parser("flights")
    f.add_argument("--flight", nargs="+", required=True)
    f.add_argument("--site")
    f.add_argument("--methods", default=",".join(METHODS), type=lambda s: s.split(","))
    f.add_argument("--solvers", type=lambda s: s.split(","), help="also run 'ours' with each of these PnP solvers")
    f.add_argument("--config", default=None, help="a front-end preset (configs/frontend/NAME.yaml) or YAML the methods start from")
    f.add_argument("--matcher", default=None, help="default: the preset's, else sift")
    f.add_argument("--adapter", default=None, help="default: the preset's, else none")
    f.add_argument("--every", type=int, default=5)
    f.add_argument("--offset", type=int, default=0, help="start at this frame (held-out splits: tune on one offset, report another)")
    f.add_argument("--limit", type=int)
    f.add_argument("--prior-sigma", type=float, default=20.0)
    f.add_argument("--heading-sigma", type=float, default=5.0)
    f.add_argument("--success-m", type=float, default=50.0)
    f.add_argument("--osm-dilate-m", type=float, help="building-mask dilation (default: the localizer's)")
    f.add_argument("--set", action="append", type=frontend_setting, metavar="KEY=VALUE",
                   help="a front-end setting for every method (LocalizerConfig key, YAML value), e.g. yaw_check_inliers=0")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--metadata-heading", action="store_true", help="prior heading = the frame's recorded heading_deg where it has one")
    f.add_argument("--prior-cov", action="store_true", help="pass the priors' covariance (--prior-sigma, --heading-sigma) as `localize` does")
    f.add_argument("--vegetation-from-truth", action="store_true",
                   help="sites without a vegetation layer: take the simulator's tree crowns from truth/ (measurement only)")
    f.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "1")))
    f.add_argument("--out", type=Path)
    s = sub.add_parser("solvers")
    s.add_argument("--outliers", default="0.3,0.6,0.8,0.85", type=lambda v: [float(x) for x in v.split(",")])
    s.add_argument("--points", type=int, default=150)
    s.add_argument("--sigma", type=float, default=1.0)
    s.add_argument("--trials", type=int, default=100)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", type=Path)
    b = sub.add_parser("subset")
    b.add_argument("--sites", default=SUBSET_SITES, type=lambda v: v.split(","))
    b.add_argument("--site-m", type=float, default=1400.0)
    b.add_argument("--length-m", type=float, default=1200.0)
    b.add_argument("--frame-rate", type=float, default=0.5)
    b.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if args.what == "subset":
        print(json.dumps(simulate_subset(args), indent=2))
        return 0
    report = run_flights(args) if args.what == "flights" else run_solvers(args)
    report["command"] = "python -m aeromap_fg.benchmarks.single_frame " + " ".join(sys.argv[1:] if argv is None else argv)
    print_table(report)
    if args.out:
        print(f"wrote {write_json(args.out, report, indent=2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
