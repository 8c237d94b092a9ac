"""Pose solvers: one registration's matches (UAV pixels <-> map pixels) -> the camera pose.

The last step of every registration is one family, chosen by name (``frontend.pose_solver``;
``aeromap_fg.plugins.POSE_SOLVERS``, third-party ones in the ``aeromap_fg.pose_solvers``
entry-point group).  A solver gets the matches with the inlier tolerance in both pixel
units (:class:`Correspondences`: UAV pixels for PnP, map pixels for a homography, the same
ground distance) and what the site and camera fix (:class:`SolverScene`), and returns a
:class:`SolverOutcome`: a status, a :class:`~aeromap_fg.frontend.pnp.PnPResult` or None, and
how many matches it kept.  Built-ins:

* ``dem-pnp`` (default): matches on OSM buildings / vegetation dropped (or lifted on the
  site's DSM: ``building_lift`` / ``vegetation_lift``), the rest lifted on the DEM,
  RANSAC-PnP + LM (the paper's method);
* ``homography``: the flat-map baseline (relief ignored), ``frontend.baselines.homography_pose``;
* ``footprint-pnp``: the sparse DEM-PnP baseline on the four lifted footprint corners.

Retrieval (``aeromap_fg.baselines.retrieval``) is not a pose solver: it takes no matches
and returns a position-only fix of its own (docs/architecture.md, "front-end methods").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from aeromap_fg.frontend.baselines import footprint_pnp_pose, homography_pose
from aeromap_fg.frontend.lifting import BuildingMask, SurfaceLift, lift_matches
from aeromap_fg.frontend.pnp import PnPResult, PnPSettings, solve_pnp
from aeromap_fg.types import Status


@dataclass(frozen=True)
class Correspondences:
    """One registration's matches as a pose solver gets them (after the valid-tile and prefilter steps)."""

    pixels_uav: np.ndarray  # (N, 2) full-resolution UAV pixels, distorted as the camera took them
    map_uv: np.ndarray  # (N, 2) the matched map pixels (site grid column, row)
    threshold_uav_px: float  # the inlier tolerance in full-resolution UAV pixels (what PnP measures)
    threshold_map_px: float  # the same tolerance in map pixels (what a map homography measures)

    def __len__(self) -> int:
        return len(self.map_uv)


@dataclass(frozen=True)
class SolverScene:
    """What a pose solver may use besides the matches; fixed for one Localizer."""

    site: object  # aeromap_fg.site.Site: DEM lifting, pixel -> ENU
    K: np.ndarray  # 3x3 camera intrinsics
    dist: np.ndarray | None  # OpenCV distortion coefficients (None: a pinhole)
    image_wh: tuple[int, int]  # UAV image width, height (pixels)
    building_mask: BuildingMask | None  # OSM buildings to drop (None: no mask)
    vegetation_mask: BuildingMask | None  # tree crowns to drop (None: no mask)
    dem_median: float  # flat-ground height (m) where a tile has no DEM value
    min_matches: int  # fewer matches left after the masks: no attempt
    pnp: PnPSettings  # solver, RANSAC budget, min inliers, sigma floor; its threshold is replaced per call
    surface: SurfaceLift | None = None  # lift the matches of surface_layers on the DSM instead of dropping them
    surface_layers: tuple[str, ...] = ("buildings",)  # of frontend.lifting.SURFACE_LAYERS


@dataclass(frozen=True)
class SolverOutcome:
    """A pose solver's answer for one registration."""

    status: str  # Status.OK, PNP_FAILED, TOO_FEW_MATCHES_AFTER_MASK or a solver's own
    result: PnPResult | None  # the camera pose and its covariance (None: no pose)
    n_masked: int  # matches the solver used (after its masks, if any)
    n_vegetation: int | None = None  # matches dropped on the vegetation layer (solvers that mask)


def outcome(result: PnPResult | None, n_used: int, n_vegetation: int | None = None) -> SolverOutcome:
    """``ok`` with a pose, ``pnp_failed`` without."""
    return SolverOutcome(Status.OK.value if result is not None else Status.PNP_FAILED.value, result, n_used, n_vegetation)


class PoseSolver(ABC):
    """Base class of the family: ``solve(matches, scene) -> SolverOutcome``."""

    name: str = ""

    @abstractmethod
    def solve(self, matches: Correspondences, scene: SolverScene) -> SolverOutcome:
        """The camera pose from ``matches`` (never raises for a bad registration: a status says why)."""


class DemPnP(PoseSolver):
    """Dense DEM-PnP: mask buildings and vegetation, lift the rest on the DEM, RANSAC-PnP + LM."""

    def solve(self, matches: Correspondences, scene: SolverScene) -> SolverOutcome:
        lifted = lift_matches(scene.site, matches.map_uv, scene.building_mask, scene.vegetation_mask, scene.surface,
                              scene.surface_layers)
        n_kept = int(lifted.keep.sum())
        if n_kept < scene.min_matches:
            return SolverOutcome(Status.TOO_FEW_MATCHES_AFTER_MASK.value, None, n_kept, lifted.n_vegetation)
        result = solve_pnp(matches.pixels_uav[lifted.keep], lifted.points_world, scene.K, scene.dist,
                           replace(scene.pnp, threshold_px=matches.threshold_uav_px))
        return outcome(result, n_kept, lifted.n_vegetation)


class HomographySolver(PoseSolver):
    """The flat-map baseline: one homography to the map plane at the matches' median DEM height."""

    def solve(self, matches: Correspondences, scene: SolverScene) -> SolverOutcome:
        uv = matches.map_uv
        heights = scene.site.lift_pixels(uv[:, 0], uv[:, 1])[:, 2]
        h0 = float(np.nanmedian(heights)) if np.isfinite(heights).any() else scene.dem_median
        result = homography_pose(matches.pixels_uav, uv, scene.site.grid.pixel_to_enu_matrix, h0, scene.K, scene.dist,
                                 matches.threshold_map_px, scene.pnp.min_inliers, scene.pnp.min_sigma_px)
        return outcome(result, len(matches))


class FootprintPnP(PoseSolver):
    """The sparse DEM-PnP baseline: the homography's footprint corners lifted on the DEM, 4-point PnP."""

    def solve(self, matches: Correspondences, scene: SolverScene) -> SolverOutcome:
        result = footprint_pnp_pose(matches.pixels_uav, matches.map_uv, scene.image_wh, scene.site.lift_pixels, scene.K,
                                    scene.dist, matches.threshold_map_px, scene.pnp.min_inliers, scene.pnp.min_sigma_px)
        return outcome(result, len(matches))
