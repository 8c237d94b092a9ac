"""RootSIFT (OpenCV) with Lowe's ratio test and a mutual nearest-neighbour check; no torch."""

from __future__ import annotations

import cv2
import numpy as np

from aeromap_fg.frontend.matchers.base import Matcher, Matches, as_rgb, register_matcher


def _rootsift(gray: np.ndarray, sift: cv2.SIFT) -> tuple[np.ndarray, np.ndarray]:
    keypoints, desc = sift.detectAndCompute(gray, None)
    if desc is None or len(keypoints) == 0:
        return np.zeros((0, 2)), np.zeros((0, 128), np.float32)
    # RootSIFT (Arandjelovic & Zisserman 2012): L1-normalise then square-root, so that the
    # Euclidean distance of the results is the Hellinger kernel of the originals.
    desc = desc / (np.abs(desc).sum(axis=1, keepdims=True) + 1e-7)
    desc = np.sqrt(desc).astype(np.float32)
    points = np.array([kp.pt for kp in keypoints], dtype=np.float64)
    return points, desc


@register_matcher("sift")
class SiftMatcher(Matcher):
    """RootSIFT matches kept when they pass the ratio test both ways and are mutual."""

    name = "sift"
    rotation_invariant = True  # descriptors in the keypoint's dominant orientation

    def __init__(self, max_keypoints: int = 4000, ratio: float = 0.85, contrast_threshold: float = 0.02):
        self.ratio = float(ratio)
        self.sift = cv2.SIFT_create(nfeatures=int(max_keypoints), contrastThreshold=float(contrast_threshold))
        self.bf = cv2.BFMatcher(cv2.NORM_L2)

    def _one_way(self, d0: np.ndarray, d1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Best index in d1 for each row of d0 and the ratio best/second (1 when no second)."""
        knn = self.bf.knnMatch(d0, d1, k=2)
        best = np.full(len(d0), -1, dtype=np.int64)
        ratio = np.ones(len(d0))
        for i, pair in enumerate(knn):
            if not pair:
                continue
            best[i] = pair[0].trainIdx
            if len(pair) > 1:
                ratio[i] = pair[0].distance / max(pair[1].distance, 1e-9)
        return best, ratio

    def match(self, uav_rgb: np.ndarray, tile_rgb: np.ndarray) -> Matches:
        g0 = cv2.cvtColor(as_rgb(uav_rgb), cv2.COLOR_RGB2GRAY)
        g1 = cv2.cvtColor(as_rgb(tile_rgb), cv2.COLOR_RGB2GRAY)
        p0, d0 = _rootsift(g0, self.sift)
        p1, d1 = _rootsift(g1, self.sift)
        if len(p0) < 2 or len(p1) < 2:
            return Matches.empty()
        fwd, r_fwd = self._one_way(d0, d1)
        bwd, r_bwd = self._one_way(d1, d0)
        i0 = np.arange(len(p0))
        ok = fwd >= 0
        ok[ok] = bwd[fwd[ok]] == i0[ok]  # mutual nearest neighbours
        ok &= r_fwd < self.ratio
        ok[ok] &= r_bwd[fwd[ok]] < self.ratio
        i0 = i0[ok]
        i1 = fwd[ok]
        confidence = np.clip(1.0 - r_fwd[ok], 0.0, 1.0)
        return _unique_locations(Matches(p0[i0], p1[i1], confidence))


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
