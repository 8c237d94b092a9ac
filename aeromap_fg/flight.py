"""Flight directories (camera frames + calibration + optional ground truth) and the camera model.

A flight directory (see ``docs/formats.md``, "Flight directory")::

    flight.yaml         name, site (relative path), provenance, ...
    camera.yaml         intrinsics, distortion, T_body_gimbal, T_gimbal_camera
    frames/frames.csv   timestamp,file,gimbal_roll_deg,gimbal_pitch_deg,gimbal_yaw_deg[,depth_file][,heading_deg]
    vo/frames.csv       optional denser stream, same columns
    gt.tum              optional T_world_body in the site ENU frame (ground truth, or the GNSS
                        reference of an imported flight: flight.yaml ``reference: {source: gnss}``)
    gnss.csv            optional timestamp,lat,lon,h (WGS84, ellipsoidal)

A user's real flight has no depth, no ``vo/``, perhaps no ``gt.tum`` or ``gnss.csv``:
only ``camera.yaml`` and ``frames/frames.csv`` (with its images) are required.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeromap_fg.config import parse_yaml, read_yaml_mapping
from aeromap_fg.errors import InputError
from aeromap_fg.io.trajectory import Trajectory, read_tum

#: The nadir mount: camera z down, image top towards body forward, image right to body right.
R_GIMBAL_CAMERA_NADIR = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])

FRAME_COLUMNS = ["timestamp", "file", "gimbal_roll_deg", "gimbal_pitch_deg", "gimbal_yaw_deg"]
DEPTH_SCALE_M = 0.01  # depth PNGs: uint16 z-depth in centimetres, 0 = no surface


def gimbal_rotation(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """G = Rz(yaw) Ry(pitch) Rx(roll) (degrees)."""
    return Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()


def gimbal_angles(G: np.ndarray) -> np.ndarray:
    """Inverse of :func:`gimbal_rotation`: (roll, pitch, yaw) in degrees; (3, 3) or (N, 3, 3)."""
    ypr = Rotation.from_matrix(G).as_euler("ZYX", degrees=True)
    return ypr[..., ::-1].copy()


def _intrinsic(row: int, col: int, doc: str) -> property:
    """A read-only property for one entry of the camera matrix ``K``."""
    return property(lambda self: float(self.K[row, col]), doc=doc)


@dataclass(frozen=True)
class Camera:
    """Pinhole camera with OpenCV distortion (k1 k2 p1 p2 k3) on a gimbal."""

    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    T_body_gimbal: np.ndarray = field(default_factory=lambda: np.eye(4))
    T_gimbal_camera: np.ndarray = field(
        default_factory=lambda: np.block([[R_GIMBAL_CAMERA_NADIR, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
    )

    fx = _intrinsic(0, 0, "focal length along x (px)")
    fy = _intrinsic(1, 1, "focal length along y (px)")
    cx = _intrinsic(0, 2, "principal point x (px)")
    cy = _intrinsic(1, 2, "principal point y (px)")

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(np.asarray(self.dist) != 0))

    def T_body_camera(self, gimbal_rpy_deg) -> np.ndarray:
        """T_body_camera = T_body_gimbal @ G(roll, pitch, yaw) @ T_gimbal_camera."""
        G = np.eye(4)
        G[:3, :3] = gimbal_rotation(*np.asarray(gimbal_rpy_deg, dtype=float))
        return self.T_body_gimbal @ G @ self.T_gimbal_camera

    def project(self, points_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) of camera-frame points (N, 3), with distortion; and a mask z > 0."""
        import cv2

        p = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
        front = p[:, 2] > 1e-9
        uv = np.full((len(p), 2), np.nan)
        if front.any():
            pts, _ = cv2.projectPoints(p[front], np.zeros(3), np.zeros(3), self.K, np.asarray(self.dist, dtype=float))
            uv[front] = pts.reshape(-1, 2)
        return uv, front

    def undistorted_grid(self) -> np.ndarray:
        """Normalised image coordinates (h, w, 2) of all pixel centres (distortion removed)."""
        import cv2

        uu, vv = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        pts = np.stack([uu, vv], -1).reshape(-1, 1, 2)
        if self.has_distortion:
            xy = cv2.undistortPoints(
                pts, self.K, np.asarray(self.dist, dtype=float),
                criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10),
            )
        else:
            xy = (pts - [self.cx, self.cy]) / [self.fx, self.fy]
        return xy.reshape(self.height, self.width, 2)

    # ------------------------------------------------------------------ camera.yaml
    def to_dict(self) -> dict:
        d = np.asarray(self.dist, dtype=float).ravel()
        d = np.concatenate([d, np.zeros(max(0, 5 - d.size))])
        return {
            "width": int(self.width), "height": int(self.height),
            "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
            "distortion": {"k1": float(d[0]), "k2": float(d[1]), "p1": float(d[2]), "p2": float(d[3]), "k3": float(d[4])},
            "T_body_gimbal": np.asarray(self.T_body_gimbal, dtype=float).tolist(),
            "T_gimbal_camera": np.asarray(self.T_gimbal_camera, dtype=float).tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "camera.yaml") -> "Camera":
        if not isinstance(d, dict):
            raise InputError(f"{where}: expected a mapping")
        try:
            width, height = int(d["width"]), int(d["height"])
            fx, fy, cx, cy = (float(d[k]) for k in ("fx", "fy", "cx", "cy"))
        except KeyError as exc:
            raise InputError(f"{where}: missing key {exc.args[0]!r} (need width, height, fx, fy, cx, cy)") from None
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: bad intrinsics: {exc}") from None
        if width <= 0 or height <= 0 or not (fx > 0 and fy > 0) or not np.isfinite([cx, cy]).all():
            raise InputError(f"{where}: need positive width, height, fx, fy and finite cx, cy")
        dd = d.get("distortion") or {}
        if isinstance(dd, dict):
            dist = np.array([float(dd.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3")])
        else:
            dist = np.array([float(v) for v in dd] + [0.0] * max(0, 5 - len(dd)))[:5]

        def mat(key):
            if key not in d:
                return None
            m = np.asarray(d[key], dtype=float)
            if m.shape != (4, 4) or not np.isfinite(m).all():
                raise InputError(f"{where}: {key} must be a 4x4 matrix")
            R = m[:3, :3]
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
                raise InputError(f"{where}: {key} rotation is not orthonormal")
            return m

        kw = {}
        for key in ("T_body_gimbal", "T_gimbal_camera"):
            m = mat(key)
            if m is not None:
                kw[key] = m
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        return cls(width=width, height=height, K=K, dist=dist, **kw)


@dataclass(frozen=True)
class FrameInfo:
    """One camera frame: capture time (s), image path, gimbal (roll, pitch, yaw) deg, optional depth."""

    t: float
    image_path: Path
    gimbal_rpy_deg: np.ndarray
    depth_path: Path | None = None
    heading_deg: float | None = None  # recorded body heading (frames.csv heading_deg; metadata, may be wrong)


@dataclass(frozen=True)
class GnssTrack:
    """GNSS fixes: times (s), WGS84 latitude/longitude (deg), ellipsoidal height (m)."""

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class Flight:
    path: Path
    name: str
    camera: Camera
    frames: list[FrameInfo]
    vo_frames: list[FrameInfo]
    gt: Trajectory | None
    gnss: GnssTrack | None
    site_path: Path | None
    metadata: dict

    @property
    def reference_source(self) -> str | None:
        """What ``gt.tum`` is: ``"gnss"`` (an imported flight's GNSS track + maker attitude, not ground
        truth), ``"ground-truth"`` (the simulator's, or unflagged), or None without gt.tum."""
        if self.gt is None:
            return None
        ref = self.metadata.get("reference")
        return str(ref.get("source", "ground-truth")) if isinstance(ref, dict) else "ground-truth"

    def prior_reference(self) -> Trajectory:
        """The trajectory coarse priors are drawn from: ``gt.tum``, else the GNSS track of ``gnss.csv``.

        From GNSS alone the poses are level with the nose along the course over ground (a
        multirotor need not fly nose first: the prior heading can be off; the localizer's yaw
        check and ``--heading-sigma`` are there for that), placed in the site frame of the
        site named in ``flight.yaml``.
        """
        if self.gt is not None and len(self.gt):
            return self.gt
        if self.gnss is None or len(self.gnss) == 0:
            raise InputError(f"{self.path}: no reference trajectory (gt.tum) or GNSS track (gnss.csv) to draw the coarse priors from")
        if self.site_path is None or not (self.site_path / "site.yaml").is_file():
            raise InputError(f"{self.path}: gnss.csv needs the site named in flight.yaml (field site) to be placed in the site frame")
        from aeromap_fg.geo.frame import SiteFrame
        from aeromap_fg.importers.conventions import heading_from_track, level_body_rotation

        origin = read_yaml_mapping(self.site_path / "site.yaml", InputError).get("origin")
        frame = SiteFrame.from_dict(origin or {})
        e, n, u = frame.wgs84_to_enu(self.gnss.lat, self.gnss.lon, self.gnss.h)
        T = np.tile(np.eye(4), (len(self.gnss), 1, 1))
        T[:, :3, :3] = level_body_rotation(heading_from_track(e, n))
        T[:, :3, 3] = np.column_stack([e, n, u])
        return Trajectory(timestamps=np.asarray(self.gnss.t, float), poses=T)

    def describe(self) -> str:
        """One line: frame counts and, for an imported flight, the height datum its GNSS reference came from."""
        datum = self.metadata.get("heights", {}).get("input_datum")
        return (f"{self.path}: {len(self.frames)} frames, {len(self.vo_frames)} vo frames, reference gt.tum from GNSS "
                f"({datum} heights -> ellipsoidal)")

    def read_image(self, frame: FrameInfo) -> np.ndarray:
        """RGB uint8 (H, W, 3); :class:`UnreadableImage` (an InputError naming the file) for a
        missing, undecodable or truncated image (:func:`read_rgb_image`)."""
        return read_rgb_image(frame.image_path)

    def read_depth(self, frame: FrameInfo) -> np.ndarray | None:
        """Camera z-depth in metres (float32, NaN where no surface), or None without a depth file."""
        import cv2

        if frame.depth_path is None:
            return None
        raw = cv2.imread(str(frame.depth_path), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.dtype != np.uint16:
            raise InputError(f"cannot read 16-bit depth image {frame.depth_path}")
        depth = raw.astype(np.float32) * DEPTH_SCALE_M
        depth[raw == 0] = np.nan
        return depth


class UnreadableImage(InputError):
    """A camera frame's image cannot be used: missing, not decodable, or truncated.

    Callers that walk a flight (``localize``, ``run``) turn it into one measurement row with
    status ``unreadable_image`` and go on with the next frame."""


#: JPEG end-of-image marker; a file cut in transit lacks it.
JPEG_EOI = b"\xff\xd9"


def jpeg_is_truncated(path: Path, data: bytes) -> bool:
    """True when a JPEG lacks its end-of-image marker and Pillow cannot decode it whole.

    OpenCV decodes a cut JPEG without an error (libjpeg only warns "Premature end of JPEG
    file" on stderr and fills the rest grey), so the frame would be localized silently.
    The EOI check is cheap; a file that merely has bytes after its EOI (some cameras append
    data) is confirmed with a full Pillow decode, which raises on a truncated stream."""
    if data.rstrip(b"\x00\r\n\t ").endswith(JPEG_EOI):
        return False
    from PIL import Image

    try:
        with Image.open(path) as im:
            im.load()
    except (OSError, SyntaxError, ValueError):  # Pillow: "image file is truncated", broken data stream
        return True
    return False


def read_rgb_image(path: str | Path) -> np.ndarray:
    """An image file as RGB uint8 (H, W, 3); :class:`UnreadableImage` naming the file when it is
    missing, unreadable, undecodable or a truncated JPEG."""
    import cv2

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UnreadableImage(f"cannot read image {path}: {exc.strerror or exc}") from None
    if not data:
        raise UnreadableImage(f"cannot read image {path}: empty file")
    if data[:2] == b"\xff\xd8" and jpeg_is_truncated(path, data):
        raise UnreadableImage(f"cannot read image {path}: truncated JPEG (no end-of-image marker)")
    # decode from memory: the bytes checked above are the bytes decoded
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise UnreadableImage(f"cannot read image {path}: not a decodable image (corrupt or truncated)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_frames_csv(path: Path, check_files: bool = True) -> list[FrameInfo]:
    """Frames of one stream; file names are relative to the CSV's folder."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"frames file not found: {path}")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        cols = reader.fieldnames or []
        missing = [c for c in FRAME_COLUMNS if c not in cols]
        if missing:
            raise InputError(f"{path}: missing columns {missing} (need {', '.join(FRAME_COLUMNS)})")
        frames: list[FrameInfo] = []
        for lineno, row in enumerate(reader, start=2):
            try:
                t = float(row["timestamp"])
                rpy = np.array([float(row[c]) for c in FRAME_COLUMNS[2:]])
            except (TypeError, ValueError):
                raise InputError(f"{path}:{lineno}: non-numeric timestamp or gimbal angle") from None
            if not (np.isfinite(t) and np.isfinite(rpy).all()):
                raise InputError(f"{path}:{lineno}: non-finite timestamp or gimbal angle")
            if frames and t <= frames[-1].t:
                raise InputError(f"{path}:{lineno}: timestamps not strictly increasing ({t} after {frames[-1].t})")
            name = (row.get("file") or "").strip()
            if not name:
                raise InputError(f"{path}:{lineno}: empty file name")
            image = path.parent / name
            if check_files and not image.is_file():
                raise InputError(f"{path}:{lineno}: image file not found: {image}")
            depth = (row.get("depth_file") or "").strip()
            depth_path = path.parent / depth if depth else None
            if depth_path is not None and check_files and not depth_path.is_file():
                raise InputError(f"{path}:{lineno}: depth file not found: {depth_path}")
            heading = (row.get("heading_deg") or "").strip()
            try:
                heading_deg = float(heading) if heading else None
            except ValueError:
                raise InputError(f"{path}:{lineno}: non-numeric heading_deg {heading!r}") from None
            if heading_deg is not None and not np.isfinite(heading_deg):
                raise InputError(f"{path}:{lineno}: non-finite heading_deg")
            frames.append(FrameInfo(t, image, rpy, depth_path, heading_deg))
    if not frames:
        raise InputError(f"{path}: no frames")
    return frames


def write_frames_csv(path: Path, rows: list[tuple]) -> Path:
    """Write (t, file, gimbal_rpy_deg, depth_file|None[, heading_deg|None]) rows; the depth and
    heading columns only when any frame has one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with_depth = any(r[3] for r in rows)
    with_heading = any(len(r) > 4 and r[4] is not None for r in rows)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(FRAME_COLUMNS + (["depth_file"] if with_depth else []) + (["heading_deg"] if with_heading else []))
        for t, name, rpy, depth, *rest in rows:
            rec = [f"{t:.6f}", name] + [f"{a:.6f}" for a in rpy]
            if with_depth:
                rec.append(depth or "")
            if with_heading:
                rec.append("" if not rest or rest[0] is None else f"{rest[0]:.3f}")
            w.writerow(rec)
    return path


def read_gnss_csv(path: Path) -> GnssTrack:
    path = Path(path)
    try:
        data = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
    except ValueError as exc:
        raise InputError(f"{path}: unreadable GNSS CSV: {exc}") from None
    names = data.dtype.names or ()
    need = ("timestamp", "lat", "lon", "h")
    if any(n not in names for n in need):
        raise InputError(f"{path}: GNSS CSV needs columns {', '.join(need)}, found {', '.join(names)}")
    data = np.atleast_1d(data)
    arr = np.stack([data[n] for n in need], 1)
    if not np.isfinite(arr).all():
        raise InputError(f"{path}: non-finite GNSS values")
    bad = np.nonzero(np.diff(arr[:, 0]) <= 0)[0]
    if bad.size:
        raise InputError(f"{path}: GNSS timestamps not strictly increasing at row {bad[0] + 2}")
    return GnssTrack(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])


def write_gnss_csv(path: Path, t, lat, lon, h) -> Path:
    path = Path(path)
    data = np.column_stack([t, lat, lon, h])
    np.savetxt(path, data, delimiter=",", header="timestamp,lat,lon,h", comments="", fmt=["%.6f", "%.9f", "%.9f", "%.4f"])
    return path


def load_flight(path: str | Path) -> Flight:
    """Read a flight directory; only camera.yaml and frames/frames.csv are required."""
    path = Path(path)
    if not path.is_dir():
        raise InputError(f"flight directory not found: {path}")
    meta_file = path / "flight.yaml"
    meta = read_yaml_mapping(meta_file, InputError) if meta_file.is_file() else {}
    cam_file = path / "camera.yaml"
    if not cam_file.is_file():
        raise InputError(f"{path}: missing camera.yaml (camera intrinsics and mount are required)")
    cam_data = parse_yaml(cam_file, InputError)
    camera = Camera.from_dict(cam_data, str(cam_file))
    frames = read_frames_csv(path / "frames" / "frames.csv")
    vo_file = path / "vo" / "frames.csv"
    vo_frames = read_frames_csv(vo_file) if vo_file.is_file() else []
    gt = read_tum(path / "gt.tum") if (path / "gt.tum").is_file() else None
    gnss = read_gnss_csv(path / "gnss.csv") if (path / "gnss.csv").is_file() else None
    site = meta.get("site")
    site_path = (path / site).resolve() if site else None
    return Flight(
        path=path, name=str(meta.get("name", path.name)), camera=camera, frames=frames, vo_frames=vo_frames,
        gt=gt, gnss=gnss, site_path=site_path, metadata=meta,
    )
