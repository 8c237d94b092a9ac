"""The paper's single-frame baselines that do not use the dense DEM-lifted PnP.

* ``homography``: one MAGSAC homography from the flat map plane (at the DEM median height
  of the tile) to the image, decomposed with K into a camera pose (Zhang's planar pose),
  then refined on its inliers; ignores relief.
* ``footprint-pnp``: the same homography maps the four image corners onto the map; those
  four footprint corners are lifted on the DEM and a 4-point PnP gives the pose (sparse
  DEM-PnP).
The dense DEM-PnP without the OSM mask is ``Localizer`` with ``osm_mask: false``.
"""

from __future__ import annotations

import cv2
import numpy as np

from aeromap_fg.frontend.covariance import covariance_from_jacobian, reprojection_residuals_and_jacobian
from aeromap_fg.frontend.pnp import PnPResult, refine_pose, undistort_pixels
from aeromap_fg.frontend.verification import project_points
from aeromap_fg.lie import inv_T, make_T

BASELINES = ("homography", "footprint-pnp")


def pose_from_plane_homography(H_image_from_plane: np.ndarray, K: np.ndarray) -> np.ndarray | None:
    """Camera pose ``T_plane_camera`` from a homography of the plane z=0 (metres) to pixels."""
    M = np.linalg.solve(K, H_image_from_plane)
    norms = np.linalg.norm(M[:, 0]), np.linalg.norm(M[:, 1])
    if min(norms) < 1e-12:
        return None
    lam = 2.0 / (norms[0] + norms[1])
    if M[2, 2] * lam < 0:  # the plane origin must lie in front of the camera
        lam = -lam
    r1, r2, t = lam * M[:, 0], lam * M[:, 1], lam * M[:, 2]
    R = np.stack([r1, r2, np.cross(r1, r2)], axis=1)
    U, _, Vt = np.linalg.svd(R)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return inv_T(make_T(R, t))


def _finish(T_centred: np.ndarray, centre: np.ndarray, X: np.ndarray, px: np.ndarray, inliers: np.ndarray, K: np.ndarray, min_sigma_px: float, solver: str) -> PnPResult | None:
    r, J, z = reprojection_residuals_and_jacobian(T_centred, X, px, K)
    if not np.all(z > 0):
        return None
    cov, sigma = covariance_from_jacobian(J.reshape(-1, 6), r.reshape(-1), min_sigma_px)
    T = T_centred.copy()
    T[:3, 3] += centre
    return PnPResult(T, cov, inliers, float(np.sqrt(np.mean(np.sum(r**2, axis=1)))), sigma, solver)


def _image_to_map_homography(pixels: np.ndarray, map_uv: np.ndarray, K: np.ndarray, dist, threshold_px: float,
                             min_inliers: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """MAGSAC homography from undistorted image pixels to map pixels: (H, inlier mask,
    undistorted pixels, map pixels), or None with fewer than ``min_inliers`` inliers."""
    px = undistort_pixels(pixels, K, dist)
    uv = np.asarray(map_uv, np.float64).reshape(-1, 2)
    if len(uv) < max(min_inliers, 4):
        return None
    try:
        H, mask = cv2.findHomography(px.reshape(-1, 1, 2), uv.reshape(-1, 1, 2), cv2.USAC_MAGSAC, threshold_px, maxIters=2000, confidence=0.999)
    except cv2.error:
        return None
    if H is None or mask is None:
        return None
    inliers = mask.reshape(-1).astype(bool)
    if inliers.sum() < min_inliers:
        return None
    return H, inliers, px, uv


def homography_pose(
    pixels: np.ndarray, map_uv: np.ndarray, map_px_to_enu: np.ndarray, ground_height: float, K: np.ndarray, dist=None,
    threshold_px: float = 4.0, min_inliers: int = 8, min_sigma_px: float = 0.5,
) -> PnPResult | None:
    """Planar baseline: pose from image pixels matched to map pixels, ground flat at ``ground_height``.

    The MAGSAC homography is fitted image -> map pixels (``threshold_px`` in map pixels;
    OpenCV's USAC fails on metric, zero-centred plane coordinates) and composed with the
    map's pixel -> (E, N) affine ``map_px_to_enu``.
    """
    K = np.asarray(K, float)
    fit = _image_to_map_homography(pixels, map_uv, K, dist, threshold_px, min_inliers)
    if fit is None:
        return None
    H, inliers, px, uv = fit
    en = project_points(np.asarray(map_px_to_enu, float), uv)
    centre_en = np.median(en[inliers], axis=0)
    to_plane = np.array([[1.0, 0, -centre_en[0]], [0, 1.0, -centre_en[1]], [0, 0, 1.0]]) @ np.asarray(map_px_to_enu, float)
    H_image_from_plane = np.linalg.inv(to_plane @ H)
    T = pose_from_plane_homography(H_image_from_plane / H_image_from_plane[2, 2], K)
    if T is None:
        return None
    plane = en - centre_en
    X = np.c_[plane, np.zeros(len(plane))]
    T = refine_pose(T, X[inliers], px[inliers], K)
    centre = np.array([centre_en[0], centre_en[1], float(ground_height)])
    return _finish(T, centre, X[inliers], px[inliers], inliers, K, min_sigma_px, "homography")


def footprint_pnp_pose(
    pixels: np.ndarray, map_uv: np.ndarray, image_wh: tuple[int, int], lift_map_px, K: np.ndarray, dist=None,
    threshold_px: float = 4.0, min_inliers: int = 8, min_sigma_px: float = 0.5,
) -> PnPResult | None:
    """Sparse DEM-PnP: homography image -> map, four image corners lifted on the DEM, 4-point PnP.

    ``lift_map_px(u, v) -> (..., 3)`` lifts map pixels (``Site.lift_pixels``); the
    homography is fitted in map pixels with ``threshold_px`` scaled by the caller.
    """
    K = np.asarray(K, float)
    fit = _image_to_map_homography(pixels, map_uv, K, dist, threshold_px, min_inliers)
    if fit is None:
        return None
    H, mask, px, uv = fit
    w, h = image_wh
    corners_px = np.array([[0.0, 0.0], [w - 1.0, 0.0], [w - 1.0, h - 1.0], [0.0, h - 1.0]])
    corners_uv = project_points(H, corners_px)
    if not np.all(np.isfinite(corners_uv)):
        return None
    X = np.asarray(lift_map_px(corners_uv[:, 0], corners_uv[:, 1]), np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(X)):
        return None
    centre = X.mean(axis=0)
    Xc = np.ascontiguousarray(X - centre)
    ok, rvec, tvec = cv2.solvePnP(Xc, corners_px.reshape(-1, 1, 2), K, None, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return None
    R, _ = cv2.Rodrigues(rvec)
    T = refine_pose(inv_T(make_T(R, tvec.reshape(3))), Xc, corners_px, K, huber_px=None)
    # 4 points leave 2 residual degrees of freedom: floor sigma by the homography fit quality.
    inl = mask.reshape(-1).astype(bool)
    fit = project_points(np.linalg.inv(H), uv[inl]) - px[inl]
    sigma_h = float(np.sqrt(np.mean(np.sum(fit**2, axis=1)))) if inl.any() else min_sigma_px
    return _finish(T, centre, Xc, corners_px, inl, K, max(min_sigma_px, sigma_h), "footprint-pnp")
