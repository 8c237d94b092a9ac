"""Registration benchmark: each matcher x each rectification (adapter) -> pseudo success, per yaw and scale bin.

Two data sets:

* ``naip``: real NAIP imagery of one North Dakota quarter-quad in four years
  (``../shared/data/naip_nd``).  A *view* is a tile of the view year (default 2020)
  rendered like a nadir UAV image: random centre, random heading (any yaw), ground
  side ``view_m`` x ``s`` with ``s`` ~ U(0.7, 1.4), at ``view_px``.  The *map* is the
  map year (default 2015) around the view centre plus a prior error.
* ``flights``: simulator flights (``aeromap-fg simulate``): the UAV frame against the
  site's orthophoto around a noisy prior; true scale/yaw from the reference pose.

Rectifications (``--adapters``): ``none`` (the north-up tile at the nominal footprint;
neither protocol has a heading prior, so adapters are given none), ``true`` (the true scale and yaw undone: the upper bound an
adapter can reach), any adapter name (``fourier-mellin``, ``learned``) estimating them
from the images (options as ``NAME:KEY=VALUE;KEY=VALUE``, YAML values without commas, e.g.
``fourier-mellin:zooms=[1.0]``), and a confidence-gated adapter spelled ``NAME@C`` (e.g.
``fourier-mellin@0.25``): when the adapter's confidence is below ``C`` (or its estimate
is not finite) the pair is rectified exactly as ``none`` -- the semantics of the
localizer's ``min_adapter_confidence`` (``adapter_estimate_usable``); ``NAME+flip`` (also
``NAME+flip@C``) adds the localizer's yaw check with its default offsets: when the
adapter's rectified tile verifies with fewer than ``LocalizerConfig.yaw_check_inliers``
homography inliers, the tile turned by 180 deg (an adapter's yaw ambiguity) is matched too
and the best kept; ``NAME+turns`` also tries 90 and 270 deg (street grids), in the order
90, 180, 270, stopping at the first that reaches the threshold.  The bench applies the check to
every matcher (the localizer skips it for rotation-invariant ones such as SIFT).  An adapter's
estimate of a pair is computed once and shared by its gated variants and all matchers;
a (pair, tile) matched once is not matched again, so ``NAME@C`` costs no extra matching.

Success (the paper's pseudo success rate): a MAGSAC homography UAV -> tile exists and
maps the UAV image centre within ``success_m`` (20 m) of its true ground position.
Each report keeps every pair's row (true scale / yaw, the adapter's scale / yaw /
confidence, whether the gate fell back, success, centre error, inliers) and breaks the
success rate down by |true yaw| (0-45, 45-90, 90-135, 135-180 deg) and by scale (NAIP:
true scale < 0.9, 0.9-1.1, > 1.1) or altitude (flights: AGL terciles).

Gate calibration protocol (``gate`` sub-command; no threshold is tuned on the pairs it
is reported on): run ``none`` and the adapter on the *calibration* map years 2009 and
2012 against the 2020 views; for each candidate threshold (0 and the midpoints between
the sorted observed confidences) the gated success of every pair is the adapter's row
when its confidence reaches the threshold, else the ``none`` row (exact: the gated run
performs the same computations); the chosen threshold maximises the success rate
averaged over matchers and years (ties: the lowest).  The same choice is also made per
matcher (mean over the years of that matcher only): a rotation- and scale-invariant
matcher (SIFT) and a learned one need different gates, and a localizer preset fixes its
matcher.  The calibration views use ``--seed 1``, the held-out ones ``--seed 0``: other
map years *and* other views.  The thresholds are then used, unchanged, on the *held-out*
map year 2015: the global one as a run of ``NAME@C``, the per-matcher ones added by
``gate --apply`` as ``NAME@per-matcher``, composed from the held-out report's own ``none``
and ``NAME`` rows (exactly what a gated run matches, see ``compose_gated_rows``)::

    python eval/registration.py naip --seed 1 --map-year 2012 --adapters none,fourier-mellin --out results/frontend/registration_naip_2012_2020_cal.json
    python eval/registration.py naip --seed 1 --map-year 2009 --adapters none,fourier-mellin --out results/frontend/registration_naip_2009_2020_cal.json
    python eval/registration.py gate results/frontend/registration_naip_2012_2020_cal.json results/frontend/registration_naip_2009_2020_cal.json \\
        --out results/frontend/registration_gate_fourier-mellin.json
    python eval/registration.py naip --pairs 30 --adapters none,true,fourier-mellin,fourier-mellin@C,learned \\
        --out results/frontend/registration_naip_2015_2020.json --md results/frontend/registration_naip_2015_2020.md
    python eval/registration.py gate CAL_2012.json CAL_2009.json --apply results/frontend/registration_naip_2015_2020.json \\
        --md results/frontend/registration_naip_2015_2020.md
    python eval/registration.py flights --flight runs/tiny/flight --out results/registration_flights.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from aeromap_fg.frontend.localizer import (  # noqa: E402
    LocalizerConfig,
    adapter_estimate_usable,
    adapter_scale_in_band,
    build_adapter_prior,
    tile_geometry,
    heading_of,
    yaw_check_attempts,
)
from aeromap_fg.frontend.matchers import Matches, make_matcher  # noqa: E402
from aeromap_fg.frontend.verification import centre_error_m, image_center, verify  # noqa: E402

NAIP_YEARS = {"2009": "m_4709963_se_14_1_20090818.tif", "2012": "m_4709963_se_14_1_20120731.tif",
              "2015": "m_4709963_se_14_1_20150926.tif", "2020": "m_4709963_se_14_1_20200831.tif"}  # fmt: skip

#: |true yaw| bin edges (deg): 0-45, 45-90, 90-135, 135-180.
YAW_EDGES_DEG = (0.0, 45.0, 90.0, 135.0, 180.0)
#: NAIP true-scale bin edges: < 0.9, 0.9-1.1, > 1.1.
SCALE_EDGES = (0.9, 1.1)
#: ``NAME+flip`` / ``NAME+turns``: the adapter with the localizer's yaw check, turning a weak
#: rectification by these offsets (deg): its 180-degree ambiguity / also the street grids' 90
YAW_CHECKS = {"+flip": (180.0,), "+turns": (90.0, 180.0, 270.0)}


# --------------------------------------------------------------------------- rectification
def parse_mode(mode: str) -> tuple[str, float | None]:
    """``"fourier-mellin@0.25"`` -> ("fourier-mellin", 0.25); ``"none"`` -> ("none", None)."""
    if "@" not in mode:
        return mode, None
    base, _, thr = mode.partition("@")
    try:
        value = float(thr)
    except ValueError:
        raise ValueError(f"rectification {mode!r}: the gate after '@' must be a number (e.g. fourier-mellin@0.25)") from None
    if base in ("none", "true") or not math.isfinite(value):
        raise ValueError(f"rectification {mode!r}: only an adapter can be gated by a finite confidence")
    return base, value


def split_adapter_options(base: str) -> tuple[str, dict]:
    """``"fourier-mellin:zooms=[1.0];peaks=5"`` -> ("fourier-mellin", {"zooms": [1.0], "peaks": 5}) (YAML values, no commas)."""
    name, _, opts = base.partition(":")
    if not opts:
        return name, {}
    import yaml

    out = {}
    for item in opts.split(";"):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"rectification {base!r}: options are KEY=VALUE separated by ';' (e.g. fourier-mellin:zooms=[1.0])")
        out[key.strip()] = yaml.safe_load(value)
    return name, out


@dataclass
class Rectification:
    """What one rectification mode decided for one pair: the (scale, yaw) used (adapter
    contract w.r.t. the north-up tile), the adapter's own estimate, and whether it fell back."""

    scale: float
    yaw: float
    confidence: float | None  # None for none / true (no adapter)
    fallback: bool  # True: rectified as ``none`` (gate) or the mode is ``none``
    adapter_scale: float | None = None
    adapter_yaw: float | None = None
    ms_adapter: float = 0.0
    extras: dict = field(default_factory=dict)
    yaw_check_offsets: tuple = ()  # below LocalizerConfig.yaw_check_inliers inliers, the tile turned by these (deg) is tried too


class Rectifier:
    """Turns (uav image, north-up tile, truth) into a ``Rectification`` for one mode.

    ``adapter``: a ready adapter object (tests); ``cache``: dict shared between
    rectifiers so an adapter runs once per pair (keyed by adapter name and pair key).
    """

    def __init__(self, mode: str, adapter=None, cache: dict | None = None):
        self.mode = mode
        self.base, self.min_confidence = parse_mode(mode)
        self.yaw_check_offsets: tuple = ()
        for suffix, offsets in YAW_CHECKS.items():
            if self.base.endswith(suffix):
                self.base = self.base[: -len(suffix)]
                if self.base in ("none", "true"):
                    raise ValueError(f"rectification {mode!r}: only an adapter's yaw has ambiguities to check")
                self.yaw_check_offsets = offsets
        self.adapter = adapter
        self.AdapterPrior = None
        self.cache = cache if cache is not None else {}
        if self.base not in ("none", "true"):
            from aeromap_fg.frontend.adapters import AdapterPrior, make_adapter

            self.AdapterPrior = AdapterPrior
            if self.adapter is None:
                name, options = split_adapter_options(self.base)
                self.adapter = make_adapter(name, **options)

    def _estimate(self, uav, tile0, size0_m, agl_m, K, footprint_m, key):
        ck = (self.base, key)
        if key is not None and ck in self.cache:
            return self.cache[ck]
        # no heading prior in either protocol: adapters must find the yaw (``none`` is north-up)
        prior = build_adapter_prior(self.AdapterPrior, tile_size_m=size0_m, footprint_m=footprint_m, altitude_agl_m=agl_m,
                                    fx_px=None if K is None else float(K[0, 0]), image_width_px=float(uav.shape[1]))
        t0 = time.perf_counter()
        r = self.adapter.estimate(uav, tile0, prior)
        out = (r, 1000 * (time.perf_counter() - t0))
        if key is not None:
            self.cache[ck] = out
        return out

    def __call__(self, uav, tile0, size0_m, true_scale, true_yaw, prior_yaw=0.0, agl_m=None, K=None, footprint_m=None, key=None) -> Rectification:
        if self.base == "none":
            return Rectification(1.0, prior_yaw, None, True)
        if self.base == "true":
            return Rectification(float(true_scale), float(true_yaw), None, False)
        r, ms = self._estimate(uav, tile0, size0_m, agl_m, K, footprint_m, key)
        scale, yaw, conf = float(r.scale), float(r.yaw_rad), float(r.confidence)
        usable = adapter_estimate_usable(scale, yaw, conf, self.min_confidence or 0.0)
        extras = {k: v for k, v in r.extras.items() if isinstance(v, (int, float, str, bool, list, tuple))}
        if not usable:
            return Rectification(1.0, prior_yaw, conf, True, scale, yaw, ms, extras)
        # the localizer's altitude band: an adapter footprint too far from the expected one is refused
        expected = footprint_m if footprint_m is not None else (None if agl_m is None or K is None else agl_m / float(K[0, 0]) * uav.shape[1])
        used = scale
        if expected is not None and not adapter_scale_in_band(scale * size0_m, expected, LocalizerConfig().adapter_scale_band):
            used, extras = expected / size0_m, {**extras, "scale_refused": True}
        return Rectification(used, yaw, conf, False, scale, yaw, ms, extras, self.yaw_check_offsets)


def _scaled(tile, match_scale: float):
    """A rectified tile with the factor the UAV image is resampled by before matching (1: none)."""
    return (tile, float(match_scale)) if abs(match_scale - 1.0) > 1e-3 else tile


# --------------------------------------------------------------------------- one pair
def wrap_deg(a: float) -> float:
    """Angle in degrees wrapped to (-180, 180]."""
    a = (a + 180.0) % 360.0 - 180.0
    return 180.0 if a == -180.0 else a


def _finite_or_none(x):
    return float(x) if x is not None and math.isfinite(x) else None


def evaluate_pair(matcher, rect: Rectifier, uav, north_up_tile, rectified_tile, size0_m, true_scale, true_yaw, true_centre_map_px,
                  gsd_map, success_m, key=None, match_cache: dict | None = None, matcher_name: str = "", fallback_tile=None, **kw) -> dict:
    """One registration: rectify (mode of ``rect``), match, MAGSAC homography, centre error -> the pair's row.

    ``north_up_tile()`` renders the tile handed to adapters (ground side ``size0_m``);
    ``rectified_tile(scale, yaw)`` renders the tile matched after rectification, where
    (scale, yaw) follow the adapter contract w.r.t. that north-up tile; a fallback (and
    ``none``) matches ``fallback_tile()`` (default: the north-up tile itself), the tile the
    localizer matches without an adapter.  ``match_cache`` (dict) remembers the
    matching outcome per (matcher, pair key, tile) so identical tiles are matched once.
    """
    tile0 = north_up_tile()
    rc = rect(uav, tile0.image, size0_m, true_scale, true_yaw, 0.0, key=key, **kw)

    def attempt(tile_id, render) -> dict:
        mk = (matcher_name, key, tile_id)
        if match_cache is not None and key is not None and mk in match_cache:
            return dict(match_cache[mk])
        ta = time.perf_counter()
        tile = render()
        tm = time.perf_counter()
        if isinstance(tile, tuple):  # the localizer's matching resolution: the UAV image resampled too
            tile, f = tile
            small = cv2.resize(uav, (max(16, round(uav.shape[1] * f)), max(16, round(uav.shape[0] * f))), interpolation=cv2.INTER_AREA)
            m = matcher.match(small, tile.image)
            sx, sy = uav.shape[1] / small.shape[1], uav.shape[0] / small.shape[0]
            m = Matches((m.kpts_uav + 0.5) * [sx, sy] - 0.5, m.kpts_tile, m.confidence)
        else:
            m = matcher.match(uav, tile.image)
        t_match = time.perf_counter() - tm
        if len(m):
            kt = np.round(m.kpts_tile).astype(int).clip(0, tile.out_px - 1)
            m = m.subset(tile.valid_mask[kt[:, 1], kt[:, 0]])
        v = verify(m.kpts_uav, m.kpts_tile, "homography", 4.0)
        err = centre_error_m(tile.tile_to_map @ v.matrix, (uav.shape[1], uav.shape[0]), true_centre_map_px, gsd_map) if v.ok else float("inf")
        out = {"success": bool(err <= success_m), "centre_error_m": _finite_or_none(err), "n_matches": int(len(m)),
               "n_inliers": int(v.n_inliers), "verified": bool(v.ok), "ms_match": 1000 * t_match,
               "ms_other": 1000 * (time.perf_counter() - ta - t_match)}
        if match_cache is not None and key is not None:
            match_cache[mk] = dict(out)
        return out

    def rectified(offset: float) -> dict:
        if rc.fallback:
            return attempt(("north-up",), lambda: tile0 if fallback_tile is None else fallback_tile())
        yw = rc.yaw + math.radians(offset)
        return attempt((round(rc.scale, 12), round(yw, 12)), lambda: rectified_tile(rc.scale, yw))

    # the localizer's yaw check, scored by homography inliers
    offsets = rc.yaw_check_offsets if not rc.fallback else ()
    tried = yaw_check_attempts(rectified, offsets, lambda r: r["n_inliers"], LocalizerConfig().yaw_check_inliers)
    offset_used, out = max(tried, key=lambda t: (t[1]["verified"], t[1]["n_inliers"]))
    out = {**out, **{k: sum(t[1][k] for t in tried) for k in ("ms_match", "ms_other")}}
    hypotheses = len(tried)
    yaw_used = rc.yaw + math.radians(offset_used)
    true_yaw_deg = math.degrees(true_yaw) % 360.0
    yaw_err = abs(wrap_deg(math.degrees(yaw_used) - true_yaw_deg))
    row = {"pair": key, "true_scale": float(true_scale), "true_yaw_deg": true_yaw_deg, "abs_yaw_deg": abs(wrap_deg(true_yaw_deg)),
           "adapter_scale": _finite_or_none(rc.adapter_scale), "adapter_yaw_deg": None if rc.adapter_yaw is None or not math.isfinite(rc.adapter_yaw) else math.degrees(rc.adapter_yaw) % 360.0,
           "confidence": rc.confidence, "fallback": rc.fallback, "scale": float(rc.scale), "yaw_deg": math.degrees(yaw_used) % 360.0,
           "yaw_hypotheses": hypotheses, "yaw_offset_deg": offset_used,
           "yaw_error_deg": yaw_err, "scale_ratio": float(rc.scale / true_scale), **out, "ms_adapter": rc.ms_adapter}
    if rc.extras:
        row["adapter_extras"] = rc.extras
    # cached work is reported at what a standalone run of this mode would spend
    row["ms_total"] = rc.ms_adapter + out["ms_match"] + out["ms_other"]
    return row


# --------------------------------------------------------------------------- summaries
def bin_labels(edges, unit: str = "", lo_name: str = "<", hi_name: str = ">") -> list[str]:
    """Labels for ``np.digitize(x, edges)`` bins: ["<e0", "e0-e1", ..., ">ek"]."""
    e = [f"{x:g}" for x in edges]
    return [f"{lo_name}{e[0]}{unit}"] + [f"{a}-{b}{unit}" for a, b in zip(e[:-1], e[1:])] + [f"{hi_name}{e[-1]}{unit}"]


def breakdown(rows: list[dict], value_key: str, inner_edges, labels: list[str]) -> dict:
    """Success per bin of ``row[value_key]`` (bins of ``np.digitize(value, inner_edges)``, left-closed)."""
    if len(labels) != len(inner_edges) + 1:
        raise ValueError("breakdown: need one label more than inner edges")
    idx = np.digitize([r[value_key] for r in rows], inner_edges) if rows else np.array([], int)
    out = {}
    for b, label in enumerate(labels):
        sel = [r for r, i in zip(rows, idx) if i == b]
        k = sum(bool(r["success"]) for r in sel)
        out[label] = {"n": len(sel), "n_success": k, "success_rate": (k / len(sel)) if sel else None}
    return out


def yaw_bins() -> tuple[list[float], list[str]]:
    inner = list(YAW_EDGES_DEG[1:-1])
    labels = [f"{a:g}-{b:g}" for a, b in zip(YAW_EDGES_DEG[:-1], YAW_EDGES_DEG[1:])]
    return inner, labels


def naip_bin_spec() -> dict:
    yi, yl = yaw_bins()
    return {"yaw": ("abs_yaw_deg", yi, yl), "scale": ("true_scale", list(SCALE_EDGES), bin_labels(SCALE_EDGES))}


def agl_bin_spec(agl_values) -> dict:
    """|yaw| bins and AGL terciles of the given altitudes (same cases for every mode)."""
    yi, yl = yaw_bins()
    q = [float(x) for x in np.quantile(np.asarray(agl_values, float), [1 / 3, 2 / 3])]
    lo, hi = float(np.min(agl_values)), float(np.max(agl_values))
    labels = [f"{lo:.0f}-{q[0]:.0f} m", f"{q[0]:.0f}-{q[1]:.0f} m", f"{q[1]:.0f}-{hi:.0f} m"]
    return {"yaw": ("abs_yaw_deg", yi, yl), "agl": ("agl_m", q, labels)}


def adapter_accuracy(rows: list[dict]) -> dict | None:
    """How right the adapter's own (ungated) estimates were on these pairs."""
    est = [r for r in rows if r.get("adapter_scale") is not None and r.get("adapter_yaw_deg") is not None]
    if not est:
        return None
    yaw_err = np.array([abs(wrap_deg(r["adapter_yaw_deg"] - r["true_yaw_deg"])) for r in est])
    log_s = np.array([abs(math.log(r["adapter_scale"] / r["true_scale"])) for r in est])
    conf = np.array([r["confidence"] for r in est], float)
    return {"n": len(est), "yaw_within_10deg": float(np.mean(yaw_err <= 10)), "yaw_flipped_180": float(np.mean(yaw_err >= 170)),
            "scale_within_10pct": float(np.mean(log_s <= math.log(1.1))), "median_abs_log_scale": float(np.median(log_s)),
            "median_yaw_error_deg": float(np.median(yaw_err)), "median_confidence": float(np.median(conf)),
            "fallback_rate": float(np.mean([bool(r["fallback"]) for r in est]))}


def summarize(rows: list[dict], bins: dict | None = None) -> dict:
    """Overall success, per-bin success (``bins``: name -> (row key, inner edges, labels)), costs, and the rows."""
    err = np.array([np.inf if r["centre_error_m"] is None else r["centre_error_m"] for r in rows])
    ok = np.array([r["success"] for r in rows], bool)
    out = {"n": len(rows), "success_rate": float(ok.mean()) if len(ok) else 0.0,
           "median_centre_error_m_success": float(np.median(err[ok])) if ok.any() else None,
           "mean_inliers": float(np.mean([r["n_inliers"] for r in rows])) if rows else 0.0,
           "ms_per_frame": float(np.mean([r["ms_total"] for r in rows])) if rows else 0.0,
           "ms_match": float(np.mean([r["ms_match"] for r in rows])) if rows else 0.0,
           "ms_adapter": float(np.mean([r["ms_adapter"] for r in rows])) if rows else 0.0}
    for name, (key, inner, labels) in (bins or {}).items():
        out[f"by_{name}"] = breakdown(rows, key, inner, labels)
    acc = adapter_accuracy(rows)
    if acc is not None:
        out["adapter"] = acc
    out["rows"] = rows
    return out


# --------------------------------------------------------------------------- data sets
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


def _make_rectifiers(modes, adapter_cache) -> list[Rectifier]:
    out = []
    for mode in modes:
        try:
            out.append(Rectifier(mode, cache=adapter_cache))
        except ValueError:
            raise
        except Exception as exc:  # an adapter not built / not installed: report, keep going
            print(f"skip adapter {mode}: {exc}", file=sys.stderr)
    return out


def _progress(total: int, desc: str):
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, leave=False, file=sys.stderr, mininterval=5)
    except ImportError:  # pragma: no cover
        return None


def attribute_losses(none_rows: list[dict], adapter_rows: list[dict], rerun) -> dict:
    """Swap test on the pairs the adapter loses against ``none``: re-match with (its scale,
    the true yaw) and with (the true scale, its yaw); ``rerun(pair, scale, yaw) -> success``."""
    none = {r["pair"]: r for r in none_rows}
    pairs = []
    for r in adapter_rows:
        if r["fallback"] or r["success"] or not none[r["pair"]]["success"]:
            continue
        true_yaw = math.radians(r["true_yaw_deg"])
        pairs.append({"pair": r["pair"], "scale_ratio": r["scale_ratio"], "yaw_error_deg": r["yaw_error_deg"],
                      "with_true_yaw": bool(rerun(r["pair"], r["scale"], true_yaw)),
                      "with_true_scale": bool(rerun(r["pair"], r["true_scale"], math.radians(r["yaw_deg"])))})
    return {"lost": len(pairs), "won_with_true_yaw": sum(p["with_true_yaw"] for p in pairs),
            "won_with_true_scale": sum(p["with_true_scale"] for p in pairs), "pairs": pairs}


def naip_match_tile(map_site, prior_en, view_m: float, view_px: int, scale: float, yaw: float, margin: float, prior_sigma_m: float):
    """The tile matched for a NAIP pair rectified by (scale, yaw) (contract w.r.t. the north-up tile of side ``view_m``).

    ``margin`` = 0 (the old protocol): exactly the estimated footprint at ``view_px``.
    Otherwise as the localizer (``footprint_margin`` and ``2 x prior_radius_m``): side =
    margin x estimated width + 2 x prior sigma, at the estimated UAV ground resolution,
    so an under-estimated scale or the prior error still leaves overlap.
    """
    width = scale * view_m
    if margin <= 0:
        return map_site.tile(prior_en, view_m, view_px, yaw_rad=yaw, scale=scale)
    # the localizer's tile geometry (its matching-resolution rule) with this bench's margin and
    # radius; at the protocol's 5 m views over a 0.6-1 m map it matches at the view's own GSD
    geo = tile_geometry(width, prior_sigma_m, view_px, map_site.grid.gsd_m, LocalizerConfig(footprint_margin=margin))
    return _scaled(map_site.tile(prior_en, geo.side_m, geo.px, yaw_rad=yaw), geo.match_scale)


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
    bins = naip_bin_spec()
    results = {}
    adapter_cache: dict = {}
    rects = _make_rectifiers(args.adapters, adapter_cache)
    for matcher_name in args.matchers:
        matcher = make_matcher(matcher_name, **({"num_threads": args.threads} if matcher_name != "sift" else {}))
        match_cache: dict = {}
        for rect in rects:
            rows = []
            bar = _progress(len(cases), f"{matcher_name} {rect.mode}")
            for i, case in enumerate(cases):
                p = case["prior"]
                north_up = lambda p=p: map_site.tile(p, args.view_m, args.view_px)  # noqa: E731
                rectified = lambda sc, yw, p=p: naip_match_tile(map_site, p, args.view_m, args.view_px, sc, yw, args.tile_margin, args.prior_sigma)  # noqa: E731
                rows.append(evaluate_pair(matcher, rect, case["view"], north_up, rectified, args.view_m, case["scale"], case["yaw"],
                                          case["centre_px"], map_site.grid.gsd_m, args.success_m, key=i, match_cache=match_cache,
                                          matcher_name=matcher_name, fallback_tile=lambda r=rectified: r(1.0, 0.0), footprint_m=args.view_m))
                if bar is not None:
                    bar.update()
            if bar is not None:
                bar.close()
            r = results[f"{matcher_name}|{rect.mode}"] = summarize(rows, bins)
            print(f"{matcher_name:18s} {rect.mode:20s} success {r['success_rate']:6.1%}  ms/frame {r['ms_per_frame']:7.0f}", flush=True)
        if args.attribute:
            for rect in rects:
                key = f"{matcher_name}|{rect.mode}"
                if rect.adapter is None or f"{matcher_name}|none" not in results:
                    continue

                def rerun(i, sc, yw):
                    case, p = cases[i], cases[i]["prior"]
                    rectified = lambda sc_, yw_, p=p: naip_match_tile(map_site, p, args.view_m, args.view_px, sc_, yw_, args.tile_margin, args.prior_sigma)  # noqa: E731
                    north_up = lambda p=p: map_site.tile(p, args.view_m, args.view_px)  # noqa: E731
                    # "true" rectification handed the mixed (scale, yaw): only success is read
                    return evaluate_pair(matcher, Rectifier("true"), case["view"], north_up, rectified, args.view_m, sc, yw, case["centre_px"],
                                         map_site.grid.gsd_m, args.success_m, key=i, match_cache=match_cache, matcher_name=matcher_name)["success"]

                results[key]["attribution"] = attribute_losses(results[f"{matcher_name}|none"]["rows"], results[key]["rows"], rerun)
                a = results[key]["attribution"]
                print(f"{matcher_name:18s} {rect.mode:20s} lost {a['lost']}: won back with the true yaw {a['won_with_true_yaw']}, "
                      f"with the true scale {a['won_with_true_scale']}", flush=True)
    return {"dataset": "naip", "map_year": args.map_year, "view_year": args.view_year, "pairs": args.pairs, "view_m": args.view_m,
            "view_px": args.view_px, "scale_range": [args.scale_min, args.scale_max], "prior_sigma_m": args.prior_sigma,
            "success_m": args.success_m, "seed": args.seed, "tile_margin": args.tile_margin, "bins": {k: v[2] for k, v in bins.items()},
            "results": results}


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
    bins = agl_bin_spec([c["agl"] for c in cases]) if cases else {}
    results = {}
    adapter_cache: dict = {}
    rects = _make_rectifiers(args.adapters, adapter_cache)
    for matcher_name in args.matchers:
        matcher = make_matcher(matcher_name, **({"num_threads": args.threads} if matcher_name != "sift" else {}))
        match_cache: dict = {}
        for rect in rects:
            rows = []
            for i, case in enumerate(cases):
                site, p, size0, W = case["site"], case["prior"], case["size0"], case["image"].shape[1]

                def rectified(sc, yw, site=site, p=p, size0=size0, W=W):
                    # the localizer's tile geometry and matching resolution, with this bench's radius
                    geo = tile_geometry(sc * size0, args.prior_sigma, W, site.grid.gsd_m, LocalizerConfig())
                    return _scaled(site.tile(p, geo.side_m, geo.px, yaw_rad=yw), geo.match_scale)

                north_up = lambda site=site, p=p, size0=size0, px=case["px"]: site.tile(p, size0, px)  # noqa: E731
                row = evaluate_pair(matcher, rect, case["image"], north_up, rectified, size0, case["scale"], case["yaw"],
                                    case["centre_px"], site.grid.gsd_m, args.success_m, key=i, match_cache=match_cache,
                                    matcher_name=matcher_name, agl_m=case["agl"], K=case["K"])
                row.update(agl_m=float(case["agl"]), flight=case["flight"])
                rows.append(row)
            r = results[f"{matcher_name}|{rect.mode}"] = summarize(rows, bins)
            print(f"{matcher_name:18s} {rect.mode:20s} success {r['success_rate']:6.1%}  ms/frame {r['ms_per_frame']:7.0f}", flush=True)
    return {"dataset": "flights", "flights": [str(f) for f in args.flight], "frames": len(cases), "every": args.every,
            "prior_sigma_m": args.prior_sigma, "success_m": args.success_m, "seed": args.seed,
            "bins": {k: v[2] for k, v in bins.items()}, "results": results}


# --------------------------------------------------------------------------- gate calibration
def _row_usable(r: dict, threshold: float) -> bool:
    """Whether a report row's adapter estimate passes ``threshold`` (the localizer's test)."""
    return adapter_estimate_usable(r["adapter_scale"] if r["adapter_scale"] is not None else float("nan"),
                                   math.radians(r["adapter_yaw_deg"]) if r["adapter_yaw_deg"] is not None else float("nan"),
                                   r["confidence"] if r["confidence"] is not None else -1.0, threshold)


def gated_success(none_rows: list[dict], adapter_rows: list[dict], threshold: float) -> np.ndarray:
    """Per-pair success of ``adapter@threshold`` composed from the ``none`` and adapter rows of the same pairs."""
    by_pair = {r["pair"]: r for r in none_rows}
    return np.array([bool(r["success"]) if _row_usable(r, threshold) else bool(by_pair[r["pair"]]["success"]) for r in adapter_rows], bool)


_MATCH_FIELDS = ("success", "centre_error_m", "n_matches", "n_inliers", "ms_match", "ms_other")


def compose_gated_rows(none_rows: list[dict], adapter_rows: list[dict], threshold: float) -> list[dict]:
    """The rows a run of ``adapter@threshold`` produces, from the same run's ``none`` and adapter rows.

    Exact: a gated pair above the threshold matches the adapter's tile, one below matches
    the ``none`` tile (``evaluate_pair`` re-uses those very matches in a run)."""
    by_pair = {r["pair"]: r for r in none_rows}
    out = []
    for r in adapter_rows:
        row = dict(r, fallback=False)
        if not _row_usable(r, threshold):
            n = by_pair[r["pair"]]
            row.update({k: n[k] for k in _MATCH_FIELDS if k in n})
            row.update(fallback=True, scale=n["scale"], yaw_deg=n["yaw_deg"], yaw_error_deg=n["yaw_error_deg"], scale_ratio=n["scale_ratio"])
        row["ms_total"] = row.get("ms_adapter", 0.0) + row.get("ms_match", 0.0) + row.get("ms_other", 0.0)
        out.append(row)
    return out


def apply_gate(report: dict, adapter: str, thresholds: dict[str, float], label: str) -> list[str]:
    """Add ``matcher|adapter@label`` results (per-matcher ``thresholds``) composed from the report's own rows."""
    bins = naip_bin_spec() if report.get("dataset") == "naip" else None
    if bins is None:
        agl = [r["agl_m"] for r in next(iter(report["results"].values()))["rows"]]
        bins = agl_bin_spec(agl)
    added = []
    for matcher, t in thresholds.items():
        nk, ak = f"{matcher}|none", f"{matcher}|{adapter}"
        if nk not in report["results"] or ak not in report["results"]:
            continue
        rows = compose_gated_rows(report["results"][nk]["rows"], report["results"][ak]["rows"], t)
        key = f"{matcher}|{adapter}@{label}"
        report["results"][key] = summarize(rows, bins)
        report["results"][key]["threshold"] = t
        added.append(key)
    return added


def calibrate_gate(reports: list[dict], adapter: str) -> dict:
    """Choose the confidence gate of ``adapter`` on calibration reports (module docstring).

    Objective: success rate averaged over every (report, matcher) that has both ``none``
    and ``adapter`` rows; candidates 0 and midpoints of the sorted observed confidences;
    ties go to the lowest threshold.
    """
    groups = []
    confs = []
    for rep in reports:
        res = rep["results"]
        for key in res:
            matcher, mode = key.split("|")
            if mode != adapter or f"{matcher}|none" not in res:
                continue
            rows = res[key]["rows"]
            groups.append((f"{rep.get('map_year', '?')}|{matcher}", res[f"{matcher}|none"]["rows"], rows))
            confs += [r["confidence"] for r in rows if r["confidence"] is not None]
    if not groups:
        raise ValueError(f"no report has both 'none' and {adapter!r} rows to calibrate on")
    c = np.unique(np.round(confs, 6))
    candidates = [0.0] + [float(x) for x in (c[:-1] + c[1:]) / 2] + ([float(c[-1]) + 1e-6] if len(c) else [])
    table = []
    for t in candidates:
        per = {name: float(gated_success(nr, ar, t).mean()) for name, nr, ar in groups}
        table.append({"threshold": t, "mean_success": float(np.mean(list(per.values()))), "per_group": per})
    best = max(table, key=lambda r: (round(r["mean_success"], 9), -r["threshold"]))
    ungated = table[0]
    none_only = {name: float(np.mean([bool(r["success"]) for r in nr])) for name, nr, _ in groups}
    # the same choice per matcher (mean over the calibration reports of that matcher only)
    per_matcher = {}
    for matcher in dict.fromkeys(name.split("|", 1)[1] for name, _, _ in groups):
        names = [name for name, _, _ in groups if name.split("|", 1)[1] == matcher]
        score = lambda r, names=names: float(np.mean([r["per_group"][n] for n in names]))  # noqa: E731
        b = max(table, key=lambda r, score=score: (round(score(r), 9), -r["threshold"]))
        per_matcher[matcher] = {"threshold": b["threshold"], "mean_success": score(b), "ungated_mean_success": score(ungated),
                                "none_mean_success": float(np.mean([none_only[n] for n in names]))}
    return {"adapter": adapter, "threshold": best["threshold"], "mean_success": best["mean_success"], "per_group": best["per_group"],
            "ungated_mean_success": ungated["mean_success"], "ungated_per_group": ungated["per_group"],
            "none_per_group": none_only, "none_mean_success": float(np.mean(list(none_only.values()))), "per_matcher": per_matcher,
            "curve": table}


# --------------------------------------------------------------------------- tables
def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f}"


def format_tables(report: dict) -> str:
    """Markdown: success overall and per bin for every matcher x rectification, then the adapters' own accuracy."""
    res = report["results"]
    if not res:
        return "(no results)\n"
    first = next(iter(res.values()))
    bin_names = [k for k in first if k.startswith("by_")]
    heads = []
    for b in bin_names:
        what = {"by_yaw": "|yaw| {} deg", "by_scale": "scale {}", "by_agl": "AGL {}"}.get(b, b[3:] + " {}")
        heads += [f"{what.format(label)} (n={v['n']})" for label, v in first[b].items()]
    lines = [f"Success (%) within {report['success_m']:g} m, overall and per bin (n pairs per bin in the header).", "",
             "| matcher | rectification | overall (n=%d) | " % first["n"] + " | ".join(heads) + " | median error of successes (m) | ms/frame |",
             "|---|---|" + "---:|" * (1 + len(heads) + 2)]
    for key, r in res.items():
        matcher, mode = key.split("|")
        cells = [_pct(v["success_rate"]) for b in bin_names for v in r[b].values()]
        med = "-" if r["median_centre_error_m_success"] is None else f"{r['median_centre_error_m_success']:.1f}"
        lines.append(f"| {matcher} | {mode} | **{_pct(r['success_rate'])}** | " + " | ".join(cells) + f" | {med} | {r['ms_per_frame']:.0f} |")
    acc_rows = {}
    for key, r in res.items():
        mode = key.split("|")[1]
        if "adapter" in r and mode not in acc_rows:
            acc_rows[mode] = r["adapter"]
    if acc_rows:
        lines += ["", "Adapter estimates themselves (ungated; the same for every matcher):", "",
                  "| rectification | yaw within 10 deg (%) | yaw off by ~180 deg (%) | scale within 10% (%) | median abs log-scale error | median yaw error (deg) | median confidence | fallback (%) |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for mode, a in acc_rows.items():
            lines.append(f"| {mode} | {_pct(a['yaw_within_10deg'])} | {_pct(a['yaw_flipped_180'])} | {_pct(a['scale_within_10pct'])} | "
                         f"{a['median_abs_log_scale']:.3f} | {a['median_yaw_error_deg']:.1f} | {a['median_confidence']:.3f} | {_pct(a['fallback_rate'])} |")
    att = [(k, r["attribution"]) for k, r in res.items() if "attribution" in r]
    if att:
        lines += ["", "Swap test on the lost pairs: re-matched with the adapter's scale and the true yaw, and with the true scale and its yaw:", "",
                  "| matcher | rectification | lost | won back with the true yaw | won back with the true scale |", "|---|---|---:|---:|---:|"]
        for k, a in att:
            m, mode = k.split("|")
            lines.append(f"| {m} | {mode} | {a['lost']} | {a['won_with_true_yaw']} | {a['won_with_true_scale']} |")
    return "\n".join(lines) + "\n" + format_gains_and_losses(res)


def gains_and_losses(res: dict) -> list[dict]:
    """Per matcher x adapter: pairs won and lost against ``none``, and what was wrong on the lost ones."""
    out = []
    for key, r in res.items():
        matcher, mode = key.split("|")
        if "adapter" not in r or f"{matcher}|none" not in res:
            continue
        none = {x["pair"]: x for x in res[f"{matcher}|none"]["rows"]}
        lost = [x for x in r["rows"] if none[x["pair"]]["success"] and not x["success"]]
        gained = [x for x in r["rows"] if x["success"] and not none[x["pair"]]["success"]]
        used = [x for x in lost if not x["fallback"]]
        out.append({"matcher": matcher, "rectification": mode, "gained": len(gained), "lost": len(lost),
                    "lost_scale_off_10pct": sum(abs(math.log(x["scale_ratio"])) > math.log(1.1) for x in used),
                    "lost_scale_under_0.75": sum(x["scale_ratio"] < 0.75 for x in used),
                    "lost_yaw_off_10deg": sum(x["yaw_error_deg"] > 10 for x in used),
                    "lost_yaw_flipped_180": sum(x["yaw_error_deg"] >= 170 for x in used),
                    "lost_both_right": sum(abs(math.log(x["scale_ratio"])) <= math.log(1.1) and x["yaw_error_deg"] <= 10 for x in used),
                    "lost_median_confidence": float(np.median([x["confidence"] for x in used])) if used else None})
    return out


def format_gains_and_losses(res: dict) -> str:
    g = gains_and_losses(res)
    if not g:
        return ""
    lines = ["", "Pairs an adapter wins / loses against `none` (same pairs, same matcher), and what its estimate got wrong on the lost ones:", "",
             "| matcher | rectification | won | lost | lost: scale off > 10% | lost: scale < 0.75 x true | lost: yaw off > 10 deg | lost: yaw off ~180 deg | lost: scale and yaw right | lost: median confidence |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for x in g:
        mc = "-" if x["lost_median_confidence"] is None else f"{x['lost_median_confidence']:.3f}"
        lines.append(f"| {x['matcher']} | {x['rectification']} | {x['gained']} | {x['lost']} | {x['lost_scale_off_10pct']} | {x['lost_scale_under_0.75']} | "
                     f"{x['lost_yaw_off_10deg']} | {x['lost_yaw_flipped_180']} | {x['lost_both_right']} | {mc} |")
    return "\n".join(lines) + "\n"


def format_header(report: dict) -> str:
    if report["dataset"] == "naip":
        return (f"NAIP map {report['map_year']} vs view {report['view_year']}: {report['pairs']} pairs, view {report['view_m']:g} m at "
                f"{report['view_px']} px, scale U{tuple(report['scale_range'])}, any yaw, prior error N(0, {report['prior_sigma_m']:g} m) "
                f"per axis, seed {report['seed']}.")
    return f"Flights {', '.join(Path(f).name for f in report['flights'])}: {report['frames']} frames (every {report['every']}), seed {report['seed']}."


def print_table(report: dict) -> None:
    print("\n" + format_header(report) + "\n\n" + format_tables(report))


# --------------------------------------------------------------------------- CLI
def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="dataset", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--matchers", default="sift,xfeat-lighterglue,aliked-lightglue", type=lambda s: s.split(","))
    common.add_argument("--adapters", default="none,true,fourier-mellin,learned", type=lambda s: s.split(","),
                        help="rectifications: none, true, an adapter name, NAME:KEY=VALUE;... (adapter options), NAME@CONFIDENCE (gated)")
    common.add_argument("--success-m", type=float, default=20.0)
    common.add_argument("--prior-sigma", type=float, default=20.0, help="tile centre error per axis (m)")
    common.add_argument("--seed", type=int, default=0)
    common.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "1")))
    common.add_argument("--out", type=Path, help="JSON report (with every pair's row)")
    common.add_argument("--md", type=Path, help="markdown tables")
    n = sub.add_parser("naip", parents=[common], help="real NAIP map-vs-map pairs across years")
    n.add_argument("--data", default=str(REPO.parent / "shared" / "data" / "naip_nd"))
    n.add_argument("--map-year", default="2015", choices=sorted(NAIP_YEARS))
    n.add_argument("--view-year", default="2020", choices=sorted(NAIP_YEARS))
    n.add_argument("--pairs", type=int, default=30)
    n.add_argument("--view-m", type=float, default=1500.0)
    n.add_argument("--view-px", type=int, default=300)
    n.add_argument("--scale-min", type=float, default=0.7)
    n.add_argument("--scale-max", type=float, default=1.4)
    n.add_argument("--attribute", action="store_true", help="swap test on the pairs each adapter loses against none (extra matching)")
    n.add_argument("--tile-margin", type=float, default=1.4,
                   help="matched tile side = margin x estimated footprint + 2 x prior sigma, as the localizer; 0: exactly the footprint (old protocol)")
    f = sub.add_parser("flights", parents=[common], help="simulator flights against their site")
    f.add_argument("--flight", nargs="+", required=True)
    f.add_argument("--site")
    f.add_argument("--every", type=int, default=5)
    f.add_argument("--limit", type=int, default=40, help="frames per flight")
    t = sub.add_parser("table", help="print (and --md write) the tables of an existing JSON report")
    t.add_argument("report", type=Path)
    t.add_argument("--md", type=Path)
    g = sub.add_parser("gate", help="choose an adapter's confidence gate on calibration reports (JSON from naip/flights)")
    g.add_argument("reports", nargs="+", type=Path)
    g.add_argument("--adapter", default="fourier-mellin")
    g.add_argument("--out", type=Path, help="JSON with the chosen threshold and the success-vs-threshold curve")
    g.add_argument("--apply", type=Path, help="held-out JSON report: add ADAPTER@per-matcher (the per-matcher thresholds), composed "
                   "exactly from its none and ADAPTER rows, and rewrite it (and --md)")
    g.add_argument("--md", type=Path, help="with --apply: rewrite this markdown table file")
    args = p.parse_args(argv)
    for mode in getattr(args, "adapters", []):
        try:
            parse_mode(mode)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    if args.dataset == "table":
        report = json.loads(args.report.read_text())
        print_table(report)
        if args.md:
            write_md(args.md, report, report.get("command", ""))
        return 0
    if args.dataset == "gate":
        cal = calibrate_gate([json.loads(Path(r).read_text()) for r in args.reports], args.adapter)
        print(f"{args.adapter}: chosen gate {cal['threshold']:.4f}: mean success {cal['mean_success']:.1%} "
              f"(ungated {cal['ungated_mean_success']:.1%}, none {cal['none_mean_success']:.1%})")
        print("| map year, matcher | none | ungated | gated |\n|---|---:|---:|---:|")
        for name, v in cal["per_group"].items():
            print(f"| {name} | {_pct(cal['none_per_group'][name])} | {_pct(cal['ungated_per_group'][name])} | {_pct(v)} |")
        print("\nper matcher (mean over the calibration reports):\n| matcher | gate | none | ungated | gated |\n|---|---:|---:|---:|---:|")
        for m, v in cal["per_matcher"].items():
            print(f"| {m} | {v['threshold']:.4f} | {_pct(v['none_mean_success'])} | {_pct(v['ungated_mean_success'])} | {_pct(v['mean_success'])} |")
        if args.apply:
            held = json.loads(args.apply.read_text())
            added = apply_gate(held, args.adapter, {m: v["threshold"] for m, v in cal["per_matcher"].items()}, "per-matcher")
            held["gate_calibration"] = {"reports": [str(r) for r in args.reports], "adapter": args.adapter, "threshold": cal["threshold"],
                                        "per_matcher": {m: v["threshold"] for m, v in cal["per_matcher"].items()},
                                        "note": "ADAPTER@per-matcher rows composed from this report's none and ADAPTER rows (exact)"}
            args.apply.write_text(json.dumps(held, indent=1))
            print(f"added {', '.join(added)} to {args.apply}")
            print_table(held)
            if args.md:
                write_md(args.md, held, held.get("command", ""))
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(cal, indent=2))
            print(f"wrote {args.out}")
        return 0
    report = run_naip(args) if args.dataset == "naip" else run_flights(args)
    report["command"] = "python eval/registration.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print_table(report)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.out}")
    if args.md:
        write_md(args.md, report, report["command"])
    return 0


def write_md(path: Path, report: dict, command: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# Registration benchmark\n\n{format_header(report)}\n\n" + (f"Command: `{command}`\n\n" if command else "")
                    + format_tables(report))
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
