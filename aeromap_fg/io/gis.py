"""Run directories out to GIS tools: GeoJSON, KML, GPX and CSV in WGS84, and a GeoTIFF quick-look.

What is written (``aeromap-fg export RUN --format ...``):

* the causal and smoothed trajectories (lines, and a point per pose with its time and,
  where the run names a reference, its error against it: 3D and horizontal, m);
* horizontal covariance ellipses (95 %, chi-square 2 dof = 5.991) where the run has
  marginals (``*_cov.csv``): the position block of the right-perturbation covariance
  rotated into the world, ``R Sigma_t R^T``, its E/N part;
* the measurements as points with their ``status`` (failed rows have no pose: they are
  placed at the causal estimate at their capture time, ``position: causal``);
* the site's extent as a polygon;
* ``quicklook.tif``: the trajectories drawn over the site's orthophoto, in the site CRS.

Heights. GeoJSON (RFC 7946) coordinates carry the WGS84 **ellipsoidal** height. KML's
``absolute`` altitude and GPX's ``ele`` mean height above sea level, so they get the
**orthometric** height ``H = h - N`` with the geoid separation N of the site (or
``geoid_separation_m``); without one KML is clamped to the ground and GPX has no ``ele``
(each file says which). Coordinates are written with 10 decimals (1e-10 deg, 10 um).
"""

from __future__ import annotations

import csv
import datetime as dt
import json
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.io.rundir import RUN_FILE, read_run_info

FORMATS = ("geojson", "kml", "gpx", "csv", "geotiff")
CHI2_2DOF_95 = 5.991
_DEG = "{:.10f}"


@dataclass
class _Output:
    name: str
    t: np.ndarray
    enu: np.ndarray  # (N, 3)
    R: np.ndarray  # (N, 3, 3)
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    err3d: np.ndarray | None
    errh: np.ndarray | None
    ellipses: list  # (t, semi_major, semi_minor, azimuth_deg, lon (K,), lat (K,))


def _read_cov(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's marginal covariances (``aeromap_fg.io.covariance``, the one reader), None without the file."""
    from aeromap_fg.io.covariance import read_covariances

    if not path.is_file():
        return None
    t, cov = read_covariances(path)
    return (t, cov) if len(t) else None


def _ellipse(cov_en: np.ndarray, k: int = 36) -> tuple[float, float, float, np.ndarray]:
    """95 % ellipse of a 2x2 E/N covariance: semi-axes (m), azimuth of the major axis (deg from north), outline (k, 2)."""
    w, V = np.linalg.eigh(0.5 * (cov_en + cov_en.T))
    w = np.clip(w, 0.0, None)
    a, b = np.sqrt(CHI2_2DOF_95 * w[1]), np.sqrt(CHI2_2DOF_95 * w[0])
    major = V[:, 1]
    ang = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    pts = (a * np.cos(ang))[:, None] * major + (b * np.sin(ang))[:, None] * V[:, 0]
    return float(a), float(b), float(np.degrees(np.arctan2(major[0], major[1])) % 180.0), pts


class RunExport:
    """A run directory's contents in WGS84, ready to be written in each format."""

    def __init__(self, run_dir: str | Path, *, geoid_separation_m: float | None = None, time_origin: dt.datetime | None = None,
                 site: str | Path | None = None):
        from aeromap_fg.io.trajectory import read_tum
        from aeromap_fg.lie import interpolate_poses
        from aeromap_fg.site import load_site

        run = Path(run_dir)
        info_path = run / RUN_FILE
        info = read_run_info(run)
        self.run, self.info = run, info
        if site is None and not info.get("site"):
            raise InputError(f"{info_path}: field site is empty: the run names no site, so its poses cannot be placed on the "
                             "Earth (pass --site)")  # fmt: skip
        self.site = load_site(Path(site) if site is not None else (run / info["site"]).resolve())
        frame = self.site.frame
        gt = None
        if info.get("gt") and (run / info["gt"]).is_file():
            gt = read_tum(run / info["gt"])
        self.reference_path = (run / info["gt"]).resolve() if gt is not None else None
        self.reference_source = self._reference_source()
        self.outputs: list[_Output] = []
        for name in ("causal", "smoothed"):
            f = run / (info.get("outputs") or {}).get(name, f"{name}.tum")
            if not f.is_file():
                continue
            tr = read_tum(f)
            enu = tr.poses[:, :3, 3]
            lat, lon, h = frame.enu_to_wgs84(enu[:, 0], enu[:, 1], enu[:, 2])
            err3d = errh = None
            if gt is not None:
                ref, inside = interpolate_poses(gt.timestamps, gt.poses, tr.timestamps)
                d = enu - ref[:, :3, 3]
                err3d = np.where(inside, np.linalg.norm(d, axis=1), np.nan)
                errh = np.where(inside, np.linalg.norm(d[:, :2], axis=1), np.nan)
            ellipses = []
            cov = _read_cov(run / f"{name}_cov.csv")
            if cov is not None:
                for tc, C in zip(*cov):
                    i = int(np.argmin(np.abs(tr.timestamps - tc)))
                    if abs(tr.timestamps[i] - tc) > 1e-3:
                        continue
                    R = tr.poses[i, :3, :3]
                    cw = R @ C[3:, 3:] @ R.T  # right perturbation: the position error is R . delta_t
                    a, b, az, pts = _ellipse(cw[:2, :2])
                    elat, elon, _ = frame.enu_to_wgs84(enu[i, 0] + pts[:, 0], enu[i, 1] + pts[:, 1], np.full(len(pts), enu[i, 2]))
                    ellipses.append((float(tc), a, b, az, elon, elat))
            self.outputs.append(_Output(name, tr.timestamps, enu, tr.poses[:, :3, :3], lat, lon, h, err3d, errh, ellipses))
        if not self.outputs:
            raise InputError(f"{run}: no causal.tum or smoothed.tum")
        self.measurements = self._measurements()
        x0, y0, x1, y1 = self.site.grid.bounds_enu
        s = np.linspace(0.0, 1.0, 9)
        ring_e = np.concatenate([x0 + (x1 - x0) * s, np.full(8, x1), x1 - (x1 - x0) * s[1:], np.full(8, x0)])
        ring_n = np.concatenate([np.full(9, y0), y0 + (y1 - y0) * s[1:], np.full(8, y1), y1 - (y1 - y0) * s[1:]])
        elat, elon, _ = frame.enu_to_wgs84(ring_e, ring_n, np.zeros_like(ring_e))
        self.extent = (np.append(elon, elon[0]), np.append(elat, elat[0]))
        self.N = self._geoid(geoid_separation_m)
        self.time_origin = time_origin or self._time_origin()

    # ---------------------------------------------------------------- inputs
    def _flight_yaml(self) -> dict:
        import yaml

        frames = ((self.info.get("inputs") or {}).get("flight_frames") or {}).get("path")
        cands = []
        if frames:
            cands.append((self.run / frames).resolve().parent.parent / "flight.yaml")
        if self.reference_path is not None:
            cands.append(self.reference_path.parent / "flight.yaml")
        for c in cands:
            if c.is_file():
                try:
                    return yaml.safe_load(c.read_text()) or {}
                except yaml.YAMLError:
                    return {}
        return {}

    def _reference_source(self) -> str | None:
        if self.reference_path is None:
            return None
        import yaml

        fy = self.reference_path.parent / "flight.yaml"
        meta = yaml.safe_load(fy.read_text()) or {} if fy.is_file() else {}
        ref = meta.get("reference") if isinstance(meta, dict) else None
        return str(ref.get("source", "ground-truth")) if isinstance(ref, dict) else "ground-truth"

    def _time_origin(self) -> dt.datetime | None:
        t = (self._flight_yaml().get("time") or {}).get("origin_utc")
        try:
            return dt.datetime.fromisoformat(str(t)) if t else None
        except ValueError:
            return None

    def _geoid(self, override: float | None) -> float | None:
        if override is not None:
            return float(override)
        v = self.site.vertical
        if v.input == "orthometric":
            f = self.site.frame
            return float(v.separation(f.origin_lat, f.origin_lon))
        return None

    def _measurements(self) -> list[dict]:
        from aeromap_fg.io.measurements import read_measurements

        m = self.info.get("measurements")
        if not m or not (self.run / m).is_file():
            return []
        causal = next((o for o in self.outputs if o.name == "causal"), self.outputs[0])
        rows = []
        for meas in read_measurements(self.run / m, include_failed=True):
            if meas.status == "ok":
                p, where = meas.T_world_body[:3, 3], "measured"
            else:
                if not (causal.t[0] <= meas.t_capture <= causal.t[-1]):
                    continue
                p = np.array([np.interp(meas.t_capture, causal.t, causal.enu[:, k]) for k in range(3)])
                where = "causal estimate at t_capture (no pose: failed)"
            lat, lon, h = self.site.frame.enu_to_wgs84(p[0], p[1], p[2])
            rows.append({"t_capture": float(meas.t_capture), "status": meas.status, "position": where,
                         "lat": float(lat), "lon": float(lon), "h": float(h)})  # fmt: skip
        return rows

    def iso(self, t: float) -> str | None:
        """UTC ISO 8601 time of run time ``t``, None without a known origin."""
        if self.time_origin is None:
            return None
        return (self.time_origin + dt.timedelta(seconds=float(t))).astimezone(dt.timezone.utc).isoformat().replace("+00:00", "Z")

    @property
    def label(self) -> str:
        """The run's estimator label (file names)."""
        return str(self.info.get("estimator") or self.run.name)

    def _heights_note(self) -> str:
        ref = f"; errors against the {self.reference_source} reference" if self.reference_source else ""
        return f"site {self.site.name}, run {self.label}{ref}"

    # ---------------------------------------------------------------- writers
    def write_geojson(self, path: Path) -> Path:
        """RFC 7946 GeoJSON, WGS84 ellipsoidal heights (features described in the module docstring)."""
        feats = []

        def f(geom, **props):
            feats.append({"type": "Feature", "properties": props, "geometry": geom})

        for o in self.outputs:
            f({"type": "LineString", "coordinates": [[float(x), float(y), float(z)] for x, y, z in zip(o.lon, o.lat, o.h)]},
              kind="trajectory", output=o.name, estimator=self.label)
            for i in range(len(o.t)):
                f({"type": "Point", "coordinates": [float(o.lon[i]), float(o.lat[i]), float(o.h[i])]}, kind="pose", output=o.name,
                  t=float(o.t[i]), time=self.iso(o.t[i]), h_ellipsoidal_m=float(o.h[i]),
                  error_3d_m=None if o.err3d is None or not np.isfinite(o.err3d[i]) else float(o.err3d[i]),
                  error_horizontal_m=None if o.errh is None or not np.isfinite(o.errh[i]) else float(o.errh[i]))  # fmt: skip
            for tc, a, b, az, elon, elat in o.ellipses:
                ring = [[float(x), float(y)] for x, y in zip(elon, elat)]
                f({"type": "Polygon", "coordinates": [ring + [ring[0]]]}, kind="covariance_ellipse", output=o.name, t=tc,
                  confidence=0.95, semi_major_m=a, semi_minor_m=b, azimuth_deg=az)  # fmt: skip
        for m in self.measurements:
            f({"type": "Point", "coordinates": [m["lon"], m["lat"], m["h"]]}, kind="measurement", t=m["t_capture"],
              status=m["status"], position=m["position"], time=self.iso(m["t_capture"]))  # fmt: skip
        f({"type": "Polygon", "coordinates": [[[float(x), float(y)] for x, y in zip(*self.extent)]]}, kind="site_extent",
          site=self.site.name)  # fmt: skip
        doc = {"type": "FeatureCollection", "name": f"aeromap-fg {self.label}",
               "height_datum": "WGS84 ellipsoidal height (RFC 7946)", "reference": self.reference_source,
               "features": feats}  # fmt: skip
        path.write_text(json.dumps(doc))
        return path

    def _alt(self, h: np.ndarray) -> np.ndarray | None:
        return None if self.N is None else np.asarray(h) - self.N

    def write_kml(self, path: Path) -> Path:
        """KML 2.2: a folder per output and for the measurements; orthometric altitudes or clamped to the ground."""
        mode = "absolute" if self.N is not None else "clampToGround"
        note = (f"altitudes orthometric (above the geoid), H = h - N with N = {self.N:.3f} m" if self.N is not None
                else "no geoid separation known: clamped to the ground (pass --geoid-separation for heights)")

        def coords(lon, lat, h):
            alt = self._alt(h) if h is not None else None
            if alt is None:
                return " ".join(f"{_DEG.format(x)},{_DEG.format(y)}" for x, y in zip(lon, lat))
            return " ".join(f"{_DEG.format(x)},{_DEG.format(y)},{z:.3f}" for x, y, z in zip(lon, lat, alt))

        parts = [f'<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
                 f"<name>{escape('aeromap-fg ' + self.label)}</name><description>{escape(note + '; ' + self._heights_note())}</description>"]  # fmt: skip
        for o in self.outputs:
            parts.append(f"<Folder><name>{o.name}</name>")
            parts.append(f"<Placemark><name>{o.name} trajectory</name><LineString><altitudeMode>{mode}</altitudeMode>"
                         f"<coordinates>{coords(o.lon, o.lat, o.h)}</coordinates></LineString></Placemark>")  # fmt: skip
            for tc, a, b, az, elon, elat in o.ellipses:
                ring = coords(np.append(elon, elon[0]), np.append(elat, elat[0]), None)
                parts.append(f"<Placemark><name>{o.name} 95% ellipse t={tc:.2f}</name><description>semi-major {a:.2f} m, "
                             f"semi-minor {b:.2f} m, azimuth {az:.1f} deg</description><Polygon><outerBoundaryIs><LinearRing>"
                             f"<coordinates>{ring}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>")  # fmt: skip
            parts.append("</Folder>")
        parts.append("<Folder><name>measurements</name>")
        for m in self.measurements:
            parts.append(f"<Placemark><name>{escape(m['status'])}</name><description>t={m['t_capture']:.3f} s, "
                         f"{escape(m['position'])}</description><Point><altitudeMode>{mode}</altitudeMode><coordinates>"
                         f"{coords([m['lon']], [m['lat']], np.array([m['h']]))}</coordinates></Point></Placemark>")  # fmt: skip
        parts.append("</Folder>")
        parts.append(f"<Placemark><name>site {escape(self.site.name)}</name><Polygon><outerBoundaryIs><LinearRing><coordinates>"
                     f"{coords(*self.extent, None)}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>")  # fmt: skip
        parts.append("</Document></kml>\n")
        path.write_text("".join(parts))
        return path

    def write_gpx(self, path: Path) -> Path:
        """GPX 1.1: a track per output, a waypoint per measurement; ele orthometric where N is known."""
        note = (f"ele: orthometric height (above the geoid), H = h - N, N = {self.N:.3f} m" if self.N is not None
                else "no ele: no geoid separation known (pass --geoid-separation)")
        if self.time_origin is None:
            note += "; no time: the run's clock has no known UTC origin"

        def pt(tag, lat, lon, h, t, name=None, desc=None):
            alt = self._alt(np.array([h]))
            s = f'<{tag} lat="{_DEG.format(lat)}" lon="{_DEG.format(lon)}">'
            if alt is not None:
                s += f"<ele>{alt[0]:.3f}</ele>"
            iso = self.iso(t)
            if iso:
                s += f"<time>{iso}</time>"
            if name:
                s += f"<name>{escape(name)}</name>"
            if desc:
                s += f"<desc>{escape(desc)}</desc>"
            return s + f"</{tag}>"

        parts = ['<?xml version="1.0" encoding="UTF-8"?>\n<gpx version="1.1" creator="aeromap_fg" '
                 'xmlns="http://www.topografix.com/GPX/1/1">'
                 f"<metadata><name>{escape('aeromap-fg ' + self.label)}</name><desc>{escape(note + '; ' + self._heights_note())}</desc></metadata>"]  # fmt: skip
        for m in self.measurements:
            parts.append(pt("wpt", m["lat"], m["lon"], m["h"], m["t_capture"], name=m["status"], desc=m["position"]))
        for o in self.outputs:
            parts.append(f"<trk><name>{o.name}</name><trkseg>")
            parts.extend(pt("trkpt", o.lat[i], o.lon[i], o.h[i], o.t[i]) for i in range(len(o.t)))
            parts.append("</trkseg></trk>")
        parts.append("</gpx>\n")
        path.write_text("".join(parts))
        return path

    def write_csv(self, path: Path) -> Path:
        """One row per pose of each output, with its error and (at covariance times) its 95 % ellipse."""
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["output", "t", "time_utc", "lat", "lon", "h_ellipsoidal_m", "E", "N", "U", "error_3d_m",
                        "error_horizontal_m", "ellipse95_semi_major_m", "ellipse95_semi_minor_m", "ellipse95_azimuth_deg"])  # fmt: skip
            for o in self.outputs:
                ell = {round(e[0], 3): e for e in o.ellipses}
                for i in range(len(o.t)):
                    e = ell.get(round(float(o.t[i]), 3))
                    w.writerow([o.name, f"{o.t[i]:.6f}", self.iso(o.t[i]) or "", _DEG.format(o.lat[i]), _DEG.format(o.lon[i]),
                                f"{o.h[i]:.4f}", f"{o.enu[i, 0]:.4f}", f"{o.enu[i, 1]:.4f}", f"{o.enu[i, 2]:.4f}",
                                "" if o.err3d is None or not np.isfinite(o.err3d[i]) else f"{o.err3d[i]:.4f}",
                                "" if o.errh is None or not np.isfinite(o.errh[i]) else f"{o.errh[i]:.4f}",
                                f"{e[1]:.4f}" if e else "", f"{e[2]:.4f}" if e else "", f"{e[3]:.2f}" if e else ""])  # fmt: skip
        return path

    def write_geotiff(self, path: Path) -> Path:
        """The trajectories over the orthophoto (reference white, causal yellow, smoothed cyan; measurements green/red)."""
        import cv2
        import rasterio

        sat = np.asarray(self.site.satellite)
        img = np.repeat(sat[..., None], 3, axis=2) if sat.ndim == 2 else sat[..., :3]
        img = np.ascontiguousarray(img.astype(np.uint8))
        g = self.site.grid
        width = max(1, int(round(max(img.shape[:2]) / 500)))

        def px(e, n):
            u, v = g.enu_to_pixel(e, n)
            return np.round(np.column_stack([u, v])).astype(np.int32)

        if self.reference_path is not None:
            from aeromap_fg.io.trajectory import read_tum

            ref = read_tum(self.reference_path).poses[:, :3, 3]
            cv2.polylines(img, [px(ref[:, 0], ref[:, 1])], False, (255, 255, 255), width + 1, cv2.LINE_AA)
        for o, colour in zip(self.outputs, ((255, 220, 0), (0, 220, 255))):
            cv2.polylines(img, [px(o.enu[:, 0], o.enu[:, 1])], False, colour, width, cv2.LINE_AA)
        for m in self.measurements:
            e, n, _ = self.site.frame.wgs84_to_enu(m["lat"], m["lon"], m["h"])
            cv2.circle(img, tuple(int(x) for x in px(e, n)[0]), 2 * width, (0, 200, 0) if m["status"] == "ok" else (220, 0, 0), -1)
        crs = rasterio.crs.CRS.from_wkt(self.site.frame.crs.to_wkt())
        with rasterio.open(path, "w", driver="GTiff", width=g.width, height=g.height, count=3, dtype="uint8", crs=crs,
                           transform=g.transform, photometric="RGB", compress="deflate") as dst:  # fmt: skip
            dst.write(np.moveaxis(img, 2, 0))
        return path


def export_run(run_dir: str | Path, out_dir: str | Path, formats=("geojson", "kml", "gpx", "csv", "geotiff"), *,
               geoid_separation_m: float | None = None, time_origin: dt.datetime | None = None,
               site: str | Path | None = None) -> list[Path]:
    """Write a run directory in each of ``formats`` into ``out_dir`` (``<label>.<ext>``); returns the files."""
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise InputError(f"unknown export format {bad[0]!r} (choose from {', '.join(FORMATS)})")
    ex = RunExport(run_dir, geoid_separation_m=geoid_separation_m, time_origin=time_origin, site=site)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in ex.label)
    ext = {"geojson": ".geojson", "kml": ".kml", "gpx": ".gpx", "csv": ".csv", "geotiff": "_quicklook.tif"}
    return [getattr(ex, f"write_{f}")(out / f"{stem}{ext[f]}") for f in formats]
