"""The rectification mini-language of the registration bench: ``none``, ``true``, an adapter
``NAME`` with options ``NAME:KEY=VALUE;...``, gated ``NAME@C``, and the yaw check ``NAME+flip`` /
``NAME+turns`` (see the package docstring); a :class:`Rectifier` turns one mode into the
(scale, yaw) a pair is matched with, by the localizer's own tests."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

from aeromap_fg.frontend.localizer import LocalizerConfig, adapter_estimate_usable, adapter_scale_in_band, build_adapter_prior

#: ``NAME+flip`` / ``NAME+turns``: the adapter with the localizer's yaw check, turning a weak
#: rectification by these offsets (deg): its 180-degree ambiguity / also the street grids' 90
YAW_CHECKS = {"+flip": (180.0,), "+turns": (90.0, 180.0, 270.0)}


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


def make_rectifiers(modes: list[str], adapter_cache: dict) -> list[Rectifier]:
    """One Rectifier per mode, sharing ``adapter_cache``; an adapter that cannot be built is reported and skipped."""
    out = []
    for mode in modes:
        try:
            out.append(Rectifier(mode, cache=adapter_cache))
        except ValueError:
            raise
        except Exception as exc:  # an adapter not built / not installed: report, keep going
            print(f"skip adapter {mode}: {exc}", file=sys.stderr)
    return out
