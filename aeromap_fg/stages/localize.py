"""Stage ``localize``: the front end over a flight's map-update frames -> a measurements CSV.

Offline priors, as in the paper: each frame's tile is centred at the flight's reference
pose at the frame time plus a seeded horizontal error N(0, prior_sigma_m^2) per axis and a
heading error.  ``main`` is the one entry point (the CLI, the demo, the paper tables and the
benchmarks call it or :func:`localize_flight`); the CSV carries ``t_arrival`` = capture +
latency (measured front-end wall time or a constant).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from aeromap_fg.config import load_yaml, merge, resolve_preset, save_resolved
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.io.measurements import write_measurements
from aeromap_fg.types import PoseMeasurement


def frontend_config(preset: str | Path = "default", overrides: dict | None = None):
    """The front end's LocalizerConfig from a preset plus overrides."""
    from aeromap_fg.frontend.localizer import LocalizerConfig

    return LocalizerConfig.from_mapping(merge(load_yaml(resolve_preset(preset, "frontend")), overrides or {}))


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

    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.frontend.localizer import Localizer
    from aeromap_fg.frontend.priors import noisy_prior, prior_covariance

    if every < 1:
        raise InputError("every must be >= 1")
    if prior_sigma_m < 0 or heading_sigma_deg < 0:
        raise InputError("prior sigmas must be >= 0")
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
        m = localizer.localize(flight.read_image(frame), frame.t, frame.gimbal_rpy_deg, prior, **kw)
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
    from aeromap_fg.frontend.localizer import EXTRA_COLUMNS
    from aeromap_fg.site import load_site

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
