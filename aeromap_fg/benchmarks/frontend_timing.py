"""Per-stage timing of the front end, for every matcher, on a small simulated flight.

Each row is one front-end preset (a matcher on the ``default`` preset, or a packaged preset
such as ``fast``) x one frame size x one heading condition, run through the real
:class:`aeromap_fg.frontend.localizer.Localizer` on the same frames with the same seeded
priors.  Stages are read from the measurement extras (every ``ms_*`` key the localizer
writes: adapter, matching, PnP, total, and any it adds later); ``wall`` and ``cpu`` are the
whole ``localize`` call measured here (``ms_rest``: ``ms_total`` less the named stages, i.e.
tile rendering, lifting, masks, covariance) (``time.perf_counter`` and ``time.process_time``; on
a shared machine CPU time is the steadier figure), with the 1-minute load average before
and after each row.

The untimed warm-up frame that starts each row pays the first-use costs (lazy imports, thread
pools, the cached map features around it); its own wall and CPU time are kept as ``warmup_frame``.

Heading conditions: ``heading``: the prior carries a heading (N(0, 5 deg) error) and a 6x6
covariance that says so; ``no-heading``: ``no_heading: true`` (every heading withheld, the
prior heading drawn uniformly so that none could leak), the preset's adapter or else
``fourier-mellin``, and the yaw check.

    python -m aeromap_fg.benchmarks.frontend_timing --frames 4 --out results/frontend_timing
    python -m aeromap_fg.benchmarks.frontend_timing --matchers sift,fast --sizes 640x480 --conditions heading

The simulated worlds (preset ``tiny`` with the camera resized) are cached under
``--worlds`` (default ``~/.cache/aeromap_fg/frontend_timing``).  The JSON goes to
``--out/<tag>.json`` and a line naming file, command and commit to ``--out/MANIFEST.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from aeromap_fg.errors import AeromapError, ConfigError

#: bench name -> (front-end preset, overrides).  The plain matcher names run the ``default``
#: preset with that matcher, so they measure each matcher's own defaults.
PRESETS: dict[str, tuple[str, dict]] = {
    "sift": ("default", {"matcher": "sift"}),
    "xfeat-lighterglue": ("default", {"matcher": "xfeat-lighterglue"}),
    "aliked-lightglue": ("default", {"matcher": "aliked-lightglue"}),
    "fast": ("fast", {}),
}
CONDITIONS = ("heading", "no-heading")
PRIOR_SIGMA_M = 20.0
HEADING_SIGMA_DEG = 5.0


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"frame size must be WIDTHxHEIGHT, got {text!r}") from None
    if w < 64 or h < 64:
        raise ConfigError(f"frame size {text!r} is too small")
    return w, h


def world_for(preset: str, size: tuple[int, int], seed: int, worlds: Path) -> tuple[Path, Path]:
    """(site dir, flight dir) of the sim ``preset`` with its camera resized to ``size``."""
    from aeromap_fg.config import load_yaml, resolve_preset
    from aeromap_fg.stages.simulate import main as simulate_world

    data = load_yaml(resolve_preset(preset, "sim"))
    data["camera"] = {**data.get("camera", {}), "width": size[0], "height": size[1]}
    out = simulate_world(data, worlds / f"{preset}_{size[0]}x{size[1]}stream_seed{seed}", seed=seed, progress=False)
    flight_name = sorted(out["flights"])[0]
    flight = out["flights"][flight_name]
    from aeromap_fg.flight import load_flight

    site_path = load_flight(flight).site_path or out["sites"][sorted(out["sites"])[0]]
    return Path(site_path), Path(flight)


def prior_covariance(sigma_m: float, heading_sigma_deg: float) -> np.ndarray:
    """6x6 [rx, ry, rz, tx, ty, tz]: isotropic rotation (so the heading 1-sigma is
    ``heading_sigma_deg``) and isotropic translation (so the horizontal 1-sigma is ``sigma_m``)."""
    r = math.radians(heading_sigma_deg) ** 2
    t = sigma_m**2
    return np.diag([r, r, r, t, t, t])


def frontend_for(name: str, condition: str):
    """The LocalizerConfig a bench row runs."""
    from aeromap_fg.stages.localize import frontend_config

    if name in PRESETS:
        preset, overrides = PRESETS[name]
    else:  # any packaged front-end preset or YAML path
        preset, overrides = name, {}
    cfg = frontend_config(preset, overrides)
    if condition == "no-heading":
        extra = {"no_heading": True}
        if cfg.adapter == "none":
            extra["adapter"] = "fourier-mellin"
        cfg = frontend_config(preset, {**overrides, **extra})
    return cfg


def run_row(name: str, condition: str, site, flight, n_frames: int, seed: int) -> dict:
    """Localize ``n_frames`` frames (after one untimed warm-up) and collect per-stage times."""
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.frontend.priors import noisy_prior
    from aeromap_fg.lie import interpolate_poses

    cfg = frontend_for(name, condition)
    load0 = os.getloadavg()
    t_setup = time.perf_counter()
    localizer = Localizer(site, flight.camera, cfg)
    setup_ms = 1000 * (time.perf_counter() - t_setup)
    frames = flight.frames[: n_frames + 1]
    refs, _ = interpolate_poses(flight.gt.timestamps, flight.gt.poses, np.array([f.t for f in frames]))
    rng = np.random.default_rng(seed)
    heading_sigma = 180.0 if condition == "no-heading" else HEADING_SIGMA_DEG
    cov = prior_covariance(PRIOR_SIGMA_M, 1e3 if condition == "no-heading" else HEADING_SIGMA_DEG)
    per_frame = []
    for i, (frame, T_ref) in enumerate(zip(frames, refs)):
        prior = noisy_prior(T_ref, rng, PRIOR_SIGMA_M, heading_sigma)
        image = flight.read_image(frame)
        w0, c0 = time.perf_counter(), time.process_time()
        m = localizer.localize(image, frame.t, frame.gimbal_rpy_deg, prior, prior_cov=cov)
        wall, cpu = 1000 * (time.perf_counter() - w0), 1000 * (time.process_time() - c0)
        if i == 0:  # warm-up: first-call allocations, lazy imports, thread pools, the map features around it
            warmup = {"wall_ms": wall, "cpu_ms": cpu}
            continue
        err = float(np.linalg.norm(m.T_world_body[:2, 3] - T_ref[:2, 3])) if m.status == "ok" else float("nan")
        stages = {k: float(v) for k, v in m.extras.items() if k.startswith("ms_") and isinstance(v, (int, float))}
        if "ms_total" in stages:  # what no stage names: tile rendering, lifting, masks, covariance
            stages["ms_rest"] = stages["ms_total"] - sum(v for k, v in stages.items() if k != "ms_total")
        per_frame.append({"t": frame.t, "status": m.status, "err_h_m": err, "wall_ms": wall, "cpu_ms": cpu, **stages,
                          **{k: m.extras.get(k) for k in ("yaw_hypotheses", "search_tiles", "search_mode", "match_gsd_m",
                                                          "tile_px", "n_raw", "n_inliers")}})
    load1 = os.getloadavg()
    stage_keys = sorted({k for f in per_frame for k in f if k.startswith("ms_")})
    ok5 = [f for f in per_frame if f["status"] == "ok" and f["err_h_m"] <= 5.0]
    return {
        "matcher": name, "condition": condition, "frame_px": [int(flight.camera.width), int(flight.camera.height)],
        "matcher_name": cfg.matcher, "matcher_config": dict(cfg.matcher_config), "adapter": cfg.adapter,
        "n_frames": len(per_frame), "within_5m": len(ok5), "setup_ms": setup_ms, "warmup_frame": warmup,
        "wall_ms_mean": float(np.mean([f["wall_ms"] for f in per_frame])),
        "cpu_ms_mean": float(np.mean([f["cpu_ms"] for f in per_frame])),
        "stages_ms_mean": {k: float(np.mean([f.get(k, 0.0) for f in per_frame])) for k in stage_keys},
        "yaw_hypotheses_mean": float(np.mean([f.get("yaw_hypotheses") or 0 for f in per_frame])),
        "loadavg_before": list(load0), "loadavg_after": list(load1), "frames": per_frame,
    }


def format_table(rows: list[dict]) -> str:
    """Markdown table: one line per row, stages in ms (means over the frames)."""
    keys = sorted({k for r in rows for k in r["stages_ms_mean"] if k != "ms_total"})
    head = ["matcher", "frame", "heading", "n", "<5 m", "wall ms", "cpu ms", "ms_total", *keys, "yaw hyp", "load 1m"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        s = r["stages_ms_mean"]
        cells = [r["matcher"], "x".join(map(str, r["frame_px"])), r["condition"], str(r["n_frames"]),
                 f"{r['within_5m']}/{r['n_frames']}", f"{r['wall_ms_mean']:.0f}", f"{r['cpu_ms_mean']:.0f}",
                 f"{s.get('ms_total', float('nan')):.0f}", *[f"{s.get(k, float('nan')):.0f}" for k in keys],
                 f"{r['yaw_hypotheses_mean']:.1f}", f"{r['loadavg_before'][0]:.1f}-{r['loadavg_after'][0]:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except Exception:
        return "unknown"


def write_json(out: Path, tag: str, rows: list[dict], command: str, preset: str, seed: int, frames: int, complete: bool) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    record = {"command": command, "commit": git_commit(), "complete": complete, "preset": preset, "seed": seed,
              "frames_per_row": frames, "cpu_count": os.cpu_count(), "platform": platform.platform(),
              "python": sys.version.split()[0], "torch_threads_env": os.environ.get("AEROMAP_TORCH_THREADS"),
              "rows": rows, "table": format_table(rows)}
    path = out / f"{tag}.json"
    path.write_text(json.dumps(record, indent=1, default=float))
    return path


def run_bench(matchers: list[str], sizes: list[tuple[int, int]], conditions: list[str], frames: int = 4, preset: str = "tiny",
         seed: int = 7, worlds: Path | None = None, out: Path | None = None, tag: str = "timing",
         command: str = "") -> list[dict]:
    """Run every (matcher, size, condition) row; print the table; write ``out/tag.json``."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.site import load_site

    for c in conditions:
        if c not in CONDITIONS:
            raise ConfigError(f"condition must be one of {', '.join(CONDITIONS)}, got {c!r}")
    worlds = Path(worlds or Path.home() / ".cache" / "aeromap_fg" / "frontend_timing")
    rows = []
    for size in sizes:
        site_dir, flight_dir = world_for(preset, size, seed, worlds)
        site, flight = load_site(site_dir), load_flight(flight_dir)
        for name in matchers:
            for condition in conditions:
                row = run_row(name, condition, site, flight, frames, seed)
                rows.append(row)
                print(format_table([row]).splitlines()[-1], flush=True)
                if out is not None:  # after every row: a long run cut short keeps what it measured
                    path = write_json(Path(out), tag, rows, command, preset, seed, frames, complete=False)
    table = format_table(rows)
    print(table)
    if out is not None:
        out = Path(out)
        path = write_json(out, tag, rows, command, preset, seed, frames, complete=True)
        record = json.loads(path.read_text())
        manifest = out / "MANIFEST.md"
        if not manifest.exists():
            manifest.write_text("# results/frontend_timing\n\nfile -> command -> commit\n\n")
        with manifest.open("a") as fh:
            fh.write(f"- `{path.name}` -> `{command}` -> {record['commit']}\n")
        print(f"wrote {path}")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m aeromap_fg.benchmarks.frontend_timing", description=__doc__.splitlines()[0])
    p.add_argument("--matchers", default=",".join(PRESETS), help="bench names or front-end presets, comma-separated")
    p.add_argument("--sizes", default="640x480,1000x562")
    p.add_argument("--conditions", default=",".join(CONDITIONS))
    p.add_argument("--frames", type=int, default=4, help="timed frames per row (after one warm-up frame)")
    p.add_argument("--preset", default="tiny", help="sim preset (tiny | default | YAML)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--worlds", type=Path, default=None)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--tag", default="timing")
    args = p.parse_args(argv)
    command = "python -m aeromap_fg.benchmarks.frontend_timing " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        if args.frames < 1:
            raise ConfigError("--frames must be >= 1")
        run_bench([m for m in args.matchers.split(",") if m], [parse_size(s) for s in args.sizes.split(",") if s],
             [c for c in args.conditions.split(",") if c], args.frames, args.preset, args.seed, args.worlds, args.out,
             args.tag, command)
    except AeromapError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
