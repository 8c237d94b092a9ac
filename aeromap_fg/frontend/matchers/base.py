"""Matcher plug-in interface: two RGB images in, pixel correspondences with confidences out."""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from typing import Callable, NamedTuple

import numpy as np

from aeromap_fg.errors import PluginError
from aeromap_fg.plugins import MATCHERS

log = logging.getLogger(__name__)

#: Entry-point group third-party packages use to add matchers (``name = "pkg.module:Class"``).
ENTRY_POINT_GROUP = MATCHERS.group


class Matches(NamedTuple):
    """Correspondences between a UAV image and a map tile, in each image's pixel coordinates."""

    kpts_uav: np.ndarray  # (N, 2) float64, (u, v) = (column, row)
    kpts_tile: np.ndarray  # (N, 2) float64
    confidence: np.ndarray  # (N,) float64 in [0, 1], higher is better

    def __len__(self) -> int:  # NamedTuple len would be 3; the number of matches is meant
        return int(self.kpts_uav.shape[0])

    @staticmethod
    def empty() -> "Matches":
        return Matches(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))

    def subset(self, mask: np.ndarray) -> "Matches":
        return Matches(self.kpts_uav[mask], self.kpts_tile[mask], self.confidence[mask])


class Features(NamedTuple):
    """One image's keypoints and descriptors (a matcher that can match them apart from detection)."""

    points: np.ndarray  # (N, 2) float64, (u, v) pixels (or any 2-D coordinates a caller maps them to)
    descriptors: np.ndarray  # (N, D)
    scores: np.ndarray  # (N,) detection strength, higher is better (caps keep the best)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @staticmethod
    def empty(descriptor_size: int) -> "Features":
        """No features, with descriptors of ``descriptor_size``."""
        return Features(np.zeros((0, 2)), np.zeros((0, descriptor_size), np.float32), np.zeros(0))

    def subset(self, index: np.ndarray) -> "Features":
        """The features at ``index`` (integer indices or a boolean mask)."""
        return Features(self.points[index], self.descriptors[index], self.scores[index])


class Matcher(ABC):
    """Base class: ``match(uav_rgb, tile_rgb) -> Matches`` on (H, W, 3) uint8 images.

    Optional: a matcher whose features of one image do not depend on the other sets
    ``supports_features`` and implements ``features`` and ``match_features``; the localizer
    then computes the map's features once per site (``frontend.map_features``) when the
    matcher is also ``rotation_invariant``."""

    name: str = "matcher"
    #: True when the matches do not depend on how the two images are rotated relative to each
    #: other (the localizer then skips its yaw check: turning the tile would find the same)
    rotation_invariant: bool = False
    #: True when ``features`` / ``match_features`` are implemented (``match`` is then their composition)
    supports_features: bool = False
    descriptor_size: int = 0
    #: what the ``features`` of an image depend on besides the image (names cached map features)
    features_key: str = ""

    @abstractmethod
    def match(self, uav_rgb: np.ndarray, tile_rgb: np.ndarray) -> Matches:
        """Correspondences from the UAV image to the tile."""

    def features(self, rgb: np.ndarray) -> Features:
        """Keypoints and descriptors of one image (``supports_features`` matchers)."""
        raise PluginError(f"matcher {self.name!r} does not compute features apart from matching")

    def match_features(self, uav: Features, tile: Features) -> Matches:
        """Correspondences between two images' ``features`` (``supports_features`` matchers)."""
        raise PluginError(f"matcher {self.name!r} does not match features apart from images")


def as_rgb(image: np.ndarray) -> np.ndarray:
    """(H, W), (H, W, 3) or (H, W, 4) uint8 -> contiguous (H, W, 3) uint8."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise PluginError(f"matchers take uint8 images, got {image.dtype}")
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    elif image.ndim == 3 and image.shape[2] >= 3:
        image = image[:, :, :3]
    else:
        raise PluginError(f"expected an (H, W[, 3|4]) image, got shape {image.shape}")
    return np.ascontiguousarray(image)


def register_matcher(name: str) -> Callable:
    """Decorator registering a matcher class (or factory) under ``name`` (``aeromap_fg.plugins``)."""
    return MATCHERS.register(name)


def available_matchers() -> list[str]:
    """Names of the built-in and entry-point matchers (installed or not)."""
    return MATCHERS.names()


def make_matcher(name: str, **config) -> Matcher:
    """Build a matcher by name; unknown names, bad options and missing optional deps raise PluginError."""
    return MATCHERS.create(name, **config)
