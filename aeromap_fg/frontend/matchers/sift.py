"""RootSIFT (OpenCV) with Lowe's ratio test and a mutual nearest-neighbour check; no torch."""

from __future__ import annotations

import cv2
import numpy as np

from aeromap_fg.errors import PluginError
from aeromap_fg.frontend.matchers.base import Features, Matcher, Matches, as_rgb, register_matcher


def _detect(sift: cv2.SIFT, gray: np.ndarray, num_threads: int | None):
    """``detectAndCompute`` with OpenCV's (process-wide) thread count set for this call only, so
    that the rest of the process (remap, resize, PnP, ORB-VO) keeps its own setting."""
    if num_threads is None:
        return sift.detectAndCompute(gray, None)
    before = cv2.getNumThreads()
    cv2.setNumThreads(num_threads)
    try:
        return sift.detectAndCompute(gray, None)
    finally:
        cv2.setNumThreads(before)


def _rootsift(gray: np.ndarray, sift: cv2.SIFT, max_keypoints: int | None = None, num_threads: int | None = None) -> Features:
    keypoints, desc = _detect(sift, gray, num_threads)
    if desc is None or len(keypoints) == 0:
        return Features.empty(128)
    if max_keypoints is not None and len(keypoints) > max_keypoints:
        # OpenCV's nfeatures keeps ties with the last response (and orientation copies): a hard cap
        keep = np.argsort([-kp.response for kp in keypoints], kind="stable")[:max_keypoints]
        keypoints, desc = [keypoints[i] for i in keep], desc[keep]
    # RootSIFT (Arandjelovic & Zisserman 2012): L1-normalise then square-root, so that the
    # Euclidean distance of the results is the Hellinger kernel of the originals.
    desc = desc / (np.abs(desc).sum(axis=1, keepdims=True) + 1e-7)
    desc = np.sqrt(desc).astype(np.float32)
    points = np.array([kp.pt for kp in keypoints], dtype=np.float64)
    return Features(points, desc, np.array([kp.response for kp in keypoints], dtype=np.float64))


@register_matcher("sift")
class SiftMatcher(Matcher):
    """RootSIFT matches kept when they pass the ratio test both ways and are mutual."""

    name = "sift"
    rotation_invariant = True  # descriptors in the keypoint's dominant orientation
    supports_features = True
    descriptor_size = 128

    def __init__(self, max_keypoints: int = 4000, ratio: float = 0.85, contrast_threshold: float = 0.02, num_threads: int | None = 1):
        """``num_threads``: OpenCV's threads for the detection, set around each call (None: OpenCV's
        own setting).  One by default: on a loaded machine OpenCV's pool waits for its busiest
        core (measured in results/frontend/real_imagery.md, section 7)."""
        if not (0.0 < ratio <= 1.0) or int(max_keypoints) < 2 or (num_threads is not None and int(num_threads) < 1):
            raise PluginError(f"sift: ratio must be in (0, 1], max_keypoints >= 2 and num_threads >= 1, got {ratio}, "
                              f"{max_keypoints}, {num_threads}")
        self.num_threads = None if num_threads is None else int(num_threads)
        self.ratio = float(ratio)
        self.max_keypoints = int(max_keypoints)
        self.sift = cv2.SIFT_create(nfeatures=self.max_keypoints, contrastThreshold=float(contrast_threshold))
        self.features_key = f"rootsift:{self.max_keypoints}:{float(contrast_threshold)!r}:opencv-{cv2.__version__}"

    def features(self, rgb: np.ndarray) -> Features:
        """RootSIFT keypoints (at most ``max_keypoints``, the strongest) with their responses."""
        return _rootsift(cv2.cvtColor(as_rgb(rgb), cv2.COLOR_RGB2GRAY), self.sift, self.max_keypoints, self.num_threads)

    def match(self, uav_rgb: np.ndarray, tile_rgb: np.ndarray) -> Matches:
        return self.match_features(self.uav_features(uav_rgb), self.features(tile_rgb))

    def match_features(self, uav: Features, tile: Features) -> Matches:
        if len(uav) < 2 or len(tile) < 2:
            return Matches.empty()
        i0, i1, r_fwd = mutual_ratio_matches(uav.descriptors, tile.descriptors, self.ratio)
        confidence = np.clip(1.0 - r_fwd, 0.0, 1.0)
        return _unique_locations(Matches(uav.points[i0], tile.points[i1], confidence))


def _two_nearest(sim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of a similarity matrix of unit vectors: the best column and the ratio of the
    best to the second-best Euclidean distance (||a - b||^2 = 2 - 2 a.b)."""
    rows = np.arange(sim.shape[0])
    best = np.argmax(sim, axis=1)
    s1 = sim[rows, best]
    saved = s1.copy()
    sim[rows, best] = -np.inf  # in place (and restored): a copy of a 4000 x 4000 matrix costs more
    s2 = sim.max(axis=1)
    sim[rows, best] = saved
    d1 = np.sqrt(np.maximum(2.0 - 2.0 * s1, 0.0))
    d2 = np.sqrt(np.maximum(2.0 - 2.0 * s2, 0.0))
    return best, d1 / np.maximum(d2, 1e-9)


def mutual_ratio_matches(d0: np.ndarray, d1: np.ndarray, ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i0, i1, forward ratio) of the mutual nearest neighbours of unit descriptors that pass
    the ratio test both ways, from two matrix products (the brute-force k-NN they replace
    looped over its results in Python)."""
    fwd, r_fwd = _two_nearest(d0 @ d1.T)
    # a second product rather than the transpose: row reductions of a transposed view are
    # strided, and cost more than the product itself
    bwd, r_bwd = _two_nearest(d1 @ d0.T)
    i0 = np.arange(len(d0))
    ok = (bwd[fwd] == i0) & (r_fwd < ratio) & (r_bwd[fwd] < ratio)
    return i0[ok], fwd[ok], r_fwd[ok]


def _unique_locations(m: Matches) -> Matches:
    """Keep one match per UAV location and per tile location (SIFT emits one keypoint per
    dominant orientation at the same spot; duplicates would be double-counted by PnP and
    make its covariance over-confident)."""
    if len(m) == 0:
        return m
    order = np.argsort(-m.confidence, kind="stable")
    keep = np.zeros(len(m), bool)
    _, first_uav = np.unique(np.round(m.kpts_uav[order], 2), axis=0, return_index=True)
    keep_uav = np.zeros(len(m), bool)
    keep_uav[order[first_uav]] = True
    _, first_tile = np.unique(np.round(m.kpts_tile[order], 2), axis=0, return_index=True)
    keep[order[first_tile]] = True
    return m.subset(keep & keep_uav)
