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

import dataclasses
from collections.abc import Iterator, Mapping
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


@dataclass(slots=True, eq=False)
class FrontendExtras(Mapping):
    """What the front end records about one frame: the measurements CSV's extras columns.

    The fields, in this order, *are* the columns after the 46 core ones (``EXTRA_COLUMNS``;
    meanings in ``docs/formats.md``); None = the frame did not reach that stage (an empty
    cell).  A read-only mapping of the fields that are set, so ``m.extras["n_inliers"]``,
    ``m.extras.get("ms_total")`` and ``"n_vegetation" in m.extras`` read it like the dict
    any other front end may put in ``PoseMeasurement.extras``; a field set under a wrong
    name is an AttributeError (slots).  ``other``: columns no field names (a plug-in's).
    """

    n_raw: int | None = None
    n_masked: int | None = None
    n_inliers: int | None = None
    reproj_rmse_px: float | None = None
    sigma_px: float | None = None
    adapter_scale: float | None = None
    adapter_yaw_deg: float | None = None
    adapter_confidence: float | None = None
    tile_size_m: float | None = None
    tile_px: int | None = None
    match_scale: float | None = None
    lat: float | None = None
    lon: float | None = None
    h: float | None = None
    ms_adapter: float | None = None
    ms_matching: float | None = None
    ms_pnp: float | None = None
    ms_total: float | None = None
    yaw_hypotheses: int | None = None
    yaw_offset_deg: float | None = None
    search_radius_m: float | None = None
    uav_gsd_m: float | None = None
    match_gsd_m: float | None = None
    map_gsd_m: float | None = None
    pnp_threshold_uav_px: float | None = None
    search_mode: str | None = None
    search_tiles: int | None = None
    heading_sigma_deg: float | None = None
    rectification: str | None = None
    footprint_on_map: float | None = None
    n_vegetation: int | None = None
    agl_prior_m: float | None = None
    agl_m: float | None = None
    height_rule: str | None = None
    psf_sigma_px: float | None = None
    other: dict = field(default_factory=dict)

    def update(self, **values: object) -> None:
        """Set fields by name (an unknown name is an AttributeError)."""
        for name, value in values.items():
            if name == "other":
                raise AttributeError("FrontendExtras.update: set .other directly")
            setattr(self, name, value)

    def merge(self, source: "FrontendExtras", exclude: tuple[str, ...] = ()) -> None:
        """Copy every field ``source`` has set, except ``exclude``."""
        for name in EXTRA_COLUMNS:
            value = getattr(source, name)
            if value is not None and name not in exclude:
                setattr(self, name, value)

    @classmethod
    def from_columns(cls, cells: Mapping[str, str]) -> "FrontendExtras":
        """The record of one CSV row's extras cells (``column -> text``): known columns parsed by
        their field's type (empty = None), any others kept in ``other`` (a number where they parse)."""
        out = cls()
        for name, text in cells.items():
            text = text.strip()
            kind = _COLUMN_KINDS.get(name)
            if kind is None:
                out.other[name] = _number_or_text(text)
            elif text:
                setattr(out, name, _PARSE[kind](text))  # ValueError for a malformed number
        return out

    # --- the read-only mapping of the fields that are set ---------------------------------------
    def __getitem__(self, key: str) -> object:
        if key in _COLUMN_KINDS:
            value = getattr(self, key)
            if value is None:
                raise KeyError(key)
            return value
        return self.other[key]

    def __iter__(self) -> Iterator[str]:
        yield from (name for name in EXTRA_COLUMNS if getattr(self, name) is not None)
        yield from self.other

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self.items()) == dict(other.items())


def _number_or_text(text: str) -> object:
    try:
        return float(text) if text else None
    except ValueError:
        return text


def _whole_number(text: str) -> int:
    value = float(text)  # "12" and "12.0" alike (numpy and pandas writers)
    if not value.is_integer():  # also inf and nan
        raise ValueError(f"{text!r} is not a whole number")
    return int(value)


_PARSE = {int: _whole_number, float: float, str: str}
#: The front end's extras columns, in CSV order (the fields of :class:`FrontendExtras`).
EXTRA_COLUMNS: list[str] = [f.name for f in dataclasses.fields(FrontendExtras) if f.name != "other"]
_COLUMN_KINDS: dict[str, type] = {
    f.name: int if f.type.startswith("int") else str if f.type.startswith("str") else float
    for f in dataclasses.fields(FrontendExtras) if f.name != "other"
}


@dataclass(frozen=True)
class PoseMeasurement:
    """An absolute body-pose measurement in the world frame (e.g. from map-based PnP).

    ``extras``: what the front end recorded (:class:`FrontendExtras` from the Localizer and
    from any measurements CSV read back, a plain dict from other front ends in memory); the
    CSV writes them as columns.
    """

    t_capture: float
    T_world_body: np.ndarray
    cov_xi: np.ndarray
    t_arrival: float | None = None
    status: str = "ok"
    extras: Mapping = field(default_factory=dict)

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
