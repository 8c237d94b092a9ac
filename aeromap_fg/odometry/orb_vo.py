"""``orb-vo``: monocular frame-to-frame ORB visual odometry on a flight's frames (the paper's baseline).

For consecutive frames (the dense ``vo/`` stream when the flight has one, else the
frames): ORB features (OpenCV), brute-force Hamming matching with Lowe's ratio test,
then the relative camera motion of a *planar* scene -- the ground seen from above --
by RANSAC homography in normalised coordinates and its decomposition
``H = R + t n^T / d`` (``method: homography``), or the essential matrix with
``recoverPose`` and triangulation (``method: essential``; degenerate on a planar
scene), or per frame pair whichever explains the matches (``method: auto``, default:
the homography unless the essential matrix has 25% more inliers).  Monocular motion has no
scale: it comes from the altitude over the DEM, ``d = U_camera - DEM(E, N)``, the
distance from the camera to the (horizontal) ground plane, which makes ``t`` metric.
The camera height ``U_camera`` comes from ``altitude: gt`` (the flight's reference
trajectory standing in for a barometric altimeter; only its height is used, plus its
E, N to look the DEM up) or ``altitude: dead-reckoning`` (the VO's own estimate from
the initial pose).  Camera motion is mapped to the body with the gimbal mount of
each frame: ``T_b1_b2 = T_b1_c1 T_c1_c2 T_c2_b2``.

Covariance per step: the paper's increment model (alpha/beta, as ``ref-odom``) evaluated
on the estimated increment, inflated by ``sqrt(good_inliers / inliers)`` when tracking
is weak.  The beta terms stay a sigma per frame pair, not a density per sqrt(second) as
ref-odom's default, on purpose: ref-odom's noise is a model chosen for a sensor, so its
drift should not follow the rate the reference is resampled to; orb-vo's covariance
describes an estimator whose errors arise per frame pair.  Each pair's motion comes from
its own matches (pixel noise, the RANSAC fit); with the scale fixed by the distance to
the ground, its error is set by that noise times ``d / f``, not by the time between the
frames.  Frame-to-frame VO does drift more per metre at a higher frame rate (the reason
keyframe VO skips frames), and a density would understate that drift at high rates and
overstate it at low ones.  The same frames at other times give the same covariances (test).
A frame pair with fewer than ``min_inliers`` inliers repeats the previous
increment (constant velocity) with ``failure_inflation`` times its covariance; the
count is in ``stats``.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from aeromap_fg import lie
from aeromap_fg.errors import ConfigError, InputError
from aeromap_fg.odometry.base import OdometrySource, register_odometry
from aeromap_fg.odometry.ref_odom import PAPER_ALPHA, PAPER_BETA_P, PAPER_BETA_R_DEG, increment_sigmas
from aeromap_fg.types import OdometryStep

log = logging.getLogger(__name__)


def _gray(rgb: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb


@register_odometry("orb-vo")
class OrbVisualOdometry(OdometrySource):
    """Config: ``flight`` (directory or Flight), ``site`` (directory or Site; default the
    flight's), ``method`` (auto|homography|essential), ``altitude`` (gt|dead-reckoning),
    ``n_features``, ``ratio``, ``ransac_px``, ``min_inliers``, ``good_inliers``,
    ``failure_inflation``, ``alpha``, ``beta_p``, ``beta_R_deg``, ``stream`` (auto|vo|frames),
    ``max_frames``."""

    def __init__(self, flight, site=None, method: str = "auto", altitude: str | None = None,
                 n_features: int = 3000, ratio: float = 0.8, ransac_px: float = 2.0, min_inliers: int = 30,
                 good_inliers: int = 300, failure_inflation: float = 100.0, alpha=PAPER_ALPHA,
                 beta_p: float = PAPER_BETA_P, beta_R_deg: float = PAPER_BETA_R_DEG, stream: str = "auto",
                 max_frames: int | None = None, initial_pose: np.ndarray | None = None):
        from aeromap_fg.flight import load_flight
        from aeromap_fg.site import load_site

        self.flight = load_flight(flight) if isinstance(flight, (str, Path)) else flight
        site = site if site is not None else self.flight.site_path
        if site is None:
            raise InputError(f"flight {self.flight.name}: no site given and flight.yaml names none (the DEM gives the scale)")
        self.site = load_site(site) if isinstance(site, (str, Path)) else site
        if method not in ("auto", "homography", "essential"):
            raise ConfigError(f"orb-vo method must be auto, homography or essential, not {method!r}")
        altitude = altitude or ("gt" if self.flight.gt is not None else "dead-reckoning")
        if altitude not in ("gt", "dead-reckoning"):
            raise ConfigError(f"orb-vo altitude must be gt or dead-reckoning, not {altitude!r}")
        if altitude == "gt" and self.flight.gt is None:
            raise InputError(f"flight {self.flight.name} has no gt.tum: use altitude: dead-reckoning")
        if stream == "auto":
            stream = "vo" if self.flight.vo_frames else "frames"
        self.frames = self.flight.vo_frames if stream == "vo" else self.flight.frames
        if max_frames:
            self.frames = self.frames[:max_frames]
        if len(self.frames) < 2:
            raise InputError(f"flight {self.flight.name}: orb-vo needs at least 2 frames")
        self.method, self.altitude = method, altitude
        self.n_features, self.ratio, self.ransac_px = int(n_features), float(ratio), float(ransac_px)
        self.min_inliers, self.good_inliers, self.failure_inflation = int(min_inliers), int(good_inliers), float(failure_inflation)
        self.alpha, self.beta_p, self.beta_R_deg = tuple(alpha), float(beta_p), float(beta_R_deg)
        if initial_pose is None:
            if self.flight.gt is None:
                raise InputError(f"flight {self.flight.name}: no gt.tum, give initial_pose")
            initial_pose = self._gt_pose(self.frames[0].t)
        self.first_pose = np.asarray(initial_pose, dtype=float)
        self.stats: dict = {}

    def _gt_pose(self, t: float) -> np.ndarray:
        gt = self.flight.gt
        T, inside = lie.interpolate_poses(gt.timestamps, gt.poses, np.array([t]))
        if not inside[0]:
            raise InputError(f"frame time {t} outside the flight's gt.tum")
        return T[0]

    # ------------------------------------------------------------------ geometry
    def _features(self, rgb: np.ndarray):
        import cv2

        orb = cv2.ORB_create(nfeatures=self.n_features)
        gray = _gray(rgb)
        kp, desc = orb.detectAndCompute(gray, None)
        if desc is None or len(kp) < 8:
            return np.zeros((0, 2)), None
        uv = np.float32([k.pt for k in kp]).reshape(-1, 1, 2)
        # ORB corners sit on pyramid pixels; sub-pixel refinement matters for the small
        # inter-frame parallax of a nadir camera at altitude
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.01)
        uv = cv2.cornerSubPix(gray, uv, (3, 3), (-1, -1), crit).astype(np.float64)
        cam = self.flight.camera
        xy = cv2.undistortPoints(uv, cam.K, np.asarray(cam.dist, dtype=float)).reshape(-1, 2)
        return xy, desc

    def _match(self, d1, d2) -> np.ndarray:
        import cv2

        if d1 is None or d2 is None:
            return np.zeros((0, 2), dtype=int)
        bf = cv2.BFMatcher(cv2.NORM_HAMMING)
        pairs = bf.knnMatch(d1, d2, k=2)
        good = [(m.queryIdx, m.trainIdx) for mn in pairs if len(mn) == 2
                for m, n in [mn] if m.distance < self.ratio * n.distance]
        return np.asarray(good, dtype=int).reshape(-1, 2)

    def _relative_camera_motion(self, x1, x2, n_expected, d_plane):
        """(T_c2_c1 metric, inliers) or (None, inliers)."""
        if len(x1) < self.min_inliers:
            return None, 0
        if self.method != "auto":
            return self._motion(self.method, x1, x2, n_expected, d_plane)
        # ORB-SLAM's model choice: the homography unless the essential matrix explains
        # clearly more matches (a non-planar scene); E is degenerate on a plane
        H = self._motion("homography", x1, x2, n_expected, d_plane)
        E = self._motion("essential", x1, x2, n_expected, d_plane)
        if H[0] is not None and (E[0] is None or H[1] >= 0.8 * E[1]):
            self._chosen["homography"] += 1
            return H
        self._chosen["essential"] += 1
        return E

    def _motion(self, method, x1, x2, n_expected, d_plane):
        import cv2

        try:
            return self._motion_unguarded(method, x1, x2, n_expected, d_plane)
        except cv2.error:
            # OpenCV's minimal solvers assert on degenerate samples (e.g. solvePoly in
            # the five-point solver on near-collinear matches): a failed frame pair
            return None, 0

    def _motion_unguarded(self, method, x1, x2, n_expected, d_plane):
        import cv2

        f = float(self.flight.camera.K[0, 0])
        thr = self.ransac_px / f
        if method == "homography":
            H, mask = cv2.findHomography(x1, x2, cv2.RANSAC, thr, maxIters=2000, confidence=0.999)
            if H is None:
                return None, 0
            inl = int(mask.sum())
            if inl < self.min_inliers:
                return None, inl
            n_sol, Rs, ts, ns = cv2.decomposeHomographyMat(H, np.eye(3))
            m = mask.ravel().astype(bool)
            keep = cv2.filterHomographyDecompByVisibleRefpoints(
                Rs, ns, x1[m].reshape(-1, 1, 2).astype(np.float32), x2[m].reshape(-1, 1, 2).astype(np.float32))
            cand = list(range(n_sol)) if keep is None else keep.ravel().tolist()
            if not cand:  # no decomposition keeps the inliers in front of both cameras
                return None, inl
            best = max(cand, key=lambda i: float(ns[i].ravel() @ n_expected))
            R, t = Rs[best], ts[best].ravel()
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, t * d_plane
            return T, inl
        E, mask = cv2.findEssentialMat(x1, x2, np.eye(3), cv2.RANSAC, 0.999, thr)
        if E is None or E.shape != (3, 3):
            return None, 0
        inl, R, t, mask2 = cv2.recoverPose(E, x1, x2, np.eye(3), mask=mask)
        if inl < self.min_inliers:
            return None, int(inl)
        m = mask2.ravel() > 0
        P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
        P2 = np.hstack([R, t.reshape(3, 1)])
        X = cv2.triangulatePoints(P1, P2, x1[m].T, x2[m].T)
        X = (X[:3] / X[3]).T
        d_unit = float(np.median(X @ n_expected))
        if not d_unit > 0:
            return None, int(inl)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t.ravel() * (d_plane / d_unit)
        return T, int(inl)

    def _plane_distance(self, T_world_camera: np.ndarray) -> float:
        E, N, U = T_world_camera[:3, 3]
        ground = float(np.asarray(self.site.lift(np.array([E]), np.array([N]))).reshape(-1)[-1])
        if not math.isfinite(ground):
            raise InputError(f"camera at E={E:.1f} N={N:.1f} is outside the site's DEM (orb-vo needs it for the scale)")
        return float(U - ground)

    # ------------------------------------------------------------------ main loop
    def steps(self) -> list[OdometryStep]:
        from tqdm import tqdm

        cam = self.flight.camera
        out: list[OdometryStep] = []
        T_wb = self.first_pose.copy()
        prev = self._features(self.flight.read_image(self.frames[0]))
        failures, inliers = 0, []
        self._chosen = {"homography": 0, "essential": 0}
        last_inc, last_cov = np.eye(4), np.diag([math.radians(self.beta_R_deg) ** 2] * 3 + [self.beta_p**2] * 3)
        for i in tqdm(range(1, len(self.frames)), desc="orb-vo", unit="frame", mininterval=2.0, disable=len(self.frames) < 200):
            f1, f2 = self.frames[i - 1], self.frames[i]
            cur = self._features(self.flight.read_image(f2))
            T_b1_c1 = cam.T_body_camera(f1.gimbal_rpy_deg)
            T_b2_c2 = cam.T_body_camera(f2.gimbal_rpy_deg)
            T_wb_alt = self._gt_pose(f1.t) if self.altitude == "gt" else T_wb
            T_wc1 = T_wb_alt @ T_b1_c1
            d_plane = self._plane_distance(T_wc1)
            n_expected = T_wc1[:3, :3].T @ np.array([0.0, 0.0, -1.0])  # world down, in camera 1
            pairs = self._match(prev[1], cur[1])
            T_c2_c1, n_inl = (None, 0)
            if len(pairs) >= self.min_inliers and d_plane > 0:
                T_c2_c1, n_inl = self._relative_camera_motion(prev[0][pairs[:, 0]], cur[0][pairs[:, 1]], n_expected, d_plane)
            if T_c2_c1 is None:
                failures += 1
                inc, cov = last_inc, last_cov * self.failure_inflation
            else:
                inc = lie.orthonormalize(T_b1_c1 @ lie.inv_T(T_c2_c1) @ lie.inv_T(T_b2_c2))
                sp, sr = increment_sigmas(inc, self.alpha, self.beta_p, self.beta_R_deg)
                q2 = max(1.0, self.good_inliers / max(n_inl, 1))
                cov = np.diag([sr**2] * 3 + [sp**2] * 3) * q2
                last_inc, last_cov = inc, cov
                inliers.append(n_inl)
            out.append(OdometryStep(float(f1.t), float(f2.t), inc, cov))
            T_wb = T_wb @ inc
            prev = cur
        self.stats = {"frames": len(self.frames), "failures": failures,
                      "inliers_median": float(np.median(inliers)) if inliers else 0.0, "method": self.method, "chosen": dict(self._chosen),
                      "altitude": self.altitude}
        if failures:
            log.warning("orb-vo: %d of %d frame pairs failed (constant-velocity fallback)", failures, len(self.frames) - 1)
        return out
