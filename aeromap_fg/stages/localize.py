"""Stage ``localize``: the front end over a flight's map-update frames -> a measurements CSV.

Offline priors, as in the paper: each frame's tile is centred at the flight's reference
pose at the frame time plus a seeded horizontal error N(0, prior_sigma_m^2) per axis and a
heading error.  ``main`` is the one entry point (the CLI, the demo, the paper tables and the
benchmarks call it or :func:`localize_flight`); the CSV carries ``t_arrival`` = capture +
latency (measured front-end wall time or a constant).  A frame whose image is missing,
undecodable or a truncated JPEG becomes a row with status ``unreadable_image`` (timestamp
kept, a warning on stderr) and the flight goes on.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from aeromap_fg.config import load_yaml, merge, resolve_preset, save_resolved
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.measurements import write_measurements
from aeromap_fg.types import EXTRA_COLUMNS, PoseMeasurement, Status

log = logging.getLogger(__name__)


def check_options(*, prior_sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, every: int = 1,
                  limit: int | None = None) -> None:
    """Refuse option values that would silently give a wrong result (one-line InputError naming the option).

    NaN passes every ``<`` test (a NaN sigma made a noise-free prior), and ``limit=-1`` sliced
    off the last frame; so each value is checked for what it must be, not for what it must not."""
    for name, value in (("prior_sigma_m (--prior-sigma)", prior_sigma_m), ("heading_sigma_deg (--heading-sigma)", heading_sigma_deg)):
        try:
            finite = math.isfinite(float(value))
        except (TypeError, ValueError):
            finite = False
        if not (finite and value >= 0):
            raise InputError(f"{name} must be a finite number >= 0, not {value!r}")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"every (--every) must be an integer >= 1, not {every!r}")
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 1):
        raise InputError(f"limit (--limit) must be an integer >= 1 (or omitted for all frames), not {limit!r}")


def unreadable_frame(t: float, reason: str) -> PoseMeasurement:
    """The row of a frame whose image could not be read: timestamp kept, pose empty."""
    log.warning("%s; frame at t=%.6f marked %s", reason, t, Status.UNREADABLE_IMAGE.value)
    return PoseMeasurement(float(t), np.full((4, 4), np.nan), np.full((6, 6), np.nan), None,
                           Status.UNREADABLE_IMAGE.value, {})


def merge_frontend(preset: dict, overrides: dict | None = None) -> dict:
    """A front-end preset's keys with ``overrides`` on top.  A preset's ``matcher_config`` holds
    its own matcher's options (SIFT's contrast threshold is no XFeat option): when the overrides
    name another matcher, it starts from its own defaults (plus the overrides' ``matcher_config``)."""
    overrides = overrides or {}
    other = overrides.get("matcher") not in (None, preset.get("matcher"))
    if other and preset.get("matcher_config"):
        log.warning("matcher %s is not the preset's %r: the preset's matcher_config is not used (matcher_config "
                    "in the overrides gives its options)", overrides["matcher"], preset.get("matcher"))
        preset = {k: v for k, v in preset.items() if k != "matcher_config"}
    return merge(preset, overrides)


def frontend_config(preset: str | Path = "default", overrides: dict | None = None):
    """The front end's LocalizerConfig from a preset plus overrides (:func:`merge_frontend`)."""
    from aeromap_fg.frontend.localizer import LocalizerConfig

    return LocalizerConfig.from_mapping(merge_frontend(load_yaml(resolve_preset(preset, "frontend")), overrides))


def with_latency(measurements: list[PoseMeasurement], latency: str | float) -> list[PoseMeasurement]:
    """Arrival = capture + latency: the measured front-end wall time (``ms_total``) or a constant."""
    out = []
    for m in measurements:
        if latency == "measured":
            ms = m.extras.get("ms_total")
            delay = float(ms) / 1000.0 if isinstance(ms, (int, float)) and np.isfinite(ms) else 0.0
        else:
            try:
                delay = float(latency)
            except (TypeError, ValueError):
                raise ConfigError(f"latency must be 'measured' or seconds, not {latency!r}") from None
        out.append(replace(m, t_arrival=m.t_capture + delay))
    return out


def localize_flight(site, flight, config=None, *, prior_sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, seed: int = 0,
                    every: int = 1, limit: int | None = None, progress: bool = True, localizer=None) -> list[PoseMeasurement]:
    """The front end over a flight's map-update frames with offline priors (reference + seeded error).

    As in the paper, each frame's tile is centred at the reference pose at the frame time
    plus a horizontal error N(0, prior_sigma_m^2) per axis and a heading error; failed
    frames keep their timestamp and carry the reason in ``status``.  ``localizer``: any
    object with the Localizer's ``localize`` (e.g. a baseline); default ``Localizer(site,
    flight.camera, config)``.
    """
    from tqdm import tqdm

    from aeromap_fg.flight import UnreadableImage
    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.frontend.priors import noisy_prior, prior_covariance

    check_options(prior_sigma_m=prior_sigma_m, heading_sigma_deg=heading_sigma_deg, every=every, limit=limit)
    reference = flight.prior_reference()  # gt.tum, else the GNSS track of gnss.csv
    frames = flight.frames[::every][:limit]
    if not frames:
        raise InputError(f"{flight.path}: no camera frames")
    if localizer is None:
        localizer = Localizer(site, flight.camera, config)
    refs, inside = interpolate_poses(reference.timestamps, reference.poses, np.array([f.t for f in frames]))
    if not inside.all():
        raise InputError(f"{flight.path}: frame at t={frames[int(np.argmin(inside))].t} is outside the reference trajectory")
    rng = np.random.default_rng(seed)
    out: list[PoseMeasurement] = []
    n_ok = 0
    bar = tqdm(frames, desc="localize", unit="frame", disable=not progress)
    for frame, T_ref in zip(bar, refs):
        prior = noisy_prior(T_ref, rng, prior_sigma_m, heading_sigma_deg)
        # the Localizer sizes its search region and trusts the heading from the priors' covariance
        kw = {"prior_cov": prior_covariance(prior, prior_sigma_m, heading_sigma_deg)} if isinstance(localizer, Localizer) else {}
        try:
            image = flight.read_image(frame)
        except UnreadableImage as exc:  # one bad frame is one bad row: the flight goes on
            m = unreadable_frame(frame.t, str(exc))
        else:
            m = localizer.localize(image, frame.t, frame.gimbal_rpy_deg, prior, **kw)
        out.append(m)
        n_ok += m.status == "ok"
        bar.set_postfix(ok=f"{n_ok}/{len(out)}")
    return out


def main(site_path: str | Path, flight_path: str | Path, out_csv: str | Path, *, frontend: str | Path = "default",
         overrides: dict | None = None, prior_sigma_m: float = 20.0, heading_sigma_deg: float = 5.0, seed: int = 0,
         every: int = 1, latency: str | float = "measured", limit: int | None = None, progress: bool = True) -> Path:
    """Localize a flight's frames against its site (offline priors) into a measurements CSV,
    with the resolved configuration beside it (``<csv stem>.yaml``).

    ``site_path`` None: the site that ``flight.yaml`` names.
    """
    from aeromap_fg.flight import load_flight
    from aeromap_fg.site import load_site

    # before the flight and site are loaded: a bad option is refused at once
    check_options(prior_sigma_m=prior_sigma_m, heading_sigma_deg=heading_sigma_deg, every=every, limit=limit)
    flight = load_flight(flight_path)
    site_path = site_path or flight.site_path
    if site_path is None:
        raise InputError(f"{flight_path}: flight.yaml names no site; pass the site")
    site = load_site(site_path)
    config = frontend_config(frontend, overrides)
    measurements = localize_flight(site, flight, config, prior_sigma_m=prior_sigma_m, heading_sigma_deg=heading_sigma_deg,
                                   seed=seed, every=every, limit=limit, progress=progress)
    path = write_measurements(out_csv, with_latency(measurements, latency), extra_columns=EXTRA_COLUMNS)
    save_resolved({"frontend": config, "flight": str(flight_path), "site": str(site_path), "prior_sigma_m": prior_sigma_m,
                   "heading_sigma_deg": heading_sigma_deg, "every": every, "seed": seed, "latency": latency},
                  Path(path).with_suffix(".yaml"))
    return Path(path)
