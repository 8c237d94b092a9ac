"""The site's surface model as a real product is: the simulator's true DSM, degraded.

A lidar or photogrammetric DSM is coarser than the true surface and noisy: here the true
DSM is averaged over ``cell_m`` cells (roof edges and facades blur over a cell), each
cell gets independent Gaussian noise of ``noise_m``, and the result is resampled back
onto the site grid (bilinear), so ``dsm.tif`` shares the site grid but never equals the
truth (``truth/dsm.tif``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

DSM_CELL_M = 1.0  # a typical airborne lidar DSM product
DSM_NOISE_M = 0.3  # vertical noise per cell (lidar: 0.1-0.3 m; photogrammetry: about 1 m)


def degraded_dsm(dsm: np.ndarray, gsd_m: float, rng: np.random.Generator, cell_m: float = DSM_CELL_M,
                 noise_m: float = DSM_NOISE_M) -> np.ndarray:
    """``dsm`` (H, W) averaged over cells of ``cell_m``, plus N(0, noise_m) per cell, back on its own grid (float32)."""
    dsm = np.asarray(dsm, dtype=np.float32)
    H, W = dsm.shape
    k = max(1, int(round(cell_m / gsd_m)))
    hb, wb = math.ceil(H / k), math.ceil(W / k)
    padded = np.pad(dsm, ((0, hb * k - H), (0, wb * k - W)), mode="edge")
    coarse = padded.reshape(hb, k, wb, k).mean(axis=(1, 3))
    coarse = coarse + rng.normal(0.0, noise_m, coarse.shape).astype(np.float32)
    if k == 1:
        return coarse.astype(np.float32)
    # cell centres at (k - 1) / 2 fine pixels: cv2's resize maps centres to centres over the padded extent
    fine = cv2.resize(coarse.astype(np.float32), (wb * k, hb * k), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(fine[:H, :W])
