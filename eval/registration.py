"""Registration benchmark: each matcher x each rectification (adapter) -> pseudo success and ms/frame.

Two data sets:

* ``naip``: real NAIP imagery of one North Dakota quarter-quad in four years
  (``../shared/data/naip_nd``).  A *view* is a tile of the view year (default 2020)
  rendered like a nadir UAV image: random centre, random heading (any yaw), ground
  side ``view_m`` x ``s`` with ``s`` ~ U(0.7, 1.4), at ``view_px``.  The *map* is the
  map year (default 2015) around the view centre plus a prior error.  Rectifications:
  ``none`` (north-up tile of nominal side ``view_m``), ``true`` (the true scale and yaw
  undone: the upper bound an adapter can reach), and any adapter name
  (``fourier-mellin``, ``learned``) estimating them from the images.
* ``flights``: simulator flights (``aeromap-fg simulate``): the UAV frame against the
  site's orthophoto around a noisy prior; true scale/yaw from the reference pose.

Success (the paper's pseudo success rate): a MAGSAC homography UAV -> tile exists and
maps the UAV image centre within ``success_m`` (20 m) of its true ground position.

    python eval/registration.py naip --pairs 30 --out results/registration_naip.json
    python eval/registration.py flights --flight runs/tiny/flight --out results/registration_flights.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from aeromap_fg.frontend.localizer import build_adapter_prior, heading_of  # noqa: E402
from aeromap_fg.frontend.matchers import make_matcher  # noqa: E402
from aeromap_fg.frontend.verification import centre_error_m, image_center, verify  # noqa: E402

NAIP_YEARS = {"2009": "m_4709963_se_14_1_20090818.tif", "2012": "m_4709963_se_14_1_20120731.tif",
              "2015": "m_4709963_se_14_1_20150926.tif", "2020": "m_4709963_se_14_1_20200831.tif"}  # fmt: skip


def naip_site(path: Path):
    """A Site on the NAIP raster's own UTM grid (E, N = UTM metres; flat DEM, no buildings)."""
    import rasterio

    from aeromap_fg.site import MapGrid, Site, SiteFrame

    with rasterio.open(path) as src:
        rgb = np.ascontiguousarray(src.read([1, 2, 3]).transpose(1, 2, 0))
        t = src.transform
    h, w = rgb.shape[:2]
    grid = MapGrid(w, h, float(t.a), float(t.c), float(t.f))
    return Site(path=None, name=path.stem, frame=SiteFrame(47.0, -99.0, 0.0), grid=grid, satellite=rgb,
                dem=np.zeros((h, w), np.float32), buildings=np.zeros((h, w), bool), metadata={})


class Rectifier:
    """Turns (uav image, north-up tile, truth) into (scale, yaw) for one rectification mode."""

    def __init__(self, mode: str):
        self.mode = mode
        self.adapter = None
        self.AdapterPrior = None
        if mode not in ("none", "true"):
            from aeromap_fg.frontend.adapters import AdapterPrior, make_adapter

            self.adapter = make_adapter(mode)
            self.AdapterPrior = AdapterPrior

    def __call__(self, uav, tile0, size0_m, true_scale, true_yaw, prior_yaw, agl_m=None, K=None, footprint_m=None):
        if self.mode == "none":
            return 1.0, 0.0
        if self.mode == "true":
            return true_scale, true_yaw
        prior = build_adapter_prior(self.AdapterPrior, tile_size_m=size0_m, footprint_m=footprint_m, altitude_agl_m=agl_m,
                               fx_px=None if K is None else float(K[0, 0]), image_width_px=float(uav.shape[1]))
        r = self.adapter.estimate(uav, tile0, prior)
        return float(r.scale), float(r.yaw_rad)


def evaluate_pair(matcher, rect: "Rectifier", uav, north_up_tile, rectified_tile, size0_m, true_scale, true_yaw, true_centre_map_px,
                  gsd_map, success_m, **kw):
    """One registration: rectify (mode of ``rect``), match, MAGSAC homography, centre error.

    ``north_up_tile()`` renders the tile handed to adapters (ground side ``size0_m``);
    ``rectified_tile(scale, yaw)`` renders the tile matched after rectification, where
    (scale, yaw) follow the adapter contract w.r.t. that north-up tile.
    """
    ta = time.perf_counter()
    tile0 = north_up_tile()
    scale, yaw = rect(uav, tile0.image, size0_m, true_scale, true_yaw, 0.0, **kw)
    tile = tile0 if rect.mode == "none" else rectified_tile(scale, yaw)
    tm = time.perf_counter()
    m = matcher.match(uav, tile.image)
    t_match = time.perf_counter() - tm
    if len(m):
        kt = np.round(m.kpts_tile).astype(int).clip(0, tile.out_px - 1)
        m = m.subset(tile.valid_mask[kt[:, 1], kt[:, 0]])
    v = verify(m.kpts_uav, m.kpts_tile, "homography", 4.0)
    err = centre_error_m(tile.tile_to_map @ v.matrix, (uav.shape[1], uav.shape[0]), true_centre_map_px, gsd_map) if v.ok else float("inf")
    return {"success": bool(err <= success_m), "centre_error_m": err, "n_matches": len(m), "n_inliers": v.n_inliers,
            "scale": scale, "yaw": yaw, "ms_match": 1000 * t_match, "ms_total": 1000 * (time.perf_counter() - ta)}


def run_naip(args) -> dict:
    data = Path(args.data)
    map_site = naip_site(data / NAIP_YEARS[args.map_year])
    view_site = naip_site(data / NAIP_YEARS[args.view_year])
    rng = np.random.default_rng(args.seed)
    e_min, n_min, e_max, n_max = map_site.grid.bounds_enu
    margin = 0.5 * args.view_m
    cases = []
    for _ in range(args.pairs):
        c = np.array([rng.uniform(e_min + margin, e_max - margin), rng.uniform(n_min + margin, n_max - margin)])
        s = rng.uniform(args.scale_min, args.scale_max)
        yaw = rng.uniform(-math.pi, math.pi)
        view = view_site.tile(c, args.view_m, args.view_px, yaw_rad=yaw, scale=s).image
        prior = c + args.prior_sigma * rng.standard_normal(2)
        u, v = map_site.grid.enu_to_pixel(c[0], c[1])
        cases.append(dict(view=view, centre_px=np.array([float(u), float(v)]), prior=prior, scale=s, yaw=yaw))
    results = {}
    for matcher_name in args.matchers:
        matcher = make_matcher(matcher_name, **({"num_threads": args.threads} if matcher_name != "sift" else {}))
        for mode in args.adapters:
            try:
                rect = Rectifier(mode)
            except Exception as exc:  # an adapter not built yet: report, keep going
                print(f"skip adapter {mode}: {exc}", file=sys.stderr)
                continue
            rows = []
            for case in cases:
                p = case["prior"]
                # NAIP protocol: the tile matched is exactly the view's ground when (scale, yaw) are right
                north_up = lambda p=p: map_site.tile(p, args.view_m, args.view_px)  # noqa: E731
                rectified = lambda sc, yw, p=p: map_site.tile(p, args.view_m, args.view_px, yaw_rad=yw, scale=sc)  # noqa: E731
                rows.append(evaluate_pair(matcher, rect, case["view"], north_up, rectified, args.view_m, case["scale"], case["yaw"],
                                          case["centre_px"], map_site.grid.gsd_m, args.success_m, footprint_m=args.view_m))
            results[f"{matcher_name}|{mode}"] = summarize(rows)
            print(f"{matcher_name:18s} {mode:15s} success {results[f'{matcher_name}|{mode}']['success_rate']:6.1%}  "
                  f"ms/frame {results[f'{matcher_name}|{mode}']['ms_per_frame']:7.0f}", flush=True)
    return {"dataset": "naip", "map_year": args.map_year, "view_year": args.view_year, "pairs": args.pairs, "view_m": args.view_m,
            "view_px": args.view_px, "scale_range": [args.scale_min, args.scale_max], "prior_sigma_m": args.prior_sigma,
            "success_m": args.success_m, "seed": args.seed, "results": results}


def summarize(rows: list[dict]) -> dict:
    err = np.array([r["centre_error_m"] for r in rows])
    ok = np.array([r["success"] for r in rows])
    return {"n": len(rows), "success_rate": float(ok.mean()) if len(ok) else 0.0,
            "median_centre_error_m_success": float(np.median(err[ok])) if ok.any() else None,
            "mean_inliers": float(np.mean([r["n_inliers"] for r in rows])),
            "ms_per_frame": float(np.mean([r["ms_total"] for r in rows])),
            "ms_match": float(np.mean([r["ms_match"] for r in rows]))}


def ground_point_of_pixel(site, T_world_camera, K, uv, iterations=8):
    """Intersect the pixel's ray with the DEM (fixed-point on the height)."""
    d = T_world_camera[:3, :3] @ np.linalg.solve(K, np.array([uv[0], uv[1], 1.0]))
    c = T_world_camera[:3, 3]
    h = float(np.nanmedian(site.dem))
    for _ in range(iterations):
        s = (h - c[2]) / d[2]
        p = c + s * d
        h_new = float(site.height(p[0], p[1]))
        if not math.isfinite(h_new):
            break
        h = h_new
    s = (h - c[2]) / d[2]
    return c + s * d


def run_flights(args) -> dict:
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.priors import interpolate_pose, noisy_prior
    from aeromap_fg.site import load_site

    rng = np.random.default_rng(args.seed)
    cases = []
    for flight_dir in args.flight:
        flight = load_flight(flight_dir)
        site = load_site(args.site or flight.site_path)
        cam = flight.camera
        K = np.asarray(cam.K, float)
        for frame in flight.frames[:: args.every][: args.limit]:
            T_wb = interpolate_pose(flight.gt.timestamps, flight.gt.poses, frame.t)
            T_wc = T_wb @ cam.T_body_camera(frame.gimbal_rpy_deg)
            centre = ground_point_of_pixel(site, T_wc, K, image_center(cam.width, cam.height))
            agl = T_wb[2, 3] - float(site.height(T_wb[0, 3], T_wb[1, 3]))
            width_m = agl / K[0, 0] * cam.width
            size0 = 1.5 * width_m + 50.0  # the adapter's north-up tile (any yaw fits)
            px = int(np.clip(round(size0 / (width_m / cam.width)), 256, 1024))
            prior = noisy_prior(T_wb, rng, args.prior_sigma, 0.0)
            u, v = site.grid.enu_to_pixel(centre[0], centre[1])
            cases.append(dict(site=site, image=flight.read_image(frame), prior=prior[:2, 3], size0=size0, px=px, scale=width_m / size0,
                              yaw=heading_of(T_wb[:3, :3]), centre_px=np.array([float(u), float(v)]), agl=agl, K=K,
                              flight=Path(flight_dir).name))
    results = {}
    for matcher_name in args.matchers:
        matcher = make_matcher(matcher_name, **({"num_threads": args.threads} if matcher_name != "sift" else {}))
        for mode in args.adapters:
            try:
                rect = Rectifier(mode)
            except Exception as exc:
                print(f"skip adapter {mode}: {exc}", file=sys.stderr)
                continue
            rows = []
            for case in cases:
                site, p, size0, W = case["site"], case["prior"], case["size0"], case["image"].shape[1]

                def rectified(sc, yw, site=site, p=p, size0=size0, W=W):
                    # as the localizer: margin around the estimated footprint, at the estimated UAV resolution
                    width = sc * size0
                    side = 1.4 * width + 2 * args.prior_sigma
                    return site.tile(p, side, int(np.clip(round(side / (width / W)), 128, 1024)), yaw_rad=yw)

                north_up = lambda site=site, p=p, size0=size0, px=case["px"]: site.tile(p, size0, px)  # noqa: E731
                rows.append(evaluate_pair(matcher, rect, case["image"], north_up, rectified, size0, case["scale"], case["yaw"],
                                          case["centre_px"], site.grid.gsd_m, args.success_m, agl_m=case["agl"], K=case["K"]))
            results[f"{matcher_name}|{mode}"] = summarize(rows)
            r = results[f"{matcher_name}|{mode}"]
            print(f"{matcher_name:18s} {mode:15s} success {r['success_rate']:6.1%}  ms/frame {r['ms_per_frame']:7.0f}", flush=True)
    return {"dataset": "flights", "flights": [str(f) for f in args.flight], "frames": len(cases), "every": args.every,
            "prior_sigma_m": args.prior_sigma, "success_m": args.success_m, "seed": args.seed, "results": results}


def print_table(report: dict) -> None:
    print(f"\n| matcher | rectification | success (<= {report['success_m']:g} m) | median error of successes (m) | ms/frame |")
    print("|---|---|---|---|---|")
    for key, r in report["results"].items():
        matcher, mode = key.split("|")
        med = "-" if r["median_centre_error_m_success"] is None else f"{r['median_centre_error_m_success']:.1f}"
        print(f"| {matcher} | {mode} | {r['success_rate']:.1%} ({r['n']}) | {med} | {r['ms_per_frame']:.0f} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="dataset", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--matchers", default="sift,xfeat-lighterglue,aliked-lightglue", type=lambda s: s.split(","))
    common.add_argument("--adapters", default="none,true,fourier-mellin,learned", type=lambda s: s.split(","))
    common.add_argument("--success-m", type=float, default=20.0)
    common.add_argument("--prior-sigma", type=float, default=20.0, help="tile centre error per axis (m)")
    common.add_argument("--seed", type=int, default=0)
    common.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "1")))
    common.add_argument("--out", type=Path, help="JSON report")
    n = sub.add_parser("naip", parents=[common], help="real NAIP map-vs-map pairs across years")
    n.add_argument("--data", default=str(REPO.parent / "shared" / "data" / "naip_nd"))
    n.add_argument("--map-year", default="2015", choices=sorted(NAIP_YEARS))
    n.add_argument("--view-year", default="2020", choices=sorted(NAIP_YEARS))
    n.add_argument("--pairs", type=int, default=30)
    n.add_argument("--view-m", type=float, default=1500.0)
    n.add_argument("--view-px", type=int, default=300)
    n.add_argument("--scale-min", type=float, default=0.7)
    n.add_argument("--scale-max", type=float, default=1.4)
    f = sub.add_parser("flights", parents=[common], help="simulator flights against their site")
    f.add_argument("--flight", nargs="+", required=True)
    f.add_argument("--site")
    f.add_argument("--every", type=int, default=5)
    f.add_argument("--limit", type=int, default=40, help="frames per flight")
    args = p.parse_args(argv)
    report = run_naip(args) if args.dataset == "naip" else run_flights(args)
    print_table(report)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
