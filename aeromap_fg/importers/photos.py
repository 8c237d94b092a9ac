"""``aeromap-fg flight import photos``: a folder of geotagged drone photos into a flight directory.

Per photo: EXIF GPS (latitude, longitude, GPSAltitude), capture time (DateTimeOriginal +
SubSecTimeOriginal + OffsetTimeOriginal) and focal length; DJI XMP (``drone-dji:``)
FlightYaw/Pitch/RollDegree (body), GimbalYaw/Pitch/RollDegree (camera, absolute),
AbsoluteAltitude and RelativeAltitude. Angle conventions: ``aeromap_fg.importers.conventions``;
height datums: ``aeromap_fg.importers.common``. Without any attitude tag a photo is
refused unless ``assume_nadir`` (camera straight down, heading from EXIF GPSImgDirection,
else from the course over ground), an assumption written into ``flight.yaml``.
"""

from __future__ import annotations

import datetime as dt
import logging
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.importers import conventions as cv
from aeromap_fg.importers.calibration import camera_from_exif, read_calibration
from aeromap_fg.importers.common import check_inside_site, resolve_heights, with_gimbal_offset, write_flight_directory
from aeromap_fg.importers.metadata import DJI_NS, PhotoMetadata, read_photo_metadata, xmp_number

log = logging.getLogger(__name__)

PHOTO_SUFFIXES = (".jpg", ".jpeg")


def _attitude(md: PhotoMetadata, assume_nadir: bool) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """(maker body ypr or None, maker camera ypr or None, source label) of one photo."""
    names = ("Yaw", "Pitch", "Roll")
    body = [xmp_number(md, DJI_NS, f"Flight{a}Degree") for a in names]
    cam = [xmp_number(md, DJI_NS, f"Gimbal{a}Degree") for a in names]
    if any(v is not None for v in cam) and not all(v is not None for v in cam):
        missing = [f"Gimbal{a}Degree" for a, v in zip(names, cam) if v is None]
        raise InputError(f"{md.path}: field XMP drone-dji:{missing[0]} missing (the other gimbal angles are present)")
    if any(v is not None for v in body) and not all(v is not None for v in body):
        missing = [f"Flight{a}Degree" for a, v in zip(names, body) if v is None]
        raise InputError(f"{md.path}: field XMP drone-dji:{missing[0]} missing (the other flight angles are present)")
    body_a = np.array(body) if body[0] is not None else None
    cam_a = np.array(cam) if cam[0] is not None else None
    if cam_a is not None:
        return body_a, cam_a, "dji xmp Gimbal*Degree" + (" + Flight*Degree" if body_a is not None else " (body: level, gimbal heading)")
    if not assume_nadir:
        raise InputError(f"{md.path}: field XMP drone-dji:GimbalPitchDegree missing (no camera attitude); "
                         "pass --assume-nadir for a nadir camera")  # fmt: skip
    return body_a, None, "assumed nadir"


def _image_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise InputError(f"photo folder not found: {folder}")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in PHOTO_SUFFIXES and p.is_file())
    if not files:
        raise InputError(f"{folder}: no JPEG photos (*.jpg, *.jpeg)")
    return files


def _utc(md: PhotoMetadata, tz_offset_h: float | None) -> dt.datetime:
    t = md.time_utc
    if t.tzinfo is None:
        # without OffsetTimeOriginal the time is the camera clock's, often local: UTC unless the user says (recorded)
        t = t.replace(tzinfo=dt.timezone(dt.timedelta(hours=tz_offset_h or 0.0)))
    return t.astimezone(dt.timezone.utc)


def import_photos(folder: str | Path, site_path: str | Path, out: str | Path, *, height_datum: str,
                  calibration: str | Path | None = None, geoid_separation_m: float | None = None,
                  takeoff: tuple[float, float] | None = None, assume_nadir: bool = False,
                  utc_offset_h: float | None = None, gimbal_offset_m=(0.0, 0.0, 0.0), name: str | None = None) -> Path:
    """Import every JPEG of ``folder`` as the map-update frames of a new flight directory ``out``."""
    from aeromap_fg.site import load_site

    folder = Path(folder)
    site = load_site(site_path)
    mds = []
    for f in _image_files(folder):
        md = read_photo_metadata(f)
        if md.lat is None or md.lon is None:
            raise InputError(f"{f}: no GPS position (field EXIF GPSLatitude/GPSLongitude missing)")
        if md.time_utc is None:
            raise InputError(f"{f}: no capture time (field EXIF DateTimeOriginal missing)")
        mds.append(md)
    mds.sort(key=lambda m: _utc(m, utc_offset_h))
    times = [_utc(m, utc_offset_h) for m in mds]
    t0 = times[0]
    t = np.array([(x - t0).total_seconds() for x in times])
    dup = np.nonzero(np.diff(t) <= 0)[0]
    if dup.size:
        a, b = mds[dup[0]], mds[dup[0] + 1]
        hint = "" if a.has_subseconds and b.has_subseconds else " (no SubSecTimeOriginal: one-second resolution)"
        raise InputError(f"{b.path}: field EXIF DateTimeOriginal equals that of {a.path.name}{hint}")
    sizes = {(m.width, m.height) for m in mds}
    if len(sizes) > 1:
        raise InputError(f"{folder}: photos of different sizes {sorted(sizes)}; import one camera at a time")

    # intrinsics
    if calibration is not None:
        camera = read_calibration(calibration)
        cam_record = {"source": f"calibration file {Path(calibration).resolve()}"}
        if (camera.width, camera.height) != (mds[0].width, mds[0].height):
            raise InputError(f"{calibration}: field image_width/image_height {camera.width}x{camera.height} differs "
                             f"from the photos' {mds[0].width}x{mds[0].height}")  # fmt: skip
    else:
        camera, cam_record = camera_from_exif(mds[0], str(mds[0].path))
    camera = with_gimbal_offset(camera, gimbal_offset_m)

    att = [_attitude(m, assume_nadir) for m in mds]  # refuse a photo without attitude before anything else
    lat = np.array([m.lat for m in mds])
    lon = np.array([m.lon for m in mds])
    # XMP AbsoluteAltitude where present (DJI's, to the centimetre), else EXIF GPSAltitude (same datum on DJI)
    xmp_abs = np.array([np.nan if (v := xmp_number(m, DJI_NS, "AbsoluteAltitude")) is None else v for m in mds])
    exif_abs = np.array([np.nan if m.gps_altitude is None else m.gps_altitude for m in mds])
    absolute = np.where(np.isfinite(xmp_abs), xmp_abs, exif_abs)
    used = [f for f, ok in (("XMP drone-dji:AbsoluteAltitude", np.isfinite(xmp_abs).any()),
                            ("EXIF GPSAltitude", (~np.isfinite(xmp_abs) & np.isfinite(exif_abs)).any())) if ok]
    abs_field = " / ".join(used) or "EXIF GPSAltitude"
    relative = np.array([np.nan if (v := xmp_number(m, DJI_NS, "RelativeAltitude")) is None else v for m in mds])
    bad_abs = next((m for m, v in zip(mds, absolute) if not np.isfinite(v)), None)
    bad_rel = next((m for m, v in zip(mds, relative) if not np.isfinite(v)), None)
    if height_datum == "relative-to-takeoff" and bad_rel is not None:
        raise InputError(f"{bad_rel.path}: field XMP drone-dji:RelativeAltitude missing (needed for --height-datum relative-to-takeoff)")
    if height_datum != "relative-to-takeoff" and bad_abs is not None:
        raise InputError(f"{bad_abs.path}: field {abs_field} missing (needed for --height-datum {height_datum})")
    h, height_record = resolve_heights(height_datum, site, lat, lon, absolute=absolute, relative=relative, where=str(folder),
                                       absolute_field=abs_field, relative_field="XMP drone-dji:RelativeAltitude",
                                       geoid_separation_m=geoid_separation_m, takeoff=takeoff)  # fmt: skip
    e, n, _ = site.frame.wgs84_to_enu(lat, lon, h)
    check_inside_site(site, e, n, str(folder))

    # attitude -> R_world_body, R_world_camera -> the project's gimbal angles
    sources = sorted({a[2] for a in att})
    course = cv.heading_from_track(e, n)
    R_wb = np.zeros((len(mds), 3, 3))
    R_wc = np.zeros((len(mds), 3, 3))
    for i, (m, (body, cam, _)) in enumerate(zip(mds, att)):
        if cam is None:  # assumed nadir: image top along GPSImgDirection, else the course
            heading = m.image_direction_deg if m.image_direction_deg is not None else course[i]
            cam = np.array([heading, -90.0, 0.0])
        R_wc[i] = cv.R_world_camera_from_camera_attitude(*cam)
        # without body angles the body is a level frame along the camera's heading (only the camera pose is known)
        R_wb[i] = (cv.R_world_body_from_body_attitude(*body) if body is not None
                   else cv.level_body_rotation(cv.camera_heading(R_wc[i])))
    gimbal = cv.gimbal_rpy_from_rotations(R_wb, R_wc, camera)
    meta = {
        "name": name or Path(out).name,
        "attitude_source": ", ".join(sources),
        "heights": height_record,
        "time": {"origin_utc": t0.isoformat(), "clock": "seconds since the first photo's capture (EXIF DateTimeOriginal"
                 + (" + SubSecTimeOriginal)" if all(m.has_subseconds for m in mds) else "; no sub-seconds: 1 s resolution)")},
        "camera": {**cam_record, "make": mds[0].make, "model": mds[0].model},
        "imported": {"command": "photos", "source": str(folder.resolve()), "n_photos": len(mds)},
    }  # fmt: skip
    if any(m.time_utc.tzinfo is None for m in mds):
        meta["time"]["zone"] = f"assumed UTC{utc_offset_h or 0:+g} h (no EXIF OffsetTimeOriginal; --utc-offset)"
    if any(s == "assumed nadir" for s in sources):
        meta["assumptions"] = ["camera nadir (no attitude tags); heading from EXIF GPSImgDirection where present, else the course over ground"]
        if any(m.image_direction_ref and m.image_direction_ref.upper().startswith("M") for m in mds):
            meta["assumptions"].append("GPSImgDirectionRef M: a magnetic heading, used as true (off by the declination)")
    log.info("importing %d photos from %s (%s; heights %s)", len(mds), folder, meta["attitude_source"], height_datum)
    return write_flight_directory(out, site=site, camera=camera, t=t, lat=lat, lon=lon, h=h, R_world_body=R_wb,
                                  gimbal_rpy_deg=gimbal, images=[m.path for m in mds], metadata=meta)
