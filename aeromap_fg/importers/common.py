"""What every importer shares: height datums, and writing the flight directory.

Heights: a maker's altitude is in one of three datums, which the user names
(``--height-datum``), because makers differ and no tag says which:

* ``ellipsoid``: height above the WGS84 ellipsoid (what the site frame uses), taken as is;
* ``orthometric``: height above the geoid ("above sea level"), ``h = H + N`` with the geoid
  separation N of the site (``site.yaml`` ``vertical``) or ``--geoid-separation``;
* ``relative-to-takeoff``: height above the take-off point, ``h = h_DEM(take-off) + rel``,
  the take-off point being ``--takeoff LAT LON`` or else the first fix's position.
"""

from __future__ import annotations

import datetime as dt
import os
import shutil
from pathlib import Path

import numpy as np
import yaml

from aeromap_fg.errors import InputError

HEIGHT_DATUMS = ("ellipsoid", "orthometric", "relative-to-takeoff")


def resolve_heights(datum: str, site, lat, lon, *, absolute=None, relative=None, where: str,
                    absolute_field: str = "absolute altitude", relative_field: str = "relative altitude",
                    geoid_separation_m: float | None = None, takeoff: tuple[float, float] | None = None) -> tuple[np.ndarray, dict]:
    """WGS84 ellipsoidal heights (m) of fixes from the maker's altitudes; and the record for flight.yaml."""
    lat = np.asarray(lat, float)
    lon = np.asarray(lon, float)
    rec: dict = {"input_datum": datum, "output": "ellipsoidal (WGS84), the site frame's U"}

    def need(values, field):
        if values is None:
            raise InputError(f"{where}: field {field} missing (needed for --height-datum {datum})")
        values = np.asarray(values, dtype=float)
        bad = np.nonzero(~np.isfinite(values))[0]
        if bad.size:
            raise InputError(f"{where}: field {field} missing or not finite at fix {int(bad[0])}")
        return values

    if datum == "ellipsoid":
        h = need(absolute, absolute_field)
        rec["source_field"] = absolute_field
    elif datum == "orthometric":
        H = need(absolute, absolute_field)
        rec["source_field"] = absolute_field
        if geoid_separation_m is not None:
            N = np.full(lat.shape, float(geoid_separation_m))
            rec["geoid_separation_m"] = float(geoid_separation_m)
            rec["geoid_source"] = "--geoid-separation"
        elif site.vertical.input == "orthometric":
            N = site.vertical.separation(lat, lon)
            rec["geoid_separation_m"] = round(float(np.mean(N)), 4)
            rec["geoid_source"] = f"site {site.name} (site.yaml vertical)"
        else:
            raise InputError(
                f"site {site.path or site.name}: ellipsoidal DEM, so it knows no geoid separation for --height-datum orthometric; "
                "pass --geoid-separation N (metres, e.g. from EGM96/EGM2008 at the site)"
            )
        h = H + N
    elif datum == "relative-to-takeoff":
        rel = need(relative, relative_field)
        rec["source_field"] = relative_field
        t_lat, t_lon = takeoff if takeoff is not None else (float(lat[0]), float(lon[0]))
        e, n, _ = site.frame.wgs84_to_enu(t_lat, t_lon, 0.0)
        ground = float(site.height(e, n))
        if not np.isfinite(ground):
            raise InputError(f"{where}: take-off point {t_lat:.7f}, {t_lon:.7f} is outside the site's DEM (give --takeoff LAT LON)")
        h = ground + rel
        rec["takeoff"] = {"lat": float(t_lat), "lon": float(t_lon), "dem_height_m": round(ground, 4),
                          "from": "--takeoff" if takeoff is not None else "first fix (assumed: take-off below the first fix)"}  # fmt: skip
    else:
        raise InputError(f"--height-datum must be one of {', '.join(HEIGHT_DATUMS)}, got {datum!r}")
    return h, rec


def with_gimbal_offset(camera: "Camera", offset_m) -> "Camera":  # noqa: F821
    """The camera with ``T_body_gimbal``'s translation set to the lever arm (body FLU, m) from GNSS antenna to gimbal."""
    from dataclasses import replace

    off = np.asarray(offset_m, float).ravel()
    if off.shape != (3,) or not np.isfinite(off).all():
        raise InputError(f"--gimbal-offset needs three finite numbers (x forward, y left, z up, m), got {offset_m!r}")
    T = np.array(camera.T_body_gimbal, float)
    T[:3, 3] = off
    return replace(camera, T_body_gimbal=T)


def check_inside_site(site, e, n, where: str) -> None:
    """InputError when a fix lies outside the site's map (wrong site, or a datum/sign error)."""
    x0, y0, x1, y1 = site.grid.bounds_enu
    out = np.nonzero((e < x0) | (e > x1) | (n < y0) | (n > y1))[0]
    if out.size:
        i = int(out[0])
        raise InputError(f"{where}: fix {i} at E={e[i]:.1f}, N={n[i]:.1f} m is outside site {site.name} "
                         f"(E {x0:.0f}..{x1:.0f}, N {y0:.0f}..{y1:.0f}); wrong --site?")  # fmt: skip


def write_flight_directory(out: str | Path, *, site, camera, t: np.ndarray, lat, lon, h, R_world_body: np.ndarray,
                           gimbal_rpy_deg: np.ndarray, images: list, metadata: dict, vo_images: list | None = None,
                           vo_t: np.ndarray | None = None, vo_gimbal_rpy_deg: np.ndarray | None = None,
                           gnss: tuple | None = None, move_vo: bool = False) -> Path:
    """Write an imported flight: frames (+ vo), camera.yaml, gnss.csv, gt.tum (GNSS reference), flight.yaml.

    ``images``: per frame a source path (copied) or an RGB array (written as JPEG, quality 95);
    ``move_vo``: the vo images are files of a staging folder, moved rather than copied.
    ``gnss`` (t, lat, lon, h): the GNSS track when it is denser than the frames (video);
    default: the frames' own fixes. The reference trajectory ``gt.tum`` holds
    ``T_world_body`` at the times of ``gnss`` (or of the frames).
    """
    import cv2

    from aeromap_fg import __version__
    from aeromap_fg.flight import write_frames_csv, write_gnss_csv
    from aeromap_fg.io.trajectory import write_tum

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise InputError(f"output flight directory {out} exists and is not empty")
    out.mkdir(parents=True, exist_ok=True)

    def put(folder: Path, items, times, rpys, prefix, move=False):
        folder.mkdir(parents=True, exist_ok=True)
        rows = []
        for k, (src, ti, rpy) in enumerate(zip(items, times, rpys)):
            if isinstance(src, (str, Path)):
                name = Path(src).name
                (shutil.move if move else shutil.copy2)(src, folder / name)
            else:
                name = f"{prefix}{k:06d}.jpg"
                cv2.imwrite(str(folder / name), cv2.cvtColor(np.asarray(src), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
            rows.append((float(ti), name, np.asarray(rpy, float), None))
        write_frames_csv(folder / "frames.csv", rows)

    put(out / "frames", images, t, gimbal_rpy_deg, "frame_")
    if vo_images is not None:
        put(out / "vo", vo_images, vo_t, vo_gimbal_rpy_deg, "vo_", move=move_vo)
    (out / "camera.yaml").write_text(yaml.safe_dump(camera.to_dict(), sort_keys=False))
    g_t, g_lat, g_lon, g_h, g_R = gnss if gnss is not None else (t, lat, lon, h, R_world_body)
    write_gnss_csv(out / "gnss.csv", g_t, g_lat, g_lon, g_h)
    e, n, u = site.frame.wgs84_to_enu(g_lat, g_lon, g_h)
    T = np.tile(np.eye(4), (len(g_t), 1, 1))
    T[:, :3, :3] = g_R
    T[:, :3, 3] = np.column_stack([e, n, u])
    write_tum(out / "gt.tum", np.asarray(g_t, float), T,
              header="reference T_world_body (site ENU, ellipsoidal U) from GNSS fixes and maker attitude: NOT ground truth")
    metadata = dict(metadata)
    imported = metadata.pop("imported", {})
    meta = {
        "name": metadata.pop("name", out.name),
        "site": os.path.relpath(Path(site.path).resolve(), out.resolve()) if site.path is not None else None,
        "reference": {
            "source": "gnss",
            "trajectory": "gt.tum",
            "gnss": "gnss.csv",
            "attitude": metadata.pop("attitude_source", None),
            "note": "GNSS positions with the maker's attitude, the only reference of this flight: errors against it "
                    "include the GNSS error (metres); it is not ground truth",
        },
        **metadata,
        "imported": {"by": f"aeromap_fg {__version__}", "at": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                     **imported},
    }  # fmt: skip
    (out / "flight.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return out
