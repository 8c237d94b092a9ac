"""``aeromap-fg flight import csv``: a generic CSV of geotagged images into a flight directory.

The format (``docs/byof.md``), one image per row, a header row first (extra columns ignored):

=========  ==========================================================================
``time``   capture time: seconds (any origin) or ISO 8601 (``2026-06-01T10:00:00.250+02:00``)
``image``  image file, relative to the CSV's folder
``lat``    WGS84 latitude, degrees (north positive)
``lon``    WGS84 longitude, degrees (east positive)
``height`` metres, in the datum given by ``--height-datum``
``yaw``    camera: azimuth of the optical axis (of the image top when looking straight
           down), degrees **clockwise from true north**
``pitch``  camera: degrees above the horizon; **-90 = nadir**
``roll``   camera: degrees about the optical axis, > 0 lowers the image's right side
=========  ==========================================================================

Optional ``body_yaw``, ``body_pitch``, ``body_roll``: the airframe's attitude (nose
heading clockwise from north, pitch > 0 nose up, roll > 0 right wing down); without
them the body is a level frame along the camera's heading. These are the conventions of
DJI's XMP tags (``aeromap_fg.importers.conventions``).
"""

from __future__ import annotations

import csv as _csv
import datetime as dt
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.importers import conventions as cv
from aeromap_fg.importers.calibration import camera_from_exif, read_calibration
from aeromap_fg.importers.common import check_inside_site, resolve_heights, with_gimbal_offset, write_flight_directory

COLUMNS = ("time", "image", "lat", "lon", "height", "yaw", "pitch", "roll")
BODY_COLUMNS = ("body_yaw", "body_pitch", "body_roll")


def _time(raw: str, where: str) -> float | dt.datetime:
    try:
        return float(raw)
    except ValueError:
        pass
    try:
        t = dt.datetime.fromisoformat(raw.strip().replace("Z", "+00:00"))
    except ValueError:
        raise InputError(f"{where}: field time {raw!r} is neither seconds nor ISO 8601") from None
    return t if t.tzinfo else t.replace(tzinfo=dt.timezone.utc)


def import_csv(table: str | Path, site_path: str | Path, out: str | Path, *, height_datum: str,
               calibration: str | Path | None = None, geoid_separation_m: float | None = None,
               takeoff: tuple[float, float] | None = None, gimbal_offset_m=(0.0, 0.0, 0.0), name: str | None = None) -> Path:
    """Import the images listed in a generic CSV (format in the module docstring)."""
    from aeromap_fg.site import load_site

    table = Path(table)
    if not table.is_file():
        raise InputError(f"CSV file not found: {table}")
    site = load_site(site_path)
    with table.open(newline="") as fh:
        reader = _csv.DictReader(fh)
        cols = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in COLUMNS if c not in cols]
        if missing:
            raise InputError(f"{table}: field {missing[0]} missing (need columns {', '.join(COLUMNS)})")
        with_body = all(c in cols for c in BODY_COLUMNS)
        rows = []
        for lineno, row in enumerate(reader, start=2):
            row = {k.strip(): (v or "").strip() for k, v in row.items() if k}
            where = f"{table}:{lineno}"
            rec = {"time": _time(row["time"], where), "image": table.parent / row["image"]}
            for c in COLUMNS[2:] + (BODY_COLUMNS if with_body else ()):
                try:
                    rec[c] = float(row[c])
                except ValueError:
                    raise InputError(f"{where}: field {c} {row[c]!r} is not a number") from None
                if not np.isfinite(rec[c]):
                    raise InputError(f"{where}: field {c} is not finite")
            if not row["image"] or not rec["image"].is_file():
                raise InputError(f"{where}: field image: file not found: {rec['image']}")
            if not (-90 <= rec["lat"] <= 90 and -180 <= rec["lon"] <= 360):
                raise InputError(f"{where}: field lat/lon out of range ({rec['lat']}, {rec['lon']})")
            rows.append(rec)
    if not rows:
        raise InputError(f"{table}: no rows")
    kinds = {isinstance(r["time"], float) for r in rows}
    if len(kinds) > 1:
        raise InputError(f"{table}: field time mixes seconds and ISO 8601 dates")
    origin = None
    if not kinds.pop():
        origin = rows[0]["time"]
        t = np.array([(r["time"] - origin).total_seconds() for r in rows])
    else:
        t = np.array([r["time"] for r in rows])
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise InputError(f"{table}:{bad[0] + 3}: field time not after the previous row's")

    if calibration is not None:
        camera = read_calibration(calibration)
        cam_record = {"source": f"calibration file {Path(calibration).resolve()}"}
    else:
        from aeromap_fg.importers.metadata import read_photo_metadata

        camera, cam_record = camera_from_exif(read_photo_metadata(rows[0]["image"]), str(rows[0]["image"]))
    camera = with_gimbal_offset(camera, gimbal_offset_m)
    lat = np.array([r["lat"] for r in rows])
    lon = np.array([r["lon"] for r in rows])
    hv = np.array([r["height"] for r in rows])
    h, height_record = resolve_heights(height_datum, site, lat, lon, absolute=hv, relative=hv, where=str(table),
                                       absolute_field="height", relative_field="height",
                                       geoid_separation_m=geoid_separation_m, takeoff=takeoff)  # fmt: skip
    e, n, _ = site.frame.wgs84_to_enu(lat, lon, h)
    check_inside_site(site, e, n, str(table))
    R_wc = cv.R_world_camera_from_camera_attitude([r["yaw"] for r in rows], [r["pitch"] for r in rows], [r["roll"] for r in rows])
    if with_body:
        R_wb = cv.R_world_body_from_body_attitude([r["body_yaw"] for r in rows], [r["body_pitch"] for r in rows],
                                                  [r["body_roll"] for r in rows])  # fmt: skip
    else:
        R_wb = cv.level_body_rotation(cv.camera_heading(R_wc))
    gimbal = cv.gimbal_rpy_from_rotations(R_wb, R_wc, camera)
    meta = {
        "name": name or Path(out).name,
        "attitude_source": "csv yaw/pitch/roll" + (" + body_yaw/body_pitch/body_roll" if with_body else " (body: level, along the camera heading)"),
        "heights": height_record,
        "time": {"origin_utc": origin.isoformat() if origin else None,
                 "clock": "seconds since the first row" if origin else "the CSV's seconds, as given"},
        "camera": cam_record,
        "imported": {"command": "csv", "source": str(table.resolve()), "n_images": len(rows)},
    }  # fmt: skip
    return write_flight_directory(out, site=site, camera=camera, t=t, lat=lat, lon=lon, h=h, R_world_body=R_wb,
                                  gimbal_rpy_deg=gimbal, images=[r["image"] for r in rows], metadata=meta)
