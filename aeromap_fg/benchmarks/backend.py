"""Back-end benchmark: a UAV-Terra3D-scale replay through ekf, fixed-lag and isam2.

134 minutes of survey flight (~55 km), odometry at 30 Hz (ref-odom, the paper's noise),
pose measurements at 1 Hz (3 m / 1 deg, 5% gross outliers) arriving 0.2-1.0 s late.
The simulated inputs are made once and cached as arrays (``--cache``); each estimator
then runs in its own process that reads them (the "inputs" time), replays them
(per-update times are CPU time, ``time.process_time``; the totals both wall and CPU)
and writes its outputs as ``aeromap-fg fuse`` does, a run directory (the "outputs"
time; into a scratch directory).  Reports per-update p50 / p95 / max (pose
updates) and odometry-step means, the cost of the last tenth of the flight against the
first tenth, peak memory, the error and consistency (ANEES) of the outputs, and with
``--compare-dir`` the position difference to an earlier run's outputs.

    python -m aeromap_fg.benchmarks.backend            # full replay (docs/backend_speed.md)
    python -m aeromap_fg.benchmarks.backend --quick    # 10 minutes of flight
    python -m aeromap_fg.benchmarks.backend --lockout  # gate lock-out and re-acquisition on the
                                                       # real trajectories in ../shared/data/trajectories
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import queue
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def _rss_mb(field: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _cache_path(args) -> Path:
    # per_step inputs keep their old name (the issue-17 figures were measured on them)
    noise = "" if args.odometry_noise_model == "per_step" else f"_{args.odometry_noise_model}"
    return Path(args.cache) / (f"inputs_{args.minutes:g}min_{args.rate:g}hz_out{args.outliers:g}_seed{args.seed}{noise}.npz")


def make_inputs(args) -> Path:
    """Simulate the flight, its odometry and measurements once; store them as arrays."""
    from aeromap_fg.backend.simulate import simulate_measurements, survey_flight
    from aeromap_fg.odometry import ref_odometry

    path = _cache_path(args)
    if path.exists():
        return path
    gt = survey_flight(duration_s=args.minutes * 60.0, rate_hz=args.rate, seed=args.seed)
    steps = ref_odometry(gt, seed=args.seed + 1, noise_model=args.odometry_noise_model)
    meas = simulate_measurements(gt, rate_hz=1.0, sigma_pos_m=3.0, sigma_rot_deg=1.0, delay_s=(0.2, 1.0),
                                 outlier_fraction=args.outliers, seed=args.seed + 2, start_s=0.37)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, gt_t=gt.timestamps, gt_T=gt.poses,
             odo_t_from=np.array([s.t_from for s in steps]), odo_t_to=np.array([s.t_to for s in steps]),
             odo_T=np.array([s.T_from_to for s in steps]), odo_cov=np.array([s.cov_xi for s in steps]),
             m_t=np.array([m.t_capture for m in meas]), m_arrival=np.array([m.arrival for m in meas]),
             m_T=np.array([m.T_world_body for m in meas]), m_cov=np.array([m.cov_xi for m in meas]))
    os.replace(tmp, path)
    return path


def _array_dir(path: Path) -> Path:
    """The cache's arrays as one ``.npy`` file each (memory-mapped by ``read_inputs``), made
    from the ``.npz`` once (reading an npz checks every member's CRC and copies it, every
    process).  ``done`` names the npz's size and modification time: a regenerated npz is
    unpacked again, never read through a stale copy."""
    import shutil

    path = Path(path)
    d = path.with_suffix(".arrays")
    st = path.stat()
    stamp = f"{st.st_size} {st.st_mtime_ns}"
    if not (d / "done").exists() or (d / "done").read_text() != stamp:
        tmp = d.with_suffix(".arrays.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        with np.load(path) as z:
            for k in z.files:
                np.save(tmp / f"{k}.npy", z[k])
        (tmp / "done").write_text(stamp)
        shutil.rmtree(d, ignore_errors=True)
        os.replace(tmp, d)
    return d


def read_inputs(path: Path):
    """(reference trajectory, odometry as one OdometryBlock, measurements) from the cache.

    The arrays are memory-mapped copy-on-write: pages are read as the replay first touches
    them (in its checks), and the odometry block takes them without a copy."""
    from aeromap_fg.backend.base import OdometryBlock
    from aeromap_fg.io.trajectory import Trajectory
    from aeromap_fg.types import PoseMeasurement

    d = _array_dir(path)
    z = {f.stem: np.asarray(np.load(f, mmap_mode="c")) for f in d.glob("*.npy")}  # plain ndarrays on the map
    gt = Trajectory(z["gt_t"], z["gt_T"])
    odo = OdometryBlock(z["odo_t_from"], z["odo_t_to"], z["odo_T"], z["odo_cov"], copy=False)
    meas = [PoseMeasurement(float(t), T, C, float(a)) for t, a, T, C in zip(z["m_t"], z["m_arrival"], z["m_T"], z["m_cov"])]
    return gt, odo, meas


def _tenths(samples: np.ndarray) -> dict:
    n = len(samples)
    if n < 20:
        return {"first_ms": None, "last_ms": None, "ratio": None}
    k = n // 10
    first, last = samples[:k].mean() * 1e3, samples[-k:].mean() * 1e3
    return {"first_ms": float(first), "last_ms": float(last), "ratio": float(last / first)}


def _worker(name: str, args, inputs: Path, out: queue.Queue) -> None:
    from aeromap_fg.backend import fuse, make_estimator
    from aeromap_fg.config import merge
    from aeromap_fg.io.rundir import write_run_files
    from aeromap_fg.types import Estimate

    t_in, c_in = time.perf_counter(), time.process_time()
    gt, steps, meas = read_inputs(inputs)
    inputs_s, inputs_cpu = time.perf_counter() - t_in, time.process_time() - c_in
    rss0 = _rss_mb("VmRSS")
    cfg: dict = {"fixed_lag": {"lag_s": args.lag}}
    if args.keyframe_interval is not None:
        cfg["keyframe_interval_s"] = args.keyframe_interval
    cfg = merge(cfg, json.loads(args.overrides)) if args.overrides else cfg
    est = make_estimator(name, cfg)
    est.timer = time.process_time  # per-update CPU time: the machine is shared
    t0, c0 = time.perf_counter(), time.process_time()
    res = fuse(meas, steps, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt, progress=args.progress)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    upd, odo = est.update_times()
    ec = np.linalg.norm(res.causal.positions - gt.positions, axis=1)
    es = np.linalg.norm(res.smoothed.positions - gt.positions, axis=1)
    s = res.stats
    # the outputs as ``aeromap-fg fuse`` writes them (a run directory: both TUM trajectories,
    # stats.json, config.yaml, the covariance CSVs, run.json), into a scratch directory
    with tempfile.TemporaryDirectory(prefix=f"backend_bench_{name}_") as run_dir:
        t_out, c_out = time.perf_counter(), time.process_time()
        write_run_files(run_dir, label=name, result=res, config=est.config, inputs={}, estimator=est)
        output_s, output_cpu = time.perf_counter() - t_out, time.process_time() - c_out
        output_files = {p.name: p.stat().st_size for p in Path(run_dir).iterdir()}
    if args.save_dir:  # the poses for --compare-dir of a later run (not part of the timed outputs)
        d = Path(args.save_dir)
        d.mkdir(parents=True, exist_ok=True)
        np.savez(d / f"{name}.npz", t=res.causal.timestamps, causal=res.causal.poses, smoothed=res.smoothed.poses)
    diff = None
    if args.compare_dir and (Path(args.compare_dir) / f"{name}.npz").exists():
        ref = np.load(Path(args.compare_dir) / f"{name}.npz")
        diff = {}
        for k, traj in (("causal", res.causal), ("smoothed", res.smoothed)):
            dd = np.linalg.norm(ref[k][:, :3, 3] - traj.positions, axis=1)
            diff[k] = {"mean_m": float(dd.mean()), "max_m": float(dd.max())}
    out.put({
        "estimator": name, "total_s": wall, "cpu_s": cpu, "inputs_s": inputs_s, "inputs_cpu_s": inputs_cpu,
        "output_s": output_s, "output_cpu_s": output_cpu, "output_files": output_files,
        "diff_to_reference": diff, "n_odometry": len(steps), "n_measurements": len(meas),
        "accepted": s["accepted"], "rejected": s["rejected"], "dropped_late": s["dropped_late"],
        "reanchors": s["reanchors"], "keys": s.get("keys"), "solver_updates": s.get("solver_updates"),
        "causal_window_s": s.get("causal_window_s"), "window_keys": s.get("window_keys"),
        "final_solve_s": s.get("final_solve_s"),
        "update_ms": s["update_ms"], "odometry_ms": s["odometry_ms"],
        "update_tenths": _tenths(upd), "odometry_tenths": _tenths(odo),
        "peak_rss_mb": _rss_mb("VmHWM"), "rss_before_mb": rss0,
        "causal_err_m": {"mean": float(ec.mean()), "p95": float(np.percentile(ec, 95)), "max": float(ec.max())},
        "smoothed_err_m": {"mean": float(es.mean()), "p95": float(np.percentile(es, 95)), "max": float(es.max())},
        "anees_causal": (s["nees"]["causal"] or {}).get("anees"),
        "anees_smoothed": (s["nees"]["smoothed"] or {}).get("anees"),
    })


def lockout_demo(out_path: Path) -> None:
    """ref-odom on georeferenced.tum and KITTI 00 with an optimistic covariance (3x the noise
    it claims) and a 20 s front-end outage: without re-acquisition the gate locks out."""
    from aeromap_fg.backend import fuse, make_estimator
    from aeromap_fg.backend.simulate import simulate_measurements
    from aeromap_fg.io.trajectory import read_tum
    from aeromap_fg.odometry import ref_odometry
    from aeromap_fg.odometry.file import read_trajectory_any
    from aeromap_fg.types import Estimate, OdometryStep

    base = REPO.parent / "shared" / "data" / "trajectories"
    trajs = {"georeferenced.tum": lambda: read_tum(base / "georeferenced.tum"),
             "KITTI_00_gt.txt": lambda: read_trajectory_any(base / "KITTI_00_gt.txt", times=base / "KITTI_00_gt_times.txt")}
    rows = []
    for tname, load in trajs.items():
        gt = load()
        for odo_name, scale in (("consistent", 1.0), ("3x optimistic", 3.0)):
            nominal = ref_odometry(gt, seed=1, noise_model="per_step")  # as results/backend/backend_lockout.md was made
            if scale == 1.0:
                steps = nominal
            else:
                noisy = ref_odometry(gt, seed=1, alpha=(0.15, 0.03, 0.15, 0.30), beta_p=0.15, beta_R_deg=1.5,
                                     noise_model="per_step")
                steps = [OdometryStep(a.t_from, a.t_to, b.T_from_to, a.cov_xi) for a, b in zip(nominal, noisy)]
            meas = simulate_measurements(gt, rate_hz=1.0, sigma_pos_m=3.0, sigma_rot_deg=1.0, seed=3)
            t_gap = gt.timestamps[0] + 0.4 * (gt.timestamps[-1] - gt.timestamps[0])
            meas = [m for m in meas if not (t_gap <= m.t_capture < t_gap + 20.0)]
            for name in ("ekf", "fixed-lag", "isam2"):
                for on in (False, True):
                    est = make_estimator(name, {"reacquire": {"enabled": on}})
                    r = fuse(meas, steps, est, Estimate(gt.timestamps[0], gt.poses[0]), gt=gt)
                    e = np.linalg.norm(r.causal.positions - gt.positions, axis=1)
                    rows.append({"trajectory": tname, "odometry": odo_name, "estimator": name, "reacquire": on,
                                 "mean_m": float(e.mean()), "final_m": float(e[-1]), "max_m": float(e.max()),
                                 "accepted": r.stats["accepted"], "rejected": r.stats["rejected"],
                                 "reanchors": r.stats["reanchors"], "n": len(meas)})
    print("| trajectory | odometry covariance | estimator | recovery | causal err mean / final / max m | accepted / rejected | re-anchorings |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['trajectory']} | {r['odometry']} | {r['estimator']} | {'on' if r['reacquire'] else 'off'} | "
              f"{r['mean_m']:.2f} / {r['final_m']:.2f} / {r['max_m']:.2f} | {r['accepted']} / {r['rejected']} | {r['reanchors']} |")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(rows, indent=2))
    print(f"wrote {out_path}")


def isam2_chain(n: int, relinearize: bool = True) -> dict:
    """GTSAM's own cost growth: a bare ``gtsam.ISAM2`` on a chain of ``n`` poses (between
    factor + prior per pose, one update each, the smoother's settings), no aeromap_fg code.
    Returns the mean CPU ms per update in the first and last tenth."""
    import gtsam

    from aeromap_fg.backend.config import Isam2Config

    c = Isam2Config()
    p = gtsam.ISAM2Params()
    p.setRelinearizeThreshold(c.relinearize_threshold)
    p.relinearizeSkip = c.relinearize_skip if relinearize else 10**9
    p.enablePartialRelinearizationCheck = c.partial_relinearization_check
    p.findUnusedFactorSlots = c.find_unused_factor_slots
    isam = gtsam.ISAM2(p)
    rng = np.random.default_rng(0)
    sig_r = np.r_[[0.017] * 3, [3.0] * 3]
    D = gtsam.Pose3(gtsam.Rot3.Yaw(0.01), np.array([7.0, 0.0, 0.0]))
    q_noise = gtsam.noiseModel.Diagonal.Sigmas(np.r_[[1e-3] * 3, [0.05] * 3])
    r_noise = gtsam.noiseModel.Diagonal.Sigmas(sig_r)
    g, v = gtsam.NonlinearFactorGraph(), gtsam.Values()
    g.add(gtsam.PriorFactorPose3(0, gtsam.Pose3(), r_noise))
    v.insert(0, gtsam.Pose3())
    isam.update(g, v)
    truth, times = gtsam.Pose3(), []
    for i in range(1, n):
        truth = truth.compose(D)
        g, v = gtsam.NonlinearFactorGraph(), gtsam.Values()
        g.add(gtsam.BetweenFactorPose3(i - 1, i, D, q_noise))
        v.insert(i, isam.calculateEstimatePose3(i - 1).compose(D))
        g.add(gtsam.PriorFactorPose3(i, truth.compose(gtsam.Pose3.Expmap(rng.normal(size=6) * sig_r)), r_noise))
        c0 = time.process_time()
        isam.update(g, v)
        times.append(time.process_time() - c0)
    return {"n": n, "relinearize": relinearize, **_tenths(np.asarray(times))}


def _fmt(x, f="{:.3f}"):
    return "-" if x is None else f.format(x)


def _window_text(r: dict) -> str:
    """``isam2``'s causal window (s, keys in it at the end) and final solve (s); '-' elsewhere."""
    if r.get("final_solve_s") is None:
        return "-"
    w = "whole tree" if r.get("causal_window_s") is None else f"{r['causal_window_s']:g} ({r.get('window_keys')})"
    return f"{w} / {r['final_solve_s']:.2f}"


def _table(rows: list[dict], ref: dict) -> list[str]:
    lines = ["| estimator | replay s (CPU s) | before s (CPU s) | inputs / outputs s | pose upd p50 / p95 / max ms | "
             "odom step mean ms | last/first tenth (upd, odom) | keys / solver updates | peak RSS MB | "
             "causal err mean m (before) | smoothed err mean m (before) | diff to --compare-dir causal / smoothed mean (max) m | "
             "ANEES causal / smoothed | acc / rej | causal window s (keys) / final solve s |", "|" + "---|" * 15]
    for r in rows:
        u, o = r["update_ms"], r["odometry_ms"]
        b = ref.get(r["estimator"])
        d = r["diff_to_reference"]
        dtxt = "-" if d is None else (f"{d['causal']['mean_m']:.1e} ({d['causal']['max_m']:.1e}) / "
                                      f"{d['smoothed']['mean_m']:.1e} ({d['smoothed']['max_m']:.1e})")
        before = "-" if b is None else f"{b['total_s']:.1f} ({b['cpu_s']:.1f})"
        lines.append(
            f"| {r['estimator']} | {r['total_s']:.1f} ({r['cpu_s']:.1f}) | {before} | "
            f"{r['inputs_s']:.1f} / {r['output_s']:.1f} | "
            f"{_fmt(u.get('p50'))} / {_fmt(u.get('p95'))} / {_fmt(u.get('max'), '{:.1f}')} | {_fmt(o.get('mean'), '{:.4f}')} | "
            f"{_fmt(r['update_tenths']['ratio'], '{:.2f}')}, {_fmt(r['odometry_tenths']['ratio'], '{:.2f}')} | "
            f"{r['keys'] if r['keys'] is not None else '-'} / {r['solver_updates'] if r.get('solver_updates') is not None else '-'} | "
            f"{r['peak_rss_mb']:.0f} | {r['causal_err_m']['mean']:.3f} ({'-' if b is None else format(b['causal_err_m']['mean'], '.3f')}) | "
            f"{r['smoothed_err_m']['mean']:.3f} ({'-' if b is None else format(b['smoothed_err_m']['mean'], '.3f')}) | {dtxt} | "
            f"{_fmt(r['anees_causal'], '{:.2f}')} / {_fmt(r['anees_smoothed'], '{:.2f}')} | {r['accepted']} / {r['rejected']} | "
            f"{_window_text(r)} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10 minutes of flight instead of 134")
    ap.add_argument("--minutes", type=float, default=None)
    ap.add_argument("--rate", type=float, default=30.0, help="odometry rate (Hz)")
    ap.add_argument("--lag", type=float, default=5.0, help="fixed-lag window (s)")
    ap.add_argument("--outliers", type=float, default=0.05)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--odometry-noise-model", choices=("per_step", "density"), default="per_step",
                    help="ref-odom's constant terms (default per_step: the inputs every figure of docs/backend_speed.md used)")
    ap.add_argument("--estimators", nargs="+", default=["ekf", "fixed-lag", "isam2"])
    ap.add_argument("--keyframe-interval", type=float, default=None,
                    help="keyframe_interval_s for the smoothers (default: the BackendConfig default)")
    ap.add_argument("--overrides", default=None, metavar="JSON",
                    help='backend config overrides, e.g. \'{"isam2": {"relinearize_skip": 10}}\'')
    ap.add_argument("--out", default="results/backend/backend_bench.json")
    ap.add_argument("--cache", default=str(REPO / "runs" / "backend_bench"),
                    help="where the simulated inputs are kept (made once per option set)")
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--save-dir", default=None, help="write each estimator's causal and smoothed poses (npz) here")
    ap.add_argument("--compare-dir", default=None, help="a --save-dir of an earlier run: print the position differences")
    ap.add_argument("--reference", default="results/backend/backend_bench_before.json",
                    help="JSON of an earlier run (same options): its mean errors and times are printed alongside")
    ap.add_argument("--lockout", action="store_true", help="run the gate lock-out demonstration instead")
    ap.add_argument("--isam2-chain", type=int, nargs="+", metavar="N", default=None,
                    help="instead: GTSAM's own update cost on a bare chain of N poses (first vs last tenth)")
    args = ap.parse_args(argv)
    if args.isam2_chain:
        rows = [isam2_chain(n, relin) for n in args.isam2_chain for relin in (True, False)]
        print("| poses | relinearisation | update CPU ms first tenth | last tenth | ratio |\n|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['n']} | {'on' if r['relinearize'] else 'off'} | {r['first_ms']:.3f} | {r['last_ms']:.3f} | {r['ratio']:.1f} |")
        out = Path(args.out).with_name("backend_bench_isam2_chain.json")
        out.write_text(json.dumps({"command": "python -m aeromap_fg.benchmarks.backend " + " ".join(argv if argv is not None else sys.argv[1:]),
                                   "load_average": os.getloadavg()[0], "rows": rows}, indent=2))
        print(f"wrote {out}")
        return 0
    if args.lockout:
        lockout_demo(Path(args.out).with_name("backend_lockout.json"))
        return 0
    if args.minutes is None:
        args.minutes = 10.0 if args.quick else 134.0
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by the workers: one core each
    t_sim = time.perf_counter()
    fresh = not _cache_path(args).exists()
    inputs = make_inputs(args)
    _array_dir(inputs)  # made once with the cache, not in a worker's "inputs" time
    sim_s = time.perf_counter() - t_sim
    ctx = mp.get_context("spawn")
    rows = []
    t_all = time.perf_counter()
    for name in args.estimators:
        q = ctx.Queue()
        p = ctx.Process(target=_worker, args=(name, args, inputs, q))
        p.start()
        while True:
            try:
                rows.append(q.get(timeout=5.0))
                break
            except queue.Empty:
                if not p.is_alive():
                    raise SystemExit(f"benchmark worker for {name} died (exit code {p.exitcode})")
        p.join()
    total = time.perf_counter() - t_all
    z = np.load(inputs)
    length_km = float(np.linalg.norm(np.diff(z["gt_T"][:, :3, 3], axis=0), axis=1).sum() / 1e3)
    print(f"\nBack-end replay: {args.minutes:.0f} min, {length_km:.1f} km, odometry {args.rate:.0f} Hz "
          f"({rows[0]['n_odometry']} steps), {rows[0]['n_measurements']} measurements at 1 Hz, delay 0.2-1.0 s, "
          f"{args.outliers:.0%} outliers; fixed-lag lag {args.lag:g} s; inputs {inputs} "
          f"({'simulated now' if fresh else 'cached'}, {sim_s:.1f} s)\n")
    ref = {}
    if args.reference and Path(args.reference).exists():
        ref = {r["estimator"]: r for r in json.loads(Path(args.reference).read_text())["rows"]}
        print(f"reference (\"before\"): {args.reference}\n")
    print("\n".join(_table(rows, ref)))
    busy = sum(r["total_s"] for r in rows)
    cpu = sum(r["cpu_s"] for r in rows)
    load = os.getloadavg()[0]
    io = sum(r["inputs_s"] + r["output_s"] for r in rows)
    worst = max(r["total_s"] for r in rows)
    ratio = max((r["update_tenths"]["ratio"] or 0.0) for r in rows)
    print(f"\nall estimators: {busy:.1f} s of replay wall, {cpu:.1f} s CPU; {busy + io:.1f} s with reading inputs and "
          f"writing outputs ({total:.1f} s wall incl. process start-up); load average {load:.1f} on {os.cpu_count()} "
          f"cores; per-update times are CPU ms.  Targets: each <= 10 s wall {'met' if worst <= 10 else 'NOT met'} "
          f"(slowest {worst:.1f} s); all three incl. I/O <= 30 s {'met' if busy + io <= 30 else 'NOT met'}; "
          f"update cost last/first tenth <= 1.5 {'met' if ratio <= 1.5 else 'NOT met'} (largest {ratio:.2f})")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"command": "python -m aeromap_fg.benchmarks.backend " + " ".join(argv if argv is not None else sys.argv[1:]),
                               "config": vars(args), "length_km": length_km, "replay_s_total": busy,
                               "replay_cpu_s_total": cpu, "with_io_s_total": busy + io, "load_average": load,
                               "load_average_3": list(os.getloadavg()), "wall_s": total, "simulate_s": sim_s,
                               "machine": {"platform": platform.platform(), "cpus": os.cpu_count()}, "rows": rows},
                              indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
