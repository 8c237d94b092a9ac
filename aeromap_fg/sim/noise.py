"""Band-limited random fields (fractal value noise) on a raster grid, fast via cv2.resize."""

from __future__ import annotations

import cv2
import numpy as np


def value_noise(shape: tuple[int, int], cell_px: float, rng: np.random.Generator) -> np.ndarray:
    """Smooth zero-mean, unit-ish variance noise with features about ``cell_px`` pixels wide."""
    h, w = shape
    cell_px = max(float(cell_px), 1.0)
    gh, gw = int(np.ceil(h / cell_px)) + 3, int(np.ceil(w / cell_px)) + 3
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    if cell_px <= 1.0:
        return coarse[:h, :w].copy()
    # bicubic interpolation of a random lattice at a random sub-cell phase, straight to (h, w)
    ox, oy = rng.uniform(0.0, 1.0, size=2)
    M = np.array([[1.0 / cell_px, 0.0, ox + 0.5 / cell_px - 0.5], [0.0, 1.0 / cell_px, oy + 0.5 / cell_px - 0.5]])
    return cv2.warpAffine(coarse, M, (w, h), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)


def fractal_noise(
    shape: tuple[int, int], gsd_m: float, largest_m: float, smallest_m: float, rng: np.random.Generator, persistence: float = 0.55
) -> np.ndarray:
    """Sum of octaves of value noise from ``largest_m`` down to ``smallest_m``, normalised to std 1."""
    out = np.zeros(shape, dtype=np.float32)
    wavelength, amp = float(largest_m), 1.0
    while wavelength >= smallest_m * 0.999:
        out += amp * value_noise(shape, wavelength / gsd_m, rng)
        wavelength *= 0.5
        amp *= persistence
    std = float(out.std())
    return out / std if std > 0 else out
