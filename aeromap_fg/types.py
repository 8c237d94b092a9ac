"""Plain data records passed between stages (front end -> back end -> evaluation).

Conventions used everywhere in the package:

* Poses are 4x4 homogeneous numpy arrays named ``T_a_b``: they map points from frame
  ``b`` into frame ``a`` (``p_a = T_a_b @ p_b``).
* ``world`` is the site's local frame (see ``docs/formats.md``: E, N on the site's
  tangent-plane grid, U = ellipsoidal height).  ``body`` is the UAV body frame
  (x forward, y left, z up); ``camera`` is the OpenCV camera frame (x right, y down,
  z forward).
* Covariances of poses are 6x6 in GTSAM's Pose3 tangent order ``[rx, ry, rz, tx, ty, tz]``
  (rotation first, radians and metres) for a *right* perturbation:
  ``T_true = T_est * Exp(xi)``, ``xi ~ N(0, cov_xi)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np


class Status(str, Enum):
    """Why a frame gave no pose (``status`` of a measurement row; ``ok`` when it did).

    A ``str`` enum: ``Status.OK == "ok"``, so rows read back from a CSV compare equal, and a
    third-party front end may write statuses of its own (readers keep any string).
    """

    OK = "ok"
    PRIOR_OUTSIDE_MAP = "prior_outside_map"  # the prior's footprint is not on the map
    PRIOR_BELOW_GROUND = "prior_below_ground"  # below DEM + min_agl_m, and no covariance whose vertical k-sigma reaches it
    TOO_FEW_MATCHES = "too_few_matches"  # the matcher found fewer than min_matches
    VERIFICATION_FAILED = "verification_failed"  # the optional MAGSAC prefilter refused the matches
    TOO_FEW_MATCHES_AFTER_MASK = "too_few_matches_after_mask"  # the building / vegetation mask left too few
    PNP_FAILED = "pnp_failed"  # RANSAC-PnP found no pose
    TOO_FEW_INLIERS = "too_few_inliers"  # PnP's inliers below min_inliers
    POSE_FAR_FROM_PRIOR = "pose_far_from_prior"  # the pose lies outside the searched region
    UNREADABLE_IMAGE = "unreadable_image"  # the image file is missing, undecodable or truncated (e.g. a JPEG cut in transit)

    def __str__(self) -> str:  # so f-strings and CSV writers give the plain value
        return self.value


@dataclass(frozen=True)
class PoseMeasurement:
    """An absolute body-pose measurement in the world frame (e.g. from map-based PnP)."""

    t_capture: float
    T_world_body: np.ndarray
    cov_xi: np.ndarray
    t_arrival: float | None = None
    status: str = "ok"
    extras: dict = field(default_factory=dict)

    @property
    def arrival(self) -> float:
        """Arrival time, falling back to the capture time when not given."""
        return self.t_capture if self.t_arrival is None else self.t_arrival


@dataclass(frozen=True)
class OdometryStep:
    """A relative body motion ``T_from_to`` between two times with its covariance."""

    t_from: float
    t_to: float
    T_from_to: np.ndarray
    cov_xi: np.ndarray


@dataclass(frozen=True)
class Estimate:
    """A pose estimate at one time, with its (marginal) covariance when known."""

    t: float
    T_world_body: np.ndarray
    cov_xi: np.ndarray | None = None
