"""The registration bench loop: every matcher x every rectification over one list of pairs -> the report's results."""

from __future__ import annotations

import sys

from aeromap_fg.frontend.matchers import make_matcher

from .datasets import PairCase
from .modes import Rectifier, make_rectifiers
from .pair import evaluate_pair
from .summary import attribute_losses, summarize


def _progress(total: int, desc: str):
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, leave=False, file=sys.stderr, mininterval=5)
    except ImportError:  # pragma: no cover
        return None


def _pair_row(matcher, matcher_name: str, rect: Rectifier, case: PairCase, success_m: float, match_cache: dict,
              scale: float | None = None, yaw: float | None = None, **kw) -> dict:
    """``evaluate_pair`` on one case; ``scale`` / ``yaw`` stand in for the truth (the swap test)."""
    return evaluate_pair(matcher, rect, case.view, case.north_up, case.rectified, case.size0_m,
                         case.true_scale if scale is None else scale, case.true_yaw if yaw is None else yaw,
                         case.centre_px, case.gsd_map, success_m, key=case.key, match_cache=match_cache,
                         matcher_name=matcher_name, **kw)


def run_cases(cases: list[PairCase], matchers: list[str], modes: list[str], bins: dict, success_m: float, threads: int,
              attribute: bool = False) -> dict:
    """``{"matcher|mode": summary}`` for every matcher x mode on ``cases``.

    An adapter runs once per pair (shared by its gated variants and every matcher); a (pair,
    tile) is matched once per matcher.  ``attribute``: the swap test on the pairs an adapter
    loses against ``none`` (extra matching)."""
    results = {}
    rects = make_rectifiers(modes, {})
    for matcher_name in matchers:
        matcher = make_matcher(matcher_name, **({"num_threads": threads} if matcher_name != "sift" else {}))
        match_cache: dict = {}
        for rect in rects:
            rows = []
            bar = _progress(len(cases), f"{matcher_name} {rect.mode}")
            for case in cases:
                row = _pair_row(matcher, matcher_name, rect, case, success_m, match_cache, **case.pair_kw)
                row.update(case.row_extras)
                rows.append(row)
                if bar is not None:
                    bar.update()
            if bar is not None:
                bar.close()
            r = results[f"{matcher_name}|{rect.mode}"] = summarize(rows, bins)
            print(f"{matcher_name:18s} {rect.mode:20s} success {r['success_rate']:6.1%}  ms/frame {r['ms_per_frame']:7.0f}", flush=True)
        none_key = f"{matcher_name}|none"
        for rect in rects if attribute and none_key in results else ():
            if rect.adapter is None:
                continue
            key = f"{matcher_name}|{rect.mode}"

            def rerun(i, sc, yw):
                # "true" rectification handed the mixed (scale, yaw): only success is read
                return _pair_row(matcher, matcher_name, Rectifier("true"), cases[i], success_m, match_cache, sc, yw)["success"]

            a = results[key]["attribution"] = attribute_losses(results[none_key]["rows"], results[key]["rows"], rerun)
            print(f"{matcher_name:18s} {rect.mode:20s} lost {a['lost']}: won back with the true yaw {a['won_with_true_yaw']}, "
                  f"with the true scale {a['won_with_true_scale']}", flush=True)
    return results


def run_naip(args) -> dict:
    """The ``naip`` report: NAIP ``--view-year`` views against the ``--map-year`` map."""
    from pathlib import Path

    from .datasets import naip_cases
    from .summary import naip_bin_spec

    cases = naip_cases(Path(args.data), args.map_year, args.view_year, args.pairs, args.view_m, args.view_px,
                       (args.scale_min, args.scale_max), args.prior_sigma, args.tile_margin, args.seed)
    bins = naip_bin_spec()
    results = run_cases(cases, args.matchers, args.adapters, bins, args.success_m, args.threads, args.attribute)
    return {"dataset": "naip", "map_year": args.map_year, "view_year": args.view_year, "pairs": args.pairs, "view_m": args.view_m,
            "view_px": args.view_px, "scale_range": [args.scale_min, args.scale_max], "prior_sigma_m": args.prior_sigma,
            "success_m": args.success_m, "seed": args.seed, "tile_margin": args.tile_margin, "bins": {k: v[2] for k, v in bins.items()},
            "results": results}


def run_flights(args) -> dict:
    """The ``flights`` report: simulator flight frames against their site, binned by |yaw| and AGL tercile."""
    from .datasets import flight_cases
    from .summary import agl_bin_spec

    cases = flight_cases(args.flight, args.site, args.every, args.limit, args.prior_sigma, args.seed)
    bins = agl_bin_spec([c.row_extras["agl_m"] for c in cases]) if cases else {}
    results = run_cases(cases, args.matchers, args.adapters, bins, args.success_m, args.threads)
    return {"dataset": "flights", "flights": [str(f) for f in args.flight], "frames": len(cases), "every": args.every,
            "prior_sigma_m": args.prior_sigma, "success_m": args.success_m, "seed": args.seed,
            "bins": {k: v[2] for k, v in bins.items()}, "results": results}
