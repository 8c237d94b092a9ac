"""One registration pair of the bench: rectify (a mode), match, MAGSAC homography, centre error -> the pair's row."""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from aeromap_fg.frontend.localizer import LocalizerConfig, yaw_check_attempts
from aeromap_fg.frontend.matchers import Matches
from aeromap_fg.frontend.verification import centre_error_m, verify

from .modes import Rectifier


def scaled_tile(tile, match_scale: float):
    """A rectified tile with the factor the UAV image is resampled by before matching (1: none)."""
    return (tile, float(match_scale)) if abs(match_scale - 1.0) > 1e-3 else tile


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

    # the localizer's yaw check with its default yaw_check_turns: tile (the tile rendered at each
    # turned heading), scored by homography inliers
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


