"""The simulator's frames as a drone's files: geotagged JPEG photos and a video with a DJI SRT track.

So that the importers (``aeromap_fg.importers``) are tested end to end without real data:
a simulated flight directory is written out as a maker would, DJI style —

* photos: EXIF GPS (latitude, longitude, GPSAltitude = AbsoluteAltitude), DateTimeOriginal
  with SubSecTimeOriginal and OffsetTimeOriginal, FocalLength, FocalLengthIn35mmFilm,
  FocalPlaneX/YResolution; XMP ``drone-dji:`` Flight/Gimbal Yaw/Pitch/RollDegree,
  AbsoluteAltitude, RelativeAltitude;
* video: the frames at their rate (OpenCV VideoWriter, MJPG or lossless FFV1 in AVI) and an SRT subtitle
  per frame with DJI's fields (FrameCnt, DiffTime, date, latitude, longitude, rel_alt,
  abs_alt, gb_yaw, gb_pitch, gb_roll);
* ``calibration.yaml``: the exact intrinsics (OpenCV FileStorage).

Heights: ``AbsoluteAltitude`` is written orthometric, ``h - geoid_separation_m`` (as many
DJI models do), and ``RelativeAltitude`` above the DEM under the first frame, so the
importer's datum handling is exercised. The body is the GNSS antenna (the simulator's
``gnss.csv`` convention); the lever arm to the camera is the camera's ``T_body_gimbal``.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError

def _dji_yaw(yaw_deg: float) -> float:
    """Yaw in (-180, 180], as DJI writes it (the importers take any range)."""
    return float(-((-float(yaw_deg) + 180.0) % 360.0 - 180.0))


#: The clock's origin: a frame at simulator time t was captured at SIM_EPOCH + t.
SIM_EPOCH = dt.datetime(2026, 6, 1, 10, 0, 0, tzinfo=dt.timezone(dt.timedelta(hours=2)))


def write_photo(path: str | Path, rgb: np.ndarray | str | Path, *, lat: float | None, lon: float | None, absolute_altitude: float,
                relative_altitude: float | None, time: dt.datetime, body_ypr_deg=None, camera_ypr_deg=None,
                camera=None, make: str = "DJI", model: str = "FC-SIM", quality: int = 95, extra_xmp: dict | None = None) -> Path:
    """One JPEG with DJI-style EXIF and XMP; angles in the maker's NED convention (``importers.conventions``).

    ``rgb``: an RGB array (encoded at ``quality``), or the path of a JPEG whose image data is kept byte for byte.
    """
    from PIL import Image

    from aeromap_fg.importers.metadata import build_dji_xmp, build_exif

    path = Path(path)
    kw = {}
    if camera is not None:
        w, h = camera.width, camera.height
        # a notional 1/2.3" sensor pitch (1.55 um): FocalLength in mm follows from fx
        px_per_mm = 1.0 / 0.00155
        kw = {"focal_length_mm": camera.fx / px_per_mm, "focal_plane_px_per_mm": px_per_mm, "width": w, "height": h,
              "focal_35mm": int(round(camera.fx * float(np.hypot(36.0, 24.0)) / float(np.hypot(w, h))))}  # fmt: skip
    exif = build_exif(make=make, model=model, lat=lat, lon=lon, altitude=absolute_altitude, time=time, **kw)
    tags: dict = {"AbsoluteAltitude": float(absolute_altitude)}
    if relative_altitude is not None:
        tags["RelativeAltitude"] = float(relative_altitude)
    if camera_ypr_deg is not None:
        y, p, r = (float(a) for a in camera_ypr_deg)
        tags.update(GimbalRollDegree=r, GimbalYawDegree=_dji_yaw(y), GimbalPitchDegree=p)
    if body_ypr_deg is not None:
        y, p, r = (float(a) for a in body_ypr_deg)
        tags.update(FlightRollDegree=r, FlightYawDegree=_dji_yaw(y), FlightPitchDegree=p)
    tags.update(extra_xmp or {})
    if isinstance(rgb, (str, Path)):  # a JPEG: its bytes kept, the metadata inserted (pixels unchanged)
        path.write_bytes(_with_app1(Path(rgb).read_bytes(), [exif.tobytes(), _XMP_APP1_ID + build_dji_xmp(tags)]))
    else:
        Image.fromarray(np.asarray(rgb, np.uint8)).save(path, "JPEG", quality=quality, exif=exif, xmp=build_dji_xmp(tags))
    return path


_XMP_APP1_ID = b"http://ns.adobe.com/xap/1.0/\x00"


def _with_app1(jpeg: bytes, payloads: list[bytes]) -> bytes:
    """The JPEG with APP1 segments (EXIF, XMP) inserted after its SOI and any JFIF APP0, image data untouched.

    Pillow can only write metadata while re-encoding, and the localizer's comparison between
    the simulator's flight and its import must see identical pixels; a JPEG's segment layout
    (ISO/IEC 10918-1: marker 0xFFE1, two-byte big-endian length including itself) is all it takes.
    """
    if jpeg[:2] != b"\xff\xd8":
        raise InputError("not a JPEG (no SOI marker)")
    pos = 2
    if jpeg[2:4] == b"\xff\xe0":  # keep JFIF APP0 first
        pos = 4 + int.from_bytes(jpeg[4:6], "big")
    segs = b""
    for p in payloads:
        if len(p) + 2 > 0xFFFF:
            raise InputError("metadata segment over 64 kB")
        segs += b"\xff\xe1" + (len(p) + 2).to_bytes(2, "big") + p
    return jpeg[:pos] + segs + jpeg[pos:]


def flight_truth(flight_dir: str | Path, stream: str = "frames") -> dict:
    """Per frame of a simulated flight's stream: t, T_world_body, T_world_camera, WGS84 fix, maker angles."""
    from aeromap_fg.flight import load_flight
    from aeromap_fg.importers.conventions import body_attitude_from_R_world_body, camera_attitude_from_R_world_camera
    from aeromap_fg.lie import interpolate_poses
    from aeromap_fg.site import load_site

    fl = load_flight(flight_dir)
    if fl.gt is None or fl.site_path is None:
        raise InputError(f"{flight_dir}: a simulated flight needs gt.tum and its site")
    frames = fl.frames if stream == "frames" else fl.vo_frames
    if not frames:
        raise InputError(f"{flight_dir}: no {stream} stream")
    site = load_site(fl.site_path)
    t = np.array([f.t for f in frames])
    T_wb, inside = interpolate_poses(fl.gt.timestamps, fl.gt.poses, t)
    if not inside.all():
        raise InputError(f"{flight_dir}: frames outside gt.tum")
    T_wc = np.stack([T @ fl.camera.T_body_camera(f.gimbal_rpy_deg) for T, f in zip(T_wb, frames)])
    lat, lon, h = site.frame.enu_to_wgs84(T_wb[:, 0, 3], T_wb[:, 1, 3], T_wb[:, 2, 3])
    return {"flight": fl, "site": site, "frames": frames, "t": t, "T_world_body": T_wb, "T_world_camera": T_wc,
            "lat": lat, "lon": lon, "h": h, "body_ypr": body_attitude_from_R_world_body(T_wb[:, :3, :3]),
            "camera_ypr": camera_attitude_from_R_world_camera(T_wc[:, :3, :3])}  # fmt: skip


def _relative(truth: dict) -> np.ndarray:
    site, T = truth["site"], truth["T_world_body"]
    ground = float(site.height(T[0, 0, 3], T[0, 1, 3]))
    return truth["h"] - ground


def write_photos(flight_dir: str | Path, out_dir: str | Path, *, geoid_separation_m: float = 0.0, body_angles: bool = True,
                 calibration: bool = True) -> Path:
    """A simulated flight's map-update frames as DJI-style photos in ``out_dir`` (+ ``calibration.yaml``)."""
    from aeromap_fg.importers.calibration import write_opencv_yaml

    truth = flight_truth(flight_dir, "frames")
    fl = truth["flight"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rel = _relative(truth)
    for i, f in enumerate(truth["frames"]):
        src = f.image_path if f.image_path.suffix.lower() in (".jpg", ".jpeg") else fl.read_image(f)
        write_photo(out / f"DJI_{i + 1:04d}.JPG", src, lat=float(truth["lat"][i]), lon=float(truth["lon"][i]),
                    absolute_altitude=float(truth["h"][i] - geoid_separation_m), relative_altitude=float(rel[i]),
                    time=SIM_EPOCH + dt.timedelta(seconds=float(truth["t"][i])),
                    body_ypr_deg=truth["body_ypr"][i] if body_angles else None, camera_ypr_deg=truth["camera_ypr"][i],
                    camera=fl.camera)  # fmt: skip
    if calibration:
        write_opencv_yaml(out / "calibration.yaml", fl.camera)
    return out


def _srt_time(s: float) -> str:
    ms = int(round(s * 1000))
    return f"{ms // 3600000:02d}:{ms // 60000 % 60:02d}:{ms // 1000 % 60:02d},{ms % 1000:03d}"


def write_video(flight_dir: str | Path, video_path: str | Path, srt_path: str | Path | None = None, *,
                stream: str = "vo", geoid_separation_m: float = 0.0, gimbal_angles: bool = True,
                codec: str = "MJPG") -> tuple[Path, Path]:
    """A simulated flight's stream as a video at the stream's rate with a DJI-style SRT beside it.

    ``codec``: a FourCC OpenCV writes into AVI; MJPG (lossy, like a drone's video) by default,
    FFV1 for a lossless video (tests that compare with the simulator's own frames).
    """
    import cv2

    truth = flight_truth(flight_dir, stream)
    fl = truth["flight"]
    t = truth["t"]
    if len(t) < 2:
        raise InputError(f"{flight_dir}: the {stream} stream needs at least two frames for a video")
    dts = np.diff(t)
    if np.ptp(dts) > 1e-6:
        raise InputError(f"{flight_dir}: the {stream} stream is not at a constant rate")
    fps = 1.0 / float(dts[0])
    video_path = Path(video_path)
    srt_path = Path(srt_path) if srt_path is not None else video_path.with_suffix(".SRT")
    writer = cv2.VideoWriter(str(video_path), cv2.VideoWriter_fourcc(*codec), fps, (fl.camera.width, fl.camera.height))
    if not writer.isOpened():
        raise InputError(f"{video_path}: OpenCV cannot write a {codec} video here")
    rel = _relative(truth)
    blocks = []
    for k, f in enumerate(truth["frames"]):
        writer.write(cv2.cvtColor(fl.read_image(f), cv2.COLOR_RGB2BGR))
        start, end = k / fps, (k + 1) / fps
        when = SIM_EPOCH + dt.timedelta(seconds=float(t[k]))
        fields = (f"[iso: 100] [shutter: 1/1000.0] [fnum: 2.8] [ev: 0] [ct: 5500] [color_md : default] [focal_len: 24.00] "
                  f"[latitude: {truth['lat'][k]:.8f}] [longitude: {truth['lon'][k]:.8f}] "
                  f"[rel_alt: {rel[k]:.3f} abs_alt: {truth['h'][k] - geoid_separation_m:.3f}]")  # fmt: skip
        if gimbal_angles:
            y, p, r = truth["camera_ypr"][k]
            fields += f" [gb_yaw: {_dji_yaw(y):.2f} gb_pitch: {p:.2f} gb_roll: {r:.2f}]"
        blocks.append(f"{k + 1}\n{_srt_time(start)} --> {_srt_time(end)}\n<font size=\"28\">FrameCnt: {k + 1}, "
                      f"DiffTime: {1000 / fps:.0f}ms\n{when.strftime('%Y-%m-%d %H:%M:%S.%f')[:-3]}\n{fields} </font>\n")  # fmt: skip
    writer.release()
    srt_path.write_text("\n".join(blocks))
    return video_path, srt_path
