"""How much detail a flight's frames hold that its map lacks: the real-imagery gap, measured.

For each frame, the map is rendered from the frame's true pose (the site's satellite layer
draped on the true DSM, no camera blur or noise) and both images get the same texture
measure: the median over 16 x 16 px blocks of the mean squared high-pass (grey image minus
its Gaussian blur of sigma 1 px). A ratio well above 1 means the frames show detail finer
than the map: what a matcher at the frame's resolution finds and the map cannot confirm.

    python3 -m aeromap_fg.sim.gap FLIGHT_DIR [--every N] [--sift-gsd M]

prints one line per frame and the median ratio. Needs the simulator's truth (``truth/dsm.tif``).
``--sift-gsd M`` also matches frame and map view with plain SIFT (ratio test 0.8, RANSAC
homography 3 px) after resampling both to M metres per pixel, and counts the *correct*
inliers (displacement under 3 px: the two images are aligned by construction): how much a
matcher can find at that resolution with a perfect prior, an upper bound for the front end.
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


def sift_correct_inliers(frame_rgb: np.ndarray, map_rgb: np.ndarray, gsd_m: float, target_gsd_m: float) -> tuple[int, int]:
    """(ratio-test matches, correct RANSAC inliers) of plain SIFT between two aligned images of
    ``gsd_m`` resampled to ``target_gsd_m``."""
    import cv2

    s = gsd_m / target_gsd_m
    size = (max(16, int(frame_rgb.shape[1] * s)), max(16, int(frame_rgb.shape[0] * s)))
    a = cv2.resize(cv2.cvtColor(frame_rgb, cv2.COLOR_RGB2GRAY), size, interpolation=cv2.INTER_AREA)
    b = cv2.resize(cv2.cvtColor(map_rgb, cv2.COLOR_RGB2GRAY), size, interpolation=cv2.INTER_AREA)
    sift = cv2.SIFT_create(4000)
    ka, da = sift.detectAndCompute(a, None)
    kb, db = sift.detectAndCompute(b, None)
    if da is None or db is None or len(ka) < 2 or len(kb) < 2:
        return 0, 0
    good = [m[0] for m in cv2.BFMatcher().knnMatch(da, db, k=2) if len(m) == 2 and m[0].distance < 0.8 * m[1].distance]
    if len(good) < 8:
        return len(good), 0
    pa = np.float32([ka[m.queryIdx].pt for m in good])
    pb = np.float32([kb[m.trainIdx].pt for m in good])
    H, mask = cv2.findHomography(pa, pb, cv2.RANSAC, 3.0)
    if H is None:
        return len(good), 0
    return len(good), int(((np.linalg.norm(pa - pb, axis=1) < 3.0) & mask.ravel().astype(bool)).sum())


def flight_gap(flight_dir: str | Path, every: int = 1, sift_gsd_m: float | None = None) -> list[dict]:
    """Per frame: ``file``, ground GSD (m/px at the image centre), frame and map texture energy, ratio
    (and with ``sift_gsd_m``: ``sift_matches``, ``sift_correct``, see :func:`sift_correct_inliers`)."""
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
        image = flight.read_image(f)
        e_frame = texture_energy(image)
        e_map = texture_energy(view.rgb)
        row = {"file": f.image_path.name, "gsd_m": gsd, "frame_energy": e_frame, "map_energy": e_map,
               "ratio": e_frame / max(e_map, 1e-6)}  # fmt: skip
        if sift_gsd_m is not None:
            mean_gsd = float(np.nanmedian(view.depth_m)) / flight.camera.fx
            row["sift_matches"], row["sift_correct"] = sift_correct_inliers(image, view.rgb, mean_gsd, sift_gsd_m)
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m aeromap_fg.sim.gap", description=__doc__.split("\n\n")[0])
    p.add_argument("flight", help="a simulated flight directory")
    p.add_argument("--every", type=int, default=1, help="every N-th frame (default 1)")
    p.add_argument("--sift-gsd", type=float, metavar="M", help="also count correct plain-SIFT inliers at M m/px")
    args = p.parse_args(argv)
    if args.sift_gsd is not None and not args.sift_gsd > 0:
        print("aeromap_fg.sim.gap: error: --sift-gsd must be a positive number of metres", file=sys.stderr)
        return 1
    try:
        rows = flight_gap(args.flight, max(1, args.every), args.sift_gsd)
    except InputError as exc:
        print(f"aeromap_fg.sim.gap: error: {exc}", file=sys.stderr)
        return 1
    sift = args.sift_gsd is not None
    print("file,gsd_m,frame_energy,map_energy,ratio" + (",sift_matches,sift_correct" if sift else ""))
    for r in rows:
        print(f"{r['file']},{r['gsd_m']:.4f},{r['frame_energy']:.3f},{r['map_energy']:.3f},{r['ratio']:.2f}"
              + (f",{r['sift_matches']},{r['sift_correct']}" if sift else ""))
    ratios = np.array([r["ratio"] for r in rows])
    gsd = np.array([r["gsd_m"] for r in rows])
    print(f"# {len(rows)} frames, GSD {np.nanmin(gsd):.3f}-{np.nanmax(gsd):.3f} m/px, median ratio {np.median(ratios):.2f} "
          f"(min {ratios.min():.2f}, max {ratios.max():.2f})")
    if sift:
        correct = np.array([r["sift_correct"] for r in rows])
        print(f"# plain SIFT at {args.sift_gsd:g} m/px: correct inliers median {np.median(correct):.0f}, "
              f">= 15 on {(correct >= 15).sum()} of {len(rows)} frames")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
