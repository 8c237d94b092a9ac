"""``aeromap-fg flight import video``: a drone video and its DJI SRT telemetry into a flight directory.

The SRT (one subtitle per frame on current DJI models, one per second on older ones) gives
per subtitle its start time in the video, and in ``[key: value]`` fields ``latitude``,
``longitude``, ``rel_alt``, ``abs_alt`` (older models: ``altitude``) and, on some models,
the camera's absolute attitude ``gb_yaw``, ``gb_pitch``, ``gb_roll`` (the maker's gimbal
convention, ``aeromap_fg.importers.conventions``). Telemetry is interpolated linearly to
each frame's time (angles along the shorter arc). The video's frames are read with
OpenCV: every frame becomes ``vo/`` (the video rate, for visual odometry), every
``fps / rate``-th frame ``frames/`` (map updates). The flight's clock is seconds since
the video's first frame.

The SRT carries no body attitude: the body is a level frame along the camera's heading,
so the camera pose is exact and the "body" is not the airframe (``flight.yaml`` says so).
"""

from __future__ import annotations

import datetime as dt
import logging
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.importers import conventions as cv
from aeromap_fg.importers.calibration import read_calibration
from aeromap_fg.importers.common import check_inside_site, resolve_heights, with_gimbal_offset, write_flight_directory

log = logging.getLogger(__name__)

_TIME = re.compile(r"(\d+):(\d+):(\d+)[,.](\d+)\s*-->\s*(\d+):(\d+):(\d+)[,.](\d+)")
_FIELD = re.compile(r"([A-Za-z_]+)\s*:\s*([-+]?\d+(?:\.\d+)?)")
_DATE = re.compile(r"(\d{4}-\d{2}-\d{2}[ T]\d{2}:\d{2}:\d{2}(?:[.,]\d+)?)")
_GPS_OLD = re.compile(r"GPS\s*\(\s*([-+]?\d+(?:\.\d+)?)\s*,\s*([-+]?\d+(?:\.\d+)?)\s*,\s*([-+]?\d+(?:\.\d+)?)\s*\)")

#: Tolerated mismatch between the SRT's extent and the video's duration.
STEP_TOLERANCE_S = 0.5


def _seconds(h, m, s, frac) -> float:
    return int(h) * 3600 + int(m) * 60 + int(s) + int(frac) / 10 ** len(frac)


def parse_srt(path: str | Path) -> dict[str, np.ndarray]:
    """DJI SRT telemetry: arrays ``start``, ``end`` (s in the video) and one per numeric field (NaN where absent)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"SRT file not found: {path}")
    text = path.read_text(encoding="utf-8-sig", errors="replace").replace("\r\n", "\n")
    blocks = [b for b in re.split(r"\n\s*\n", text.strip()) if b.strip()]
    recs: list[dict] = []
    for b in blocks:
        lines = b.strip().splitlines()
        m = next((_TIME.search(ln) for ln in lines[:3] if _TIME.search(ln)), None)
        if m is None:
            raise InputError(f"{path}: subtitle {lines[0].strip()!r}: field time ('HH:MM:SS,mmm --> HH:MM:SS,mmm') missing")
        g = m.groups()
        rec = {"start": _seconds(*g[:4]), "end": _seconds(*g[4:])}
        body = re.sub(r"<[^>]+>", " ", " ".join(lines[1:]))
        for k, v in _FIELD.findall(body):
            rec.setdefault(k.lower(), float(v))
        old = _GPS_OLD.search(body)
        if old:  # older DJI: GPS (lon, lat, alt)
            rec.setdefault("longitude", float(old.group(1)))
            rec.setdefault("latitude", float(old.group(2)))
            rec.setdefault("altitude", float(old.group(3)))
        d = _DATE.search(body)
        if d:
            rec["date"] = d.group(1).replace(",", ".")
        recs.append(rec)
    if not recs:
        raise InputError(f"{path}: no subtitles")
    keys = sorted({k for r in recs for k in r if k != "date"})
    out = {k: np.array([r.get(k, np.nan) for r in recs], float) for k in keys}
    out["date"] = np.array([r.get("date", "") for r in recs], dtype=object)
    for field in ("latitude", "longitude"):
        if field not in out or np.isnan(out[field]).any():
            i = 0 if field not in out else int(np.argmax(np.isnan(out[field])))
            raise InputError(f"{path}: subtitle {i + 1}: field {field} missing")
    bad = np.nonzero(np.diff(out["start"]) <= 0)[0]
    if bad.size:
        raise InputError(f"{path}: subtitle {bad[0] + 2}: field time not after the previous subtitle's")
    return out


def _interp_angle(t, tp, deg):
    return np.mod(np.interp(t, tp, np.degrees(np.unwrap(np.radians(deg)))) + 180.0, 360.0) - 180.0


def _probe_video(path: Path) -> tuple[float, int, int, int]:
    """(fps, frame count as the container states it, width, height)."""
    import cv2

    if not path.is_file():
        raise InputError(f"video file not found: {path}")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: OpenCV cannot open this video")
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    cap.release()
    if not (fps > 0 and np.isfinite(fps)):
        raise InputError(f"{path}: field frame rate missing from the video")
    if n <= 0:
        raise InputError(f"{path}: field frame count missing from the video")
    return fps, n, w, h


def _extract_frames(path: Path, folder: Path) -> list[Path]:
    """Decode every frame to ``folder/vo_NNNNNN.jpg`` (quality 95), one at a time (a long video never sits in memory)."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    files = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        f = folder / f"vo_{len(files):06d}.jpg"
        cv2.imwrite(str(f), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        files.append(f)
    cap.release()
    if not files:
        raise InputError(f"{path}: no frames could be decoded")
    return files


def _check_step(srt: Path, video: Path, tel: dict, n: int, fps: float) -> None:
    """InputError when the SRT does not belong to this video (its extent or its per-frame count differ)."""
    duration = n / fps
    srt_end = float(np.nanmax(tel["end"]))
    if abs(srt_end - duration) > max(STEP_TOLERANCE_S, 2.0 / fps):
        raise InputError(f"{srt}: field time: the SRT covers {srt_end:.2f} s but {video.name} lasts {duration:.2f} s "
                         f"({n} frames at {fps:g} fps): out of step (another flight's SRT?)")  # fmt: skip
    if len(tel["start"]) > 1 and np.median(np.diff(tel["start"])) < 1.5 / fps:  # one subtitle per frame
        if abs(len(tel["start"]) - n) > 1:
            raise InputError(f"{srt}: field FrameCnt: {len(tel['start'])} subtitles for {n} frames of {video.name}: out of step")


def import_video(video: str | Path, srt: str | Path, site_path: str | Path, out: str | Path, *, rate_hz: float,
                 height_datum: str, calibration: str | Path, geoid_separation_m: float | None = None,
                 takeoff: tuple[float, float] | None = None, assume_nadir: bool = False,
                 gimbal_offset_m=(0.0, 0.0, 0.0), name: str | None = None) -> Path:
    """Import a video + SRT: map-update frames at ``rate_hz``, every frame in ``vo/``."""
    from aeromap_fg.site import load_site

    video, srt = Path(video), Path(srt)
    site = load_site(site_path)
    tel = parse_srt(srt)
    fps, n, width, height = _probe_video(video)
    _check_step(srt, video, tel, n, fps)  # before decoding anything
    rate_hz = float(rate_hz)
    if not (rate_hz > 0):
        raise InputError(f"--rate must be positive, got {rate_hz}")
    camera = read_calibration(calibration)
    if (camera.width, camera.height) != (width, height):
        raise InputError(f"{calibration}: field image_width/image_height {camera.width}x{camera.height} differs from "
                         f"the video's {width}x{height}")  # fmt: skip
    camera = with_gimbal_offset(camera, gimbal_offset_m)
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise InputError(f"output flight directory {out} exists and is not empty")
    out.parent.mkdir(parents=True, exist_ok=True)
    args = (video, srt, site, out, tel, fps, rate_hz, height_datum, calibration, camera, geoid_separation_m, takeoff,
            assume_nadir, name)
    plan = _plan(n, *args)  # every telemetry refusal before the (long) decoding
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        files = _extract_frames(video, staging)
        if len(files) != n:  # the container's count was an estimate: check again with the decoded count
            n = len(files)
            _check_step(srt, video, tel, n, fps)
            plan = _plan(n, *args)
        t, lat, lon, h, R_wb, gimbal, pick, meta = plan
        log.info("importing %d video frames at %g fps (%d map-update frames) from %s", n, fps, len(pick), video)
        return write_flight_directory(out, site=site, camera=camera, t=t[pick], lat=lat[pick], lon=lon[pick], h=h[pick],
                                      R_world_body=R_wb[pick], gimbal_rpy_deg=gimbal[pick], images=[files[i] for i in pick],
                                      metadata=meta, vo_images=files, vo_t=t, vo_gimbal_rpy_deg=gimbal,
                                      gnss=(t, lat, lon, h, R_wb), move_vo=True)  # fmt: skip
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _plan(n, video, srt, site, out, tel, fps, rate_hz, height_datum, calibration, camera, geoid_separation_m, takeoff,
          assume_nadir, name):
    """Telemetry at the n frame times: (t, lat, lon, h, R_world_body, gimbal rpy, map-update indices, flight.yaml extras)."""
    t = np.arange(n) / fps
    tp = tel["start"]
    lat = np.interp(t, tp, tel["latitude"])
    lon = np.interp(t, tp, tel["longitude"])

    def field(*names):
        for k in names:
            if k in tel and np.isfinite(tel[k]).all():
                return np.interp(t, tp, tel[k]), k
        return None, names[0]

    absolute, abs_name = field("abs_alt", "altitude")
    relative, rel_name = field("rel_alt")
    h, height_record = resolve_heights(height_datum, site, lat, lon, absolute=absolute, relative=relative, where=str(srt),
                                       absolute_field=abs_name, relative_field=rel_name,
                                       geoid_separation_m=geoid_separation_m, takeoff=takeoff)  # fmt: skip
    e, nn, _ = site.frame.wgs84_to_enu(lat, lon, h)
    check_inside_site(site, e, nn, str(srt))
    have_gimbal = all(k in tel and np.isfinite(tel[k]).all() for k in ("gb_yaw", "gb_pitch", "gb_roll"))
    if have_gimbal:
        ypr = np.column_stack([_interp_angle(t, tp, tel["gb_yaw"]), np.interp(t, tp, tel["gb_pitch"]),
                               _interp_angle(t, tp, tel["gb_roll"])])  # fmt: skip
        attitude = "dji srt gb_yaw/gb_pitch/gb_roll (body: level, along the camera heading)"
    elif assume_nadir:
        ypr = np.column_stack([cv.heading_from_track(e, nn), np.full(n, -90.0), np.zeros(n)])
        attitude = "assumed nadir, heading = course over ground (body: level, along it)"
    else:
        raise InputError(f"{srt}: field gb_pitch missing (no camera attitude in this SRT); pass --assume-nadir for a nadir camera")
    R_wc = cv.R_world_camera_from_camera_attitude(ypr[:, 0], ypr[:, 1], ypr[:, 2])
    R_wb = cv.level_body_rotation(cv.camera_heading(R_wc))
    gimbal = cv.gimbal_rpy_from_rotations(R_wb, R_wc, camera)

    step = fps / rate_hz
    if step < 1 - 1e-9:
        raise InputError(f"--rate {rate_hz:g} Hz exceeds the video's {fps:g} fps")
    pick = np.unique(np.round(np.arange(0, n - 0.5, step)).astype(int))
    origin = None
    if tel["date"][0]:
        try:
            origin = dt.datetime.fromisoformat(str(tel["date"][0]).replace(" ", "T")) - dt.timedelta(seconds=float(tp[0]))
        except ValueError:
            origin = None
    meta = {
        "name": name or Path(out).name,
        "attitude_source": attitude,
        "heights": height_record,
        "time": {"origin_local": origin.isoformat() if origin else None,
                 "clock": "seconds since the video's first frame (frame k at k / fps)"},
        "camera": {"source": f"calibration file {Path(calibration).resolve()}"},
        "video": {"file": str(video.resolve()), "fps": fps, "n_frames": n, "srt": str(srt.resolve()),
                  "n_subtitles": int(len(tp)), "map_update_rate_hz": rate_hz},
        "vo_rate_hz": fps,
        "frame_rate_hz": rate_hz,
        "imported": {"command": "video", "source": str(video.resolve())},
    }  # fmt: skip
    if not have_gimbal:
        meta["assumptions"] = ["camera nadir (no gimbal angles in the SRT); heading = course over ground"]
    return t, lat, lon, h, R_wb, gimbal, pick, meta
