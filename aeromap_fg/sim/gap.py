"""How much detail a flight's frames hold that its map lacks: the real-imagery gap, measured.

For each frame, the map is rendered from the frame's true pose (the site's satellite layer
draped on the true DSM, no camera blur or noise) and both images get the same texture
measure: the median over 16 x 16 px blocks of the mean squared high-pass (grey image minus
its Gaussian blur of sigma 1 px). A ratio well above 1 means the frames show detail finer
than the map: what a matcher at the frame's resolution finds and the map cannot confirm.

    python3 -m aeromap_fg.sim.gap FLIGHT_DIR [--every N]

prints one line per frame and the median ratio. Needs the simulator's truth (``truth/dsm.tif``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError


def texture_energy(rgb: np.ndarray, sigma: float = 1.0, block: int = 16) -> float:
    """Median over ``block`` x ``block`` px blocks of the mean squared high-pass of the grey image."""
    import cv2

    g = rgb.astype(np.float32).mean(axis=2) if rgb.ndim == 3 else rgb.astype(np.float32)
    h = (g - cv2.GaussianBlur(g, (0, 0), sigma)) ** 2
    H, W = (s // block * block for s in h.shape)
    return float(np.median(h[:H, :W].reshape(H // block, block, W // block, block).mean(axis=(1, 3))))


def flight_gap(flight_dir: str | Path, every: int = 1) -> list[dict]:
    """Per frame: ``file``, ground GSD (m/px at the image centre), frame and map texture energy, ratio."""
    import rasterio

    from aeromap_fg.flight import load_flight
    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.sim.render import FrameRenderer
    from aeromap_fg.site import load_site

    flight = load_flight(flight_dir)
    if flight.site_path is None or flight.gt is None:
        raise InputError(f"{flight_dir}: needs its site (flight.yaml site) and gt.tum")
    site = load_site(flight.site_path)
    dsm_path = site.path / "truth" / "dsm.tif"
    if not dsm_path.is_file():
        raise InputError(f"{dsm_path} not found: the gap is measured on simulated sites only")
    with rasterio.open(dsm_path) as src:
        dsm = src.read(1)
    g = site.grid
    renderer = FrameRenderer(flight.camera, dsm, site.satellite[..., :3], (g.gsd_m, g.e_min, g.n_max), dem=site.dem,
                             blur_sigma_px=0.0, noise_sigma=0.0, vignetting=0.0)  # fmt: skip
    frames = flight.frames[::every]
    T, _ = interpolate_poses(flight.gt.timestamps, flight.gt.poses, np.array([f.t for f in frames]))
    rows = []
    for f, T_wb in zip(frames, T):
        T_wc = T_wb @ flight.camera.T_body_camera(f.gimbal_rpy_deg)
        view = renderer.render(T_wc)
        c = (flight.camera.height // 2, flight.camera.width // 2)
        gsd = float(view.depth_m[c]) / flight.camera.fx if np.isfinite(view.depth_m[c]) else float("nan")
        e_frame = texture_energy(flight.read_image(f))
        e_map = texture_energy(view.rgb)
        rows.append({"file": f.image_path.name, "gsd_m": gsd, "frame_energy": e_frame, "map_energy": e_map,
                     "ratio": e_frame / max(e_map, 1e-6)})  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m aeromap_fg.sim.gap", description=__doc__.split("\n\n")[0])
    p.add_argument("flight", help="a simulated flight directory")
    p.add_argument("--every", type=int, default=1, help="every N-th frame (default 1)")
    args = p.parse_args(argv)
    try:
        rows = flight_gap(args.flight, max(1, args.every))
    except InputError as exc:
        print(f"aeromap_fg.sim.gap: error: {exc}", file=sys.stderr)
        return 1
    print("file,gsd_m,frame_energy,map_energy,ratio")
    for r in rows:
        print(f"{r['file']},{r['gsd_m']:.4f},{r['frame_energy']:.3f},{r['map_energy']:.3f},{r['ratio']:.2f}")
    ratios = np.array([r["ratio"] for r in rows])
    gsd = np.array([r["gsd_m"] for r in rows])
    print(f"# {len(rows)} frames, GSD {np.nanmin(gsd):.3f}-{np.nanmax(gsd):.3f} m/px, median ratio {np.median(ratios):.2f} "
          f"(min {ratios.min():.2f}, max {ratios.max():.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
