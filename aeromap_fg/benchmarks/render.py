"""Render benchmark: milliseconds per 640x480 frame (ray casting alone and the full frame) on one core.

Builds the site of a sim preset (default: the demo's), flies its first flight and renders
``--frames`` of its map-update frames. Prints a table and writes JSON. Both wall-clock and
process CPU time are given: on a shared machine the CPU time is the one-core figure (the
load average is recorded too). The first trace is a warm-up outside the per-frame figures:
with the numba traversal it compiles the kernel (or loads it from numba's on-disk cache,
the usual case after the first run) and is reported on its own line and in the JSON
(``first_trace_cpu_s``, ``numba_cache``). ``--backend numpy`` measures the numpy fallback.

    OMP_NUM_THREADS=1 python -m aeromap_fg.benchmarks.render --preset default --frames 20 --out results/render/render_bench.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--out", default="results/render/render_bench.json")
    ap.add_argument("--backend", default="auto", choices=("auto", "numba", "numpy"), help="ray-casting traversal")
    args = ap.parse_args(argv)

    from aeromap_fg.sim import load_sim_config, make_camera
    from aeromap_fg.sim.appearance import render_appearance
    from aeromap_fg.sim.render import FrameRenderer
    from aeromap_fg.sim.simulate import stream_seed, stream_indices, build_world, plan_flight

    cfg = load_sim_config(args.preset)
    seed = cfg.seed if args.seed is None else args.seed
    flight = cfg.flights[0]
    site = next(s for s in cfg.sites if s.name == flight.site)
    camera = make_camera(cfg.camera)
    t0 = time.perf_counter()
    world = build_world(site, seed)
    t_world = time.perf_counter() - t0
    t0 = time.perf_counter()
    tex = render_appearance(world, site.frame_appearance, np.random.default_rng(stream_seed(seed, "frm", site.name)))
    t_tex = time.perf_counter() - t0
    path = plan_flight(world, camera, flight, seed, cfg.pose_rate_hz)
    idx = stream_indices(len(path.t), cfg.pose_rate_hz, flight.frame_rate_hz)
    idx = idx[np.linspace(0, len(idx) - 1, min(args.frames, len(idx))).astype(int)]
    app = site.frame_appearance
    t0 = time.perf_counter()
    renderer = FrameRenderer(camera, world.dsm, tex, (world.gsd, world.e_min, world.n_max), dem=world.dem,
                             building_id=world.building_id, roof_colour=np.array([b.colour for b in world.buildings]),
                             sun_azimuth_deg=app.sun_azimuth_deg, sun_elevation_deg=app.sun_elevation_deg,
                             raycast_backend=args.backend)  # fmt: skip
    t_setup = time.perf_counter() - t0
    # warm-up, kept out of the per-frame figures: the first trace compiles the numba kernel
    # (or loads it from numba's on-disk cache) and touches the site's pyramid for the first time
    T_first = path.T_world_body[idx[0]] @ camera.T_body_camera(path.gimbal_rpy_deg[idx[0]])
    t0, c0 = time.perf_counter(), time.process_time()
    renderer.trace(T_first)
    first_s, first_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    backend = renderer.tracer.backend
    cache = {}
    if backend == "numba":
        from aeromap_fg.sim.raycast import kernel_cache_stats

        cache = kernel_cache_stats()
    rng = np.random.default_rng(0)
    trace_ms, full_ms, trace_cpu, full_cpu, iters, wall_frac = [], [], [], [], [], []
    load0 = os.getloadavg()[0]
    for i in idx:
        T_wc = path.T_world_body[i] @ camera.T_body_camera(path.gimbal_rpy_deg[i])
        t0, c0 = time.perf_counter(), time.process_time()
        rng_t, kind, _ = renderer.trace(T_wc)
        trace_ms.append(1000 * (time.perf_counter() - t0))
        trace_cpu.append(1000 * (time.process_time() - c0))
        iters.append(renderer.tracer.last_iterations)
        wall_frac.append(float((kind >= 2).mean()))
        t0, c0 = time.perf_counter(), time.process_time()
        renderer.render(T_wc, rng)
        full_ms.append(1000 * (time.perf_counter() - t0))
        full_cpu.append(1000 * (time.process_time() - c0))
    load1 = os.getloadavg()[0]
    res = {
        "preset": args.preset, "site": site.name, "flight": flight.name,
        "image": [camera.width, camera.height], "site_px": [world.width, world.height], "gsd_m": world.gsd,
        "frames": len(idx), "agl_m": list(flight.altitude_agl_m),
        "trace_ms": {"mean": float(np.mean(trace_ms)), "median": float(np.median(trace_ms)), "p90": float(np.percentile(trace_ms, 90))},
        "render_ms": {"mean": float(np.mean(full_ms)), "median": float(np.median(full_ms)), "p90": float(np.percentile(full_ms, 90))},
        "trace_cpu_ms": {"mean": float(np.mean(trace_cpu)), "median": float(np.median(trace_cpu)), "p90": float(np.percentile(trace_cpu, 90))},
        "render_cpu_ms": {"mean": float(np.mean(full_cpu)), "median": float(np.median(full_cpu)), "p90": float(np.percentile(full_cpu, 90))},
        "mean_iterations": float(np.mean(iters)), "wall_pixel_fraction": float(np.mean(wall_frac)),
        "backend": backend, "first_trace_s": first_s, "first_trace_cpu_s": first_cpu_s, "numba_cache": cache,
        "world_s": t_world, "texture_s": t_tex, "renderer_setup_s": t_setup,
        "load_average": [load0, load1], "cpu_count": os.cpu_count(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "target_ms": 100.0,
    }  # fmt: skip
    print(f"render benchmark ({args.preset}: {camera.width}x{camera.height}, site {world.width}x{world.height} px, "
          f"{len(idx)} frames, load average {load0:.1f}-{load1:.1f} on {os.cpu_count()} cores)")
    how = {"numba": "numba compile" if cache.get("cache_misses") else "numba cache load", "numpy": "numpy"}[backend]
    print(f"ray casting backend {backend}; first trace (warm-up, {how}, not in the table): "
          f"{1000 * first_cpu_s:.0f} ms CPU, {1000 * first_s:.0f} ms wall")
    print(f"{'stage':<22}{'mean ms':>10}{'median ms':>11}{'p90 ms':>9}")
    for key, label in (("trace_ms", "ray casting (wall)"), ("trace_cpu_ms", "ray casting (CPU)"),
                       ("render_ms", "full frame (wall)"), ("render_cpu_ms", "full frame (CPU)")):
        r = res[key]
        print(f"{label:<22}{r['mean']:>10.1f}{r['median']:>11.1f}{r['p90']:>9.1f}")
    print(f"mean tracer iterations {res['mean_iterations']:.1f}, wall pixels {100 * res['wall_pixel_fraction']:.1f}%; "
          f"world {t_world:.1f} s, texture {t_tex:.1f} s, renderer setup {t_setup:.1f} s")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
