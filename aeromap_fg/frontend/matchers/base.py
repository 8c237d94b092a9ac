"""Matcher plug-in interface: two RGB images in, pixel correspondences with confidences out."""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from typing import Callable, NamedTuple

import numpy as np

from aeromap_fg.errors import PluginError
from aeromap_fg.frontend.matchers._cache import LastImageCache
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
    image_size: tuple | None = None  # (W, H) of the image they were detected in (None: not recorded)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @staticmethod
    def empty(descriptor_size: int, image_size: tuple | None = None) -> "Features":
        """No features, with descriptors of ``descriptor_size``."""
        return Features(np.zeros((0, 2)), np.zeros((0, descriptor_size), np.float32), np.zeros(0), image_size)

    def subset(self, index: np.ndarray) -> "Features":
        """The features at ``index`` (integer indices or a boolean mask)."""
        return Features(self.points[index], self.descriptors[index], self.scores[index], self.image_size)

    def strongest(self, n: int) -> "Features":
        """The ``n`` best scored (all when there are fewer)."""
        return self if len(self) <= n else self.subset(np.argsort(-self.scores, kind="stable")[:n])


class Matcher(ABC):
    """Base class: ``match(uav_rgb, tile_rgb) -> Matches`` on (H, W, 3) uint8 images.

    Optional: a matcher whose features of one image do not depend on the other sets
    ``supports_features`` and implements ``features`` and ``match_features`` (and
    ``tile_features`` where the tile has its own budget); the localizer then detects each
    search tile once per frame, screens its (tile, turn) hypotheses with ``screen_matches``,
    and computes the map's features once per site (``frontend.map_features``) when the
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

    def tile_features(self, rgb: np.ndarray) -> Features:
        """``features`` of a map tile (a matcher with a separate tile budget overrides it)."""
        return self.features(rgb)

    @property
    def uav_cache(self) -> LastImageCache:
        """The features of the last few UAV images (a frame and its yaw-check turns, at the
        matching and the screening resolution)."""
        cache = self.__dict__.get("_uav_cache")
        if cache is None:
            cache = self.__dict__["_uav_cache"] = LastImageCache(capacity=16)
        return cache

    @uav_cache.setter
    def uav_cache(self, cache: LastImageCache) -> None:
        # a plug-in matcher written before the cache moved here may still assign its own
        self.__dict__["_uav_cache"] = cache

    def uav_features(self, rgb: np.ndarray, budget: int | None = None) -> Features:
        """``features`` of a UAV image (with ``budget``: its ``strongest_features``), reused while
        the image is among the last few seen."""
        if budget is None:
            return self.uav_cache.get(as_rgb(rgb), self.features)
        if type(self).strongest_features is Matcher.strongest_features:
            # the default cuts the full features: cut the cached ones rather than detect again
            return self.uav_features(rgb).strongest(budget)
        return self.uav_cache.get(as_rgb(rgb), lambda im: self.strongest_features(im, budget), ("strongest", int(budget)))

    def strongest_features(self, rgb: np.ndarray, budget: int, tile: bool = False) -> Features:
        """The ``budget`` strongest ``features`` (``tile``: ``tile_features``) of an image, all that
        ``screen_matches`` reads (a matcher whose detector can stop at the budget overrides it)."""
        return (self.tile_features(rgb) if tile else self.features(rgb)).strongest(budget)

    def similarity(self, d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
        """``d0 @ d1.T`` (a torch matcher overrides it: its one thread beats OpenBLAS's pool
        on a loaded CPU, results/frontend_timing/fast_learned/README.md)."""
        return d0 @ d1.T

    def screen_matches(self, uav: Features, tile: Features, budget: int) -> Matches:
        """A cheap stand-in for ``match_features`` that ranks hypotheses: mutual nearest
        neighbours of the ``budget`` strongest features of each image by descriptor dot
        product (unit descriptors), no learned matching."""
        uav, tile = uav.strongest(budget), tile.strongest(budget)
        if len(uav) < 2 or len(tile) < 2:
            return Matches.empty()
        sim = self.similarity(np.asarray(uav.descriptors, np.float32), np.asarray(tile.descriptors, np.float32))
        fwd, bwd = np.argmax(sim, axis=1), np.argmax(sim, axis=0)
        i0 = np.flatnonzero(bwd[fwd] == np.arange(len(uav)))
        return Matches(uav.points[i0], tile.points[fwd[i0]], np.clip(sim[i0, fwd[i0]].astype(np.float64), 0.0, 1.0))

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
