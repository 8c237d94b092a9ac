"""The online loop (the paper's): the estimator's prediction centres the next map tile.

Odometry drives the estimator forward in time.  At each map-update frame the current
causal estimate and its 6x6 marginal covariance (tangent ``[rx, ry, rz, tx, ty, tz]``,
right perturbation, body frame: ``aeromap_fg.types``) are the prior the front end
localizes against, so that it can size its search region from the estimator's
uncertainty; the resulting measurement
reaches the estimator only after its processing latency (the measured wall time of the
front end, or a configured constant per ``localize`` call), by which time more odometry has been applied, so
the estimator has to treat it as a delayed measurement.

Lost mode (``WideSearchConfig``, off by default): when a frame fails and the estimator is
lost by its own rule (``Estimator.is_lost``: horizontal sigma above ``lost_sigma_m``, or
no fix accepted for ``lost_after_s``), and its uncertainty reaches past the region the front end
searched, the frame is searched again over a wide region (``WideRetrieval``: the
retrieval baseline's coarse fix, up to ``max_radius_m``) and localized with a prior
centred on each of the best few candidates in turn.  Only a DEM-PnP fix reaches the
estimator, whose re-acquisition rule still decides (several fixes that agree): the lost
mode refuses an estimator without one (``Estimator.reacquires``).
"""

from __future__ import annotations

import dataclasses
import heapq
import inspect
import itertools
import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

import numpy as np
from tqdm import tqdm

from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.types import Estimate, OdometryStep, PoseMeasurement

if TYPE_CHECKING:
    from aeromap_fg.flight import Flight
    from aeromap_fg.frontend.localizer import Localizer

log = logging.getLogger(__name__)

#: ``localize(frame, prior_T_world_body, prior_cov=P) -> PoseMeasurement`` (capture time from
#: the frame; ``P`` the estimator's 6x6 marginal covariance at the prior, or None).
LocalizeFn = Callable[..., PoseMeasurement]
#: ``wide(frame, prior) -> [(T_world_body, cov_xi), ...]``: candidate priors for a lost frame, best first
WideFn = Callable[[object, Estimate], list]

#: the measurements CSV's extra columns of the lost mode (docs/online_frontend.md): which search
#: gave the row (``prior`` or ``wide``), the rank of the candidate that was localized, how many
#: candidates were tried and the CPU milliseconds of the wide search (retrieval and candidates)
WIDE_COLUMNS = ["search", "search_rank", "wide_candidates", "wide_cpu_ms"]


@dataclass(frozen=True)
class WideSearchConfig:
    """Lost mode of the online loop: when and how wide to search (docs/online_frontend.md)."""

    enabled: bool = False
    #: radius = sigma_k x the prior's horizontal 1-sigma: the loop's causal covariance
    #: under-states a drifting estimate's error (ref-odom's ANEES, docs/reacquisition.md)
    sigma_k: float = 5.0
    max_radius_m: float = 1000.0
    #: candidates tried by DEM-PnP, best NCC first, until one is localized
    candidates: int = 3
    #: a candidate prior's horizontal 1-sigma, in units of the grid spacing it was found on
    candidate_sigma_grid: float = 2.0
    #: heights above the DEM compared: within height_sigma_k x the prior's vertical 1-sigma of
    #: its own and within a factor max_agl_ratio of it (the retrieval's scale is a ratio; the
    #: factor bounds the ladder however large a sigma the prior claims), one every height_step
    #: (a ratio); 0: the prior's only
    height_sigma_k: float = 3.0
    height_step: float = 1.15
    max_agl_ratio: float = 3.0
    #: headings compared: within yaw_sigma_k x the prior's heading 1-sigma (at most 180 deg),
    #: one every yaw_step_deg (about the width of the retrieval's NCC peak in heading); 0: the
    #: prior's only
    yaw_sigma_k: float = 2.0
    yaw_step_deg: float = 7.0
    #: at most this many (height, heading) hypotheses per lost frame, the most likely under the
    #: prior first: each costs one retrieval, and a prior claiming a wide vertical and heading
    #: uncertainty would otherwise make hundreds
    max_hypotheses: int = 120
    #: a candidate prior's height above the DEM, as a fraction of the height it was found at:
    #: DEM-PnP recovers from a prior below the true height better than from one above it
    #: (docs/online_frontend.md)
    candidate_agl_factor: float = 0.85

    def __post_init__(self) -> None:
        bad = [f"{name}={getattr(self, name)!r}" for name in ("sigma_k", "max_radius_m", "candidate_sigma_grid",
                                                               "yaw_step_deg", "candidate_agl_factor")
               if not getattr(self, name) > 0]
        bad += [f"{name}={getattr(self, name)!r}" for name in ("height_sigma_k", "yaw_sigma_k")
                if not getattr(self, name) >= 0]
        bad += [f"{name}={getattr(self, name)!r}" for name in ("height_step", "max_agl_ratio")
                if not getattr(self, name) > 1]
        bad += [f"{name}={getattr(self, name)!r}" for name in ("candidates", "max_hypotheses")
                if not (isinstance(getattr(self, name), int) and not isinstance(getattr(self, name), bool)
                        and getattr(self, name) >= 1)]
        if bad:
            raise ConfigError(f"wide search: {', '.join(bad)} (sigma_k, max_radius_m, candidate_sigma_grid, "
                              "yaw_step_deg, candidate_agl_factor > 0; height_sigma_k, yaw_sigma_k >= 0; "
                              "height_step, max_agl_ratio > 1; candidates, max_hypotheses >= 1)")

    def heights(self, agl_m: float, sigma_up_m: float, min_agl_m: float) -> list[float]:
        """The heights above the DEM compared for a prior ``agl_m`` above it (1-sigma ``sigma_up_m``):
        ``agl_m x height_step**i`` within ``height_sigma_k`` sigma, within a factor ``max_agl_ratio``
        and at least ``min_agl_m`` (and 1 m), the prior's own first."""
        reach = self.height_sigma_k * sigma_up_m if np.isfinite(sigma_up_m) else 0.0
        lo = max(agl_m - reach, agl_m / self.max_agl_ratio, min_agl_m, 1.0)
        hi = min(agl_m + reach, agl_m * self.max_agl_ratio)
        step = np.log(self.height_step)
        down = int(np.floor(np.log(agl_m / lo) / step + 1e-9)) if lo < agl_m else 0
        up = int(np.floor(np.log(hi / agl_m) / step + 1e-9)) if hi > agl_m else 0
        return sorted((agl_m * self.height_step ** i for i in range(-down, up + 1)), key=lambda h: abs(h - agl_m))

    def yaw_offsets(self, sigma_yaw_rad: float) -> list[float]:
        """The heading offsets (radians) compared for a prior heading of 1-sigma ``sigma_yaw_rad``: 0 first."""
        reach = min(np.degrees(self.yaw_sigma_k * sigma_yaw_rad), 180.0) if np.isfinite(sigma_yaw_rad) else 0.0
        n = int(np.floor(reach / self.yaw_step_deg + 1e-9))
        offsets = [0.0] + [s * i * self.yaw_step_deg for i in range(1, n + 1) for s in (1, -1)]
        return [float(np.radians(d)) for d in offsets if -180.0 < d <= 180.0]

    def hypotheses(self, agl_m: float, sigma_up_m: float, sigma_yaw_rad: float,
                   min_agl_m: float) -> list[tuple[float, float]]:
        """The (height above the DEM, heading offset in radians) pairs compared: every ``heights``
        with every ``yaw_offsets``, nearest the prior in its own sigmas first (the prior's own
        first), at most ``max_hypotheses``."""
        def sigmas(x: float, sigma: float) -> float:
            return x / sigma if x and np.isfinite(sigma) and sigma > 0 else 0.0

        pairs = [(h, y) for h in self.heights(agl_m, sigma_up_m, min_agl_m) for y in self.yaw_offsets(sigma_yaw_rad)]
        # a stable sort: among equally likely pairs the ladders' own order (the smaller offset first)
        pairs.sort(key=lambda p: sigmas(p[0] - agl_m, sigma_up_m) ** 2 + sigmas(p[1], sigma_yaw_rad) ** 2)
        return pairs[:self.max_hypotheses]

    @classmethod
    def from_dict(cls, values: dict) -> "WideSearchConfig":
        """From a config dict; an unknown key is a ``ConfigError``."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"wide search: unknown key(s) {unknown} (known: {sorted(known)})")
        return cls(**values)


@dataclass(frozen=True)
class OnlineConfig:
    """Latency model of the online loop, and its lost mode."""

    #: seconds from capture to arrival per ``localize`` call (a lost frame's wide search
    #: makes 1 + candidates tried); ``None`` = the measured wall time of the front end,
    #: the wide search included
    latency_s: float | None = None
    #: added to the measured latency (e.g. transport, scheduling)
    extra_latency_s: float = 0.0
    #: localize every N-th map-update frame
    every: int = 1
    wide: WideSearchConfig = field(default_factory=WideSearchConfig)


@dataclass
class OnlineResult:
    measurements: list[PoseMeasurement] = field(default_factory=list)
    priors: list[Estimate] = field(default_factory=list)
    latencies_s: list[float] = field(default_factory=list)


def run_online(estimator, initial: Estimate, steps: Sequence[OdometryStep], frames: Iterable, frame_time: Callable[[object], float],
               localize: LocalizeFn, config: OnlineConfig = OnlineConfig(), progress: bool = True,
               wide: WideFn | None = None) -> OnlineResult:
    """Drive ``estimator`` with ``steps`` and frames localized against its own predictions.

    ``frames`` are processed in capture order; a frame is localized once the estimator has
    been propagated to (the odometry time at or just after) its capture time.  ``wide``
    (with ``config.wide.enabled``): a failed frame of a lost estimator is localized again
    from each of its candidate priors until one is found (module docstring).
    """
    if config.every < 1:
        raise InputError("every must be >= 1")
    lost_mode = wide is not None and config.wide.enabled
    if lost_mode and not estimator.reacquires:
        raise ConfigError("the online loop's lost mode needs the estimator's re-acquisition (reacquire.enabled and "
                          "gate.chi2 > 0): without it a wrong wide candidate would be accepted")
    frames = sorted(list(frames)[:: config.every], key=frame_time)
    steps = sorted(steps, key=lambda s: s.t_to)
    estimator.initialize(initial)
    result = OnlineResult()
    pending: list[tuple[float, int, PoseMeasurement]] = []
    counter = itertools.count()
    frame_iter = iter(frames)
    next_frame = next(frame_iter, None)
    t_now = initial.t

    def deliver(until: float) -> None:
        while pending and pending[0][0] <= until + 1e-9:
            _, _, measurement = heapq.heappop(pending)
            estimator.add_pose(measurement)

    def search_wide(frame, prior: Estimate, failed: PoseMeasurement) -> tuple[PoseMeasurement, int]:
        """The lost frame localized from each candidate in turn; and the candidates tried."""
        cpu = time.process_time()
        tried, out = 0, failed
        for rank, (T, cov) in enumerate(wide(frame, prior)):
            tried += 1
            found = localize(frame, T, prior_cov=cov)
            if found.status == "ok":
                _mark(found, "wide", rank)
                out = found
                break
        _count(out, tried, 1000.0 * (time.process_time() - cpu))
        return out, tried

    def localize_due(t_state: float) -> None:
        nonlocal next_frame
        while next_frame is not None and frame_time(next_frame) <= t_state + 1e-6:
            prior = estimator.current()
            start = time.perf_counter()
            measurement = localize(next_frame, prior.T_world_body, prior_cov=prior.cov_xi)
            calls = 1
            if lost_mode:
                _mark(measurement, "prior", None)
                _count(measurement, 0, 0.0)
                if measurement.status != "ok" and estimator.is_lost(frame_time(next_frame), prior.T_world_body,
                                                                    prior.cov_xi):
                    measurement, tried = search_wide(next_frame, prior, measurement)
                    calls += tried
            wall = time.perf_counter() - start
            latency = (wall if config.latency_s is None else config.latency_s * calls) + config.extra_latency_s
            arrival = measurement.t_capture + latency
            measurement = PoseMeasurement(measurement.t_capture, measurement.T_world_body, measurement.cov_xi, arrival,
                                          measurement.status, measurement.extras)
            result.measurements.append(measurement)
            result.priors.append(prior)
            result.latencies_s.append(latency)
            if measurement.status == "ok":
                heapq.heappush(pending, (arrival, next(counter), measurement))
            bar.update(1)
            next_frame = next(frame_iter, None)

    with tqdm(total=len(frames), desc="online localization", unit="frame", disable=not progress) as bar:
        localize_due(t_now)
        for step in steps:
            deliver(step.t_from)
            estimator.add_odometry(step)
            t_now = step.t_to
            localize_due(t_now)
        deliver(np.inf)
    return result


def _other(measurement: PoseMeasurement) -> dict:
    extras = measurement.extras
    return extras.other if hasattr(extras, "other") else extras  # FrontendExtras, or another front end's dict


def _mark(measurement: PoseMeasurement, search: str, rank: int | None) -> None:
    """Record which search gave the row (``prior`` | ``wide``) and the candidate's rank."""
    _other(measurement).update(search=search, search_rank=rank)


def _count(measurement: PoseMeasurement, tried: int, cpu_ms: float) -> None:
    """Record the wide search's cost on the row: candidates tried and CPU milliseconds."""
    _other(measurement).update(wide_candidates=tried, wide_cpu_ms=cpu_ms)


def flight_image_reader(flight: "Flight") -> Callable[[object], np.ndarray]:
    """``read(frame)``: the frame's decoded image, the last one kept, so that a lost frame's
    searches (the prior's, the wide retrieval, each candidate) decode it once.  An
    unreadable image raises ``UnreadableImage`` on every call."""
    last: list = [None, None]

    def read(frame):
        if last[0] is not frame:
            last[:] = [None, None]
            image = flight.read_image(frame)
            last[:] = [frame, image]
        return last[1]

    return read


def flight_wide_fn(flight: "Flight", localizer: "Localizer", config: WideSearchConfig,
                   read: Callable[[object], np.ndarray] | None = None) -> WideFn:
    """The loop's ``wide`` for one flight: retrieval candidates (``WideRetrieval``) within
    ``sigma_k`` sigma of the prior (at most ``max_radius_m``), as priors for ``localizer``.

    The frame is compared at the prior's height and heading, and at the others within the
    prior's uncertainty that ``config`` names (``hypotheses``); a candidate's prior takes the
    heading it was found at and its height above the ground under it.  Only the ground the
    localizer already searched is skipped: where the prior's own hypothesis alone is compared
    and the wide radius does not reach past the localizer's search radius, nothing is searched,
    and the prior's own hypothesis's candidates inside that radius are dropped.  ``read``: the
    frame's image (``flight_image_reader``).
    """
    from aeromap_fg.backend.base import Estimator
    from aeromap_fg.baselines.retrieval import WideRetrieval, turned_about_up
    from aeromap_fg.flight import UnreadableImage

    retrieval = WideRetrieval(localizer.site, flight.camera)
    read = read or flight_image_reader(flight)

    def wide(frame, prior: Estimate) -> list:
        T, P = prior.T_world_body, prior.cov_xi
        narrow = localizer.search_radius_m(T, P)
        radius = min(config.sigma_k * Estimator.horizontal_sigma(T, P), config.max_radius_m)
        e0, n0, u0 = (float(x) for x in T[:3, 3])
        agl = u0 - localizer.ground_height(e0, n0)
        if agl <= 1.0:
            return []
        R = T[:3, :3]
        C = R @ P[3:, 3:] @ R.T  # world-frame position covariance
        W = R @ P[:3, :3] @ R.T  # world-frame rotation covariance: [2, 2] is the heading's
        hypotheses = config.hypotheses(agl, float(np.sqrt(max(C[2, 2], 0.0))), float(np.sqrt(max(W[2, 2], 0.0))),
                                       float(localizer.config.min_agl_m))
        own = hypotheses[0]
        if len(hypotheses) == 1 and radius <= narrow:
            return []
        try:
            image = read(frame)
        except UnreadableImage:
            return []
        T_wc = T @ localizer.camera.T_body_camera(frame.gimbal_rpy_deg)
        out = []
        for c in retrieval.candidates_over(image, T_wc, hypotheses, (e0, n0), radius, config.candidates):
            if (c.agl_m, c.yaw_offset_rad) == own and np.hypot(c.e - e0, c.n - n0) <= narrow:
                continue  # the localizer's own search around the prior covered it
            Tc = T.copy()
            Tc[:3, 3] = (c.e, c.n, localizer.ground_height(c.e, c.n) + config.candidate_agl_factor * c.agl_m)
            Tc = turned_about_up(Tc, c.yaw_offset_rad)
            Rc = Tc[:3, :3]
            # the prior's rotation and height uncertainty, the horizontal one from the grid
            s2 = (config.candidate_sigma_grid * c.grid_m) ** 2
            Cc = C.copy()
            Cc[:2, :] = 0.0
            Cc[:, :2] = 0.0
            Cc[0, 0] = Cc[1, 1] = s2
            Pc = np.array(P, dtype=float)
            Pc[3:, 3:] = Rc.T @ Cc @ Rc
            Pc[:3, 3:] = 0.0
            Pc[3:, :3] = 0.0
            out.append((Tc, Pc))
        return out

    return wide


def flight_localize_fn(flight, localizer, read: Callable[[object], np.ndarray] | None = None) -> LocalizeFn:
    """The loop's ``localize`` for one flight's frames: reads the frame's image (``read``:
    ``flight_image_reader``) and hands the localizer the prior covariance where its
    ``localize`` takes one; an unreadable image is one failed row, not the end of the flight."""
    from aeromap_fg.flight import UnreadableImage
    from aeromap_fg.stages.localize import unreadable_frame

    takes_cov = "prior_cov" in inspect.signature(localizer.localize).parameters
    read = read or flight_image_reader(flight)

    def localize(frame, prior_T, prior_cov=None):
        try:
            image = read(frame)
        except UnreadableImage as exc:
            return unreadable_frame(frame.t, str(exc))
        if takes_cov:
            return localizer.localize(image, frame.t, frame.gimbal_rpy_deg, prior_T, prior_cov=prior_cov)
        return localizer.localize(image, frame.t, frame.gimbal_rpy_deg, prior_T)

    return localize


def run_flight_online(site_path, flight_path, out_dir, *, estimator: str = "ekf", label: str | None = None,
                      backend: str = "paper", backend_overrides: dict | None = None, frontend: str = "default",
                      frontend_overrides: dict | None = None, odometry: str = "ref-odom", odometry_seed: int = 0,
                      odometry_rate: float | None = None, odometry_noise_model: str = "density",
                      config: OnlineConfig = OnlineConfig(), evaluate: bool = True,
                      progress: bool = True, force: bool = True):
    """The paper's loop on a flight directory, written as a run directory (+ metrics if gt exists).

    The run directory is written atomically; ``force=False`` refuses a non-empty ``out_dir``
    (checked before the flight is localized).
    """
    from pathlib import Path

    from aeromap_fg.backend import make_estimator
    from aeromap_fg.backend.config import load_backend_config
    from aeromap_fg.backend.driver import FuseResult
    from aeromap_fg.flight import load_flight
    from aeromap_fg.frontend.localizer import EXTRA_COLUMNS, Localizer
    from aeromap_fg.io.measurements import write_measurements
    from aeromap_fg.io.outdir import atomic_output_dir, check_output_dir
    from aeromap_fg.io.rundir import write_run_files
    from aeromap_fg.stages.fuse import initial_estimate, update_record
    from aeromap_fg.site import load_site
    from aeromap_fg.stages.localize import frontend_config
    from aeromap_fg.stages.odometry import steps as odometry_steps

    out = check_output_dir(out_dir, force=force, what="run directory")
    flight = load_flight(flight_path)
    site_path = site_path or flight.site_path
    if site_path is None:
        raise InputError(f"{flight_path}: flight.yaml names no site; pass --site")
    site = load_site(site_path)
    reference = flight.prior_reference()  # gt.tum, else the GNSS track of gnss.csv: initial pose and ref-odom
    steps = odometry_steps(odometry, reference, flight=flight_path,
                           **({"seed": odometry_seed, "rate": odometry_rate, "noise_model": odometry_noise_model}
                              if odometry == "ref-odom" else {}))
    backend_config = load_backend_config(backend, backend_overrides)
    est = make_estimator(estimator, backend_config)
    localizer = Localizer(site, flight.camera, frontend_config(frontend, frontend_overrides))
    read = flight_image_reader(flight)  # one decode per frame, shared by both searches
    localize = flight_localize_fn(flight, localizer, read)
    wide = flight_wide_fn(flight, localizer, config.wide, read) if config.wide.enabled else None

    start = time.perf_counter()
    online = run_online(est, initial_estimate(reference, steps), steps, flight.frames, lambda f: f.t, localize, config,
                        progress=progress, wide=wide)
    est.finish()
    stats = est.stats()
    stats["wall_s"] = time.perf_counter() - start
    stats["latency_s"] = {"mean": float(np.mean(online.latencies_s)) if online.latencies_s else None,
                          "max": float(np.max(online.latencies_s)) if online.latencies_s else None}
    stats["updates"] = update_record(est)
    result = FuseResult(est.trajectory("causal"), est.trajectory("smoothed"), stats)
    with atomic_output_dir(out, force=force, what="run directory") as tmp:
        measurements = write_measurements(tmp / "measurements.csv", online.measurements, extra_columns=EXTRA_COLUMNS + (WIDE_COLUMNS if wide else []))
        label = label or estimator
        gt_path = Path(flight_path) / "gt.tum" if flight.gt is not None else None
        write_run_files(tmp, anchor=out, label=label, result=result, estimator=est, gt=gt_path, flight=flight.name,
                        site=site_path, measurements=measurements,
                        config={"mode": "online", "estimator": estimator, "backend": backend_config, "frontend": frontend,
                                "frontend_overrides": frontend_overrides or {}, "odometry": odometry,
                                "odometry_seed": odometry_seed, "odometry_noise_model": odometry_noise_model,
                                "online": config},
                        inputs={"gt": gt_path, "flight_frames": Path(flight_path) / "frames" / "frames.csv",
                                "camera": Path(flight_path) / "camera.yaml", "site": site_path})
        if evaluate and flight.gt is not None:
            from aeromap_fg.evaluation.evaluator import evaluate as evaluate_trajectories

            metrics = evaluate_trajectories(flight.gt, {f"{label}/causal": result.causal, f"{label}/smoothed": result.smoothed})
            (tmp / "metrics.json").write_text(__import__("json").dumps(metrics, indent=2, default=float))
    return out
