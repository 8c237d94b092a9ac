"""Makers' attitude conventions (DJI-style, aerospace NED) to and from the project's frames.

The project (``docs/formats.md``): world = site ENU (x east, y north, z up); body = FLU
(x forward, y left, z up); camera = OpenCV (x image right, y image down, z optical axis);
``T_world_camera = T_world_body . T_body_gimbal . G(roll, pitch, yaw) . T_gimbal_camera``
with ``G = Rz(yaw) Ry(pitch) Rx(roll)`` and the nadir mount ``T_gimbal_camera``.

The makers (DJI XMP ``drone-dji:Flight*Degree`` / ``Gimbal*Degree``, DJI SRT ``gb_*``,
the generic CSV of ``aeromap_fg.importers.csv``) give Tait-Bryan angles in degrees about a
local **NED** frame (x north, y east, z down), applied ``Rz(yaw) Ry(pitch) Rx(roll)``:

* **body** (``Flight*``): FRD axes (x nose, y right wing, z down). Yaw is the nose's
  heading, **clockwise from true north** (90 = nose east); pitch > 0 nose up; roll > 0
  right wing down.
* **camera** (``Gimbal*``, absolute, not relative to the body): the gimbal's x axis is the
  optical axis, y image right, z image down. Yaw is the azimuth of the optical axis,
  clockwise from north; pitch 0 looks at the horizon, **-90 is nadir** (then yaw is the
  azimuth of the image top); roll > 0 lowers the image's right side (the camera turns clockwise as seen
  from behind it).

All functions are exact rotations (no small-angle approximations); each direction is
tested against hand-made poses at headings 0/90/180/270 and pitches -90/-60
(``tests/importers/test_conventions.py``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: ENU <- NED (a permutation and a sign; its own inverse).
R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: FRD <- FLU (body axes of the makers vs the project's).
R_FRD_FLU = np.diag([1.0, -1.0, -1.0])
#: Maker's gimbal frame (x optical axis, y right, z down) <- OpenCV camera frame.
R_GIMBALXYZ_CAMERA = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _ned_rotation(yaw_deg, pitch_deg, roll_deg) -> np.ndarray:
    ypr = np.stack(np.broadcast_arrays(np.asarray(yaw_deg, float), np.asarray(pitch_deg, float), np.asarray(roll_deg, float)), -1)
    return Rotation.from_euler("ZYX", ypr, degrees=True).as_matrix()


def _ned_angles(R_ned_x: np.ndarray) -> np.ndarray:
    """(yaw, pitch, roll) deg of R = Rz Ry Rx; of the two solutions the one with |roll| <= 90.

    At pitch = +-90 exactly (nadir) yaw and roll are one angle: roll is set to 0 and the
    whole turn goes into yaw (the azimuth of the image top), as DJI writes nadir photos.
    """
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock notice: handled as documented above
        ypr = np.atleast_2d(Rotation.from_matrix(R_ned_x).as_euler("ZYX", degrees=True))
    flip = np.abs(ypr[:, 2]) > 90.0
    if flip.any():  # the equivalent (yaw + 180, +-180 - pitch, roll + 180)
        y, p, r = ypr[flip, 0] + 180.0, np.where(ypr[flip, 1] < 0, -180.0, 180.0) - ypr[flip, 1], ypr[flip, 2] + 180.0
        ypr[flip] = np.stack([y, p, r], 1)
    ypr[:, 0] = np.mod(ypr[:, 0], 360.0)  # compass headings in [0, 360)
    ypr[:, 2] = (ypr[:, 2] + 180.0) % 360.0 - 180.0
    return ypr if np.ndim(R_ned_x) == 3 else ypr[0]


def R_world_body_from_body_attitude(yaw_deg, pitch_deg, roll_deg) -> np.ndarray:
    """Project R_world_body (site ENU <- FLU) from the maker's body attitude (NED, FRD)."""
    return R_ENU_NED @ _ned_rotation(yaw_deg, pitch_deg, roll_deg) @ R_FRD_FLU


def body_attitude_from_R_world_body(R_world_body: np.ndarray) -> np.ndarray:
    """(yaw, pitch, roll) deg in the maker's body convention; inverse of the above."""
    return _ned_angles(R_ENU_NED @ np.asarray(R_world_body, float) @ R_FRD_FLU)


def R_world_camera_from_camera_attitude(yaw_deg, pitch_deg, roll_deg) -> np.ndarray:
    """Project R_world_camera (site ENU <- OpenCV camera) from the maker's absolute gimbal angles."""
    return R_ENU_NED @ _ned_rotation(yaw_deg, pitch_deg, roll_deg) @ R_GIMBALXYZ_CAMERA


def camera_attitude_from_R_world_camera(R_world_camera: np.ndarray) -> np.ndarray:
    """(yaw, pitch, roll) deg in the maker's absolute gimbal convention; inverse of the above."""
    return _ned_angles(R_ENU_NED @ np.asarray(R_world_camera, float) @ R_GIMBALXYZ_CAMERA.T)


def level_body_rotation(heading_deg) -> np.ndarray:
    """R_world_body of a level body whose nose points at ``heading_deg`` (clockwise from north)."""
    h = np.asarray(heading_deg, float)
    return R_world_body_from_body_attitude(h, np.zeros_like(h), np.zeros_like(h))


def camera_heading(R_world_camera: np.ndarray) -> np.ndarray:
    """Heading (deg clockwise from north) of a camera: the azimuth of optical axis + image top.

    At nadir the optical axis is vertical and this is the image top's azimuth; looking at
    the horizon the image top is vertical and it is the optical axis's; well defined at
    both, unlike the yaw of a Tait-Bryan decomposition near pitch -90.
    """
    R = np.asarray(R_world_camera, float)
    d = R[..., :, 2] - R[..., :, 1]  # optical axis (z) + image top (-y), in ENU
    return np.mod(np.degrees(np.arctan2(d[..., 0], d[..., 1])), 360.0)


def gimbal_rpy_from_rotations(R_world_body: np.ndarray, R_world_camera: np.ndarray, camera) -> np.ndarray:
    """The project's gimbal angles (roll, pitch, yaw) deg of ``frames.csv`` for a body and camera attitude.

    ``G = R_body_gimbal^T R_world_body^T R_world_camera R_gimbal_camera^T`` with the mount
    of ``camera`` (``T_body_gimbal``, ``T_gimbal_camera``); works on (3, 3) or (N, 3, 3).
    """
    from aeromap_fg.flight import gimbal_angles

    R_bg = np.asarray(camera.T_body_gimbal, float)[:3, :3]
    R_gc = np.asarray(camera.T_gimbal_camera, float)[:3, :3]
    R_wb = np.asarray(R_world_body, float)
    R_wc = np.asarray(R_world_camera, float)
    G = np.swapaxes(R_bg, -1, -2) @ np.swapaxes(R_wb, -1, -2) @ R_wc @ R_gc.T
    return gimbal_angles(G)


def heading_from_track(e: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Course over ground (deg clockwise from north) at each fix, from neighbouring fixes.

    For flights without attitude tags (``--assume-nadir``): a multirotor need not fly nose
    first, so this is an assumption the importer records in ``flight.yaml``.
    """
    e = np.asarray(e, float)
    n = np.asarray(n, float)
    if len(e) < 2:
        return np.zeros(len(e))
    de = np.gradient(e)
    dn = np.gradient(n)
    return np.mod(np.degrees(np.arctan2(de, dn)), 360.0)
