"""Camera intrinsics for imported flights: calibration files, or EXIF focal length as a fallback.

Readers (each returns a :class:`aeromap_fg.flight.Camera` in OpenCV pixel convention,
the centre of the top-left pixel at (0, 0)):

* OpenCV YAML/XML (``cv2.FileStorage``: ``camera_matrix``/``K``, ``distortion_coefficients``
  /``D``, ``image_width``/``image_height``) and ROS ``camera_info`` YAML (``{rows, cols, data}``);
* COLMAP ``cameras.txt`` (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV; COLMAP puts
  the centre of the top-left pixel at (0.5, 0.5), so 0.5 px is subtracted from cx, cy);
* OpenDroneMap / OpenSfM ``cameras.json`` (``perspective`` or ``brown``; focal and principal
  point offsets normalised by the larger image side, offsets from the image centre).

Without a file, :func:`camera_from_exif` uses the sensor's pixel pitch (EXIF
FocalPlaneXResolution) with FocalLength, else FocalLengthIn35mmFilm over the 43.27 mm
diagonal of the 35 mm frame, with the principal point at the image centre and no
distortion, and reports the uncertainty it assumes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aeromap_fg.errors import InputError
from aeromap_fg.flight import Camera

#: Diagonal of the 36 x 24 mm frame that "35 mm equivalent" focal lengths refer to.
FULL_FRAME_DIAGONAL_MM = float(np.hypot(36.0, 24.0))


def _read_filestorage(path: Path, where: str) -> Camera:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        if not fs.isOpened():
            raise InputError(f"{where}: unparsable OpenCV calibration file")

        def node(*names):
            for n in names:
                nd = fs.getNode(n)
                if not nd.empty():
                    return nd
            return None

        K_node = node("camera_matrix", "K", "cameraMatrix", "intrinsics")
        D_node = node("distortion_coefficients", "D", "distCoeffs", "dist_coeffs", "distortion")
        w_node, h_node = node("image_width", "width"), node("image_height", "height")
        K = K_node.mat() if K_node is not None else None
        D = D_node.mat() if D_node is not None else None
        wh = None if w_node is None or h_node is None else (w_node.real(), h_node.real())
        fs.release()
    except (cv2.error, SystemError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
        raise InputError(f"{where}: unparsable OpenCV calibration file ({first})") from None
    if K is None or K.shape != (3, 3):
        raise InputError(f"{where}: field camera_matrix missing or not a 3x3 matrix")
    if wh is None:
        raise InputError(f"{where}: field image_width/image_height missing")
    return _camera(where, wh[0], wh[1], K[0, 0], K[1, 1], K[0, 2], K[1, 2], () if D is None else D.ravel())


def _camera(where: str, width, height, fx, fy, cx, cy, dist=()) -> Camera:
    d = np.zeros(5)
    dd = np.asarray(dist, float).ravel()
    if dd.size > 5 and np.any(dd[5:] != 0):
        raise InputError(f"{where}: distortion beyond k1 k2 p1 p2 k3 (rational or fisheye model) is not supported")
    d[: min(5, dd.size)] = dd[:5]
    return Camera.from_dict({"width": int(width), "height": int(height), "fx": float(fx), "fy": float(fy), "cx": float(cx),
                             "cy": float(cy), "distortion": d.tolist()}, where)  # fmt: skip


def read_opencv_yaml(path: Path) -> Camera:
    """OpenCV FileStorage YAML/XML, or a ROS camera_info YAML."""
    where = str(path)
    head = path.read_bytes()[:4096]
    # cv2.FileStorage only for its own files: on anything else it can fail with a SystemError
    if head.lstrip().startswith(b"%YAML") or b"!!opencv-matrix" in head or b"<opencv_storage>" in head:
        return _read_filestorage(path, where)
    # a ROS camera_info file (plain YAML, matrices as {rows, cols, data})
    import yaml

    try:
        d = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: unparsable calibration YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(d, dict) or "camera_matrix" not in d:
        raise InputError(f"{where}: field camera_matrix not found (OpenCV or ROS calibration YAML)")
    try:
        K = np.asarray(d["camera_matrix"]["data"] if isinstance(d["camera_matrix"], dict) else d["camera_matrix"], float).reshape(3, 3)
        D = d.get("distortion_coefficients") or []
        D = np.asarray(D["data"] if isinstance(D, dict) else D, float).ravel()
        return _camera(where, d["image_width"], d["image_height"], K[0, 0], K[1, 1], K[0, 2], K[1, 2], D)
    except KeyError as exc:
        raise InputError(f"{where}: field {exc.args[0]} missing") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: field camera_matrix or distortion_coefficients malformed ({exc})") from None


_COLMAP_PARAMS = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k1"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
}


def read_colmap_cameras(path: Path, camera_id: int | None = None) -> Camera:
    """One camera of a COLMAP ``cameras.txt`` (the only one, or ``camera_id``)."""
    cams = {}
    for lineno, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        where = f"{path}:{lineno}"
        if len(parts) < 4:
            raise InputError(f"{where}: field CAMERA_ID MODEL WIDTH HEIGHT PARAMS expected, got {line!r}")
        model = parts[1].upper()
        if model not in _COLMAP_PARAMS:
            raise InputError(f"{where}: field MODEL {parts[1]!r} not supported (use one of {', '.join(_COLMAP_PARAMS)})")
        names = _COLMAP_PARAMS[model]
        try:
            cid, w, h = int(parts[0]), int(parts[2]), int(parts[3])
            vals = [float(x) for x in parts[4:]]
        except ValueError:
            raise InputError(f"{where}: field PARAMS not numeric") from None
        if len(vals) != len(names):
            raise InputError(f"{where}: field PARAMS: {model} needs {len(names)} values ({' '.join(names)}), got {len(vals)}")
        p = dict(zip(names, vals))
        fx = p.get("fx", p.get("f"))
        fy = p.get("fy", p.get("f"))
        dist = [p.get("k1", 0.0), p.get("k2", 0.0), p.get("p1", 0.0), p.get("p2", 0.0), 0.0]
        # COLMAP: centre of the top-left pixel at (0.5, 0.5); OpenCV / aeromap_fg: (0, 0)
        cams[cid] = _camera(where, w, h, fx, fy, p["cx"] - 0.5, p["cy"] - 0.5, dist)
    if not cams:
        raise InputError(f"{path}: no camera line (CAMERA_ID MODEL WIDTH HEIGHT PARAMS)")
    if camera_id is not None:
        if camera_id not in cams:
            raise InputError(f"{path}: field CAMERA_ID {camera_id} not found (have {sorted(cams)})")
        return cams[camera_id]
    if len(cams) > 1:
        raise InputError(f"{path}: {len(cams)} cameras; name one (CAMERA_ID)")
    return next(iter(cams.values()))


def read_odm_cameras(path: Path) -> Camera:
    """The only camera of an OpenDroneMap / OpenSfM ``cameras.json``."""
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: unparsable cameras.json ({exc})") from None
    if not isinstance(data, dict) or not data:
        raise InputError(f"{path}: field <camera id> missing: expected an object of cameras")
    if len(data) > 1:
        raise InputError(f"{path}: {len(data)} cameras; keep one")
    key, c = next(iter(data.items()))
    where = f"{path} [{key}]"
    if not isinstance(c, dict):
        raise InputError(f"{where}: expected an object")
    kind = c.get("projection_type", "perspective")
    if kind not in ("perspective", "brown"):
        raise InputError(f"{where}: field projection_type {kind!r} not supported (perspective or brown)")
    try:
        w, h = int(c["width"]), int(c["height"])
        size = float(max(w, h))
        fx = float(c.get("focal_x", c.get("focal"))) * size
        fy = float(c.get("focal_y", c.get("focal"))) * size
        # OpenSfM: normalised x = (u + 0.5 - w/2) / size, c_x an offset from the centre
        cx = w / 2.0 - 0.5 + float(c.get("c_x", 0.0)) * size
        cy = h / 2.0 - 0.5 + float(c.get("c_y", 0.0)) * size
        dist = [float(c.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3")]
    except KeyError as exc:
        raise InputError(f"{where}: field {exc.args[0]} missing") from None
    except (TypeError, ValueError):
        raise InputError(f"{where}: field focal_x/focal or c_x/c_y not numeric") from None
    return _camera(where, w, h, fx, fy, cx, cy, dist)


def read_calibration(path: str | Path) -> Camera:
    """Intrinsics from a calibration file, the reader chosen by its name and content."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"calibration file not found: {path}")
    name = path.name.lower()
    if name.endswith(".txt"):
        return read_colmap_cameras(path)
    if name.endswith(".json"):
        return read_odm_cameras(path)
    if name.endswith((".yaml", ".yml", ".xml")):
        return read_opencv_yaml(path)
    raise InputError(f"{path}: unknown calibration format (OpenCV .yaml/.xml, COLMAP cameras.txt, ODM cameras.json)")


def camera_from_exif(md, where: str) -> tuple[Camera, dict]:
    """Intrinsics from EXIF focal length; returns the camera and what was assumed (for flight.yaml)."""
    from aeromap_fg.importers.metadata import DJI_NS, xmp_number

    w, h = md.width, md.height
    f_cal = xmp_number(md, DJI_NS, "CalibratedFocalLength")
    if f_cal is not None and f_cal > 0:
        # DJI enterprise models write their factory calibration (pixels) in XMP; no distortion with it
        cx = xmp_number(md, DJI_NS, "CalibratedOpticalCenterX")
        cy = xmp_number(md, DJI_NS, "CalibratedOpticalCenterY")
        cam = _camera(where, w, h, f_cal, f_cal, (w - 1) / 2.0 if cx is None else cx, (h - 1) / 2.0 if cy is None else cy)
        return cam, {"source": "dji xmp CalibratedFocalLength / CalibratedOpticalCenterX/Y (pixels)",
                     "assumed": {"focal_sigma_rel": 0.005, "principal_point_sigma_px": 2.0,
                                 "distortion": "none (DJI's DewarpData not read)"}}  # fmt: skip
    if md.focal_length_mm and md.focal_plane_px_per_mm:
        fx = md.focal_length_mm * md.focal_plane_px_per_mm[0]
        fy = md.focal_length_mm * md.focal_plane_px_per_mm[1]
        source = "exif FocalLength x FocalPlaneXResolution"
        f_rel = 0.02  # nominal lens focal length vs a calibrated one: typically 1-2 %
    elif md.focal_35mm:
        fx = fy = md.focal_35mm * float(np.hypot(w, h)) / FULL_FRAME_DIAGONAL_MM
        source = "exif FocalLengthIn35mmFilm (diagonal of the 35 mm frame)"
        # integer millimetres, and makers differ on diagonal vs width equivalence (4 % at 4:3)
        f_rel = 0.05
    else:
        raise InputError(f"{where}: no intrinsics: field FocalLengthIn35mmFilm (or FocalLength with FocalPlaneXResolution) "
                         "missing; pass --calibration")  # fmt: skip
    cam = _camera(where, w, h, fx, fy, (w - 1) / 2.0, (h - 1) / 2.0)
    assumed = {
        "source": source,
        "assumed": {"focal_sigma_rel": f_rel, "principal_point": "image centre", "principal_point_sigma_px": round(0.02 * max(w, h), 1),
                    "distortion": "none (unknown)"},
    }  # fmt: skip
    return cam, assumed


def write_opencv_yaml(path: str | Path, camera: Camera) -> Path:
    """OpenCV FileStorage YAML of a camera (full double precision), readable by :func:`read_opencv_yaml`."""
    import cv2

    path = Path(path)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(camera.width))
    fs.write("image_height", int(camera.height))
    fs.write("camera_matrix", np.asarray(camera.K, dtype=np.float64))
    fs.write("distortion_coefficients", np.asarray(camera.dist, dtype=np.float64).reshape(1, -1))
    fs.release()
    return path
