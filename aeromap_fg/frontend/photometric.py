"""Photometric and scale preprocessing of the UAV frame and the map tile before matching.

A low-altitude frame holds detail the map lacks (finer resolution) and is seen in another
light (sun, haze, tone curve). Two pure steps bring the two images closer before a matcher
sees them, each switched by a name:

* **Anti-aliasing** (``antialias``): ``area`` is OpenCV's INTER_AREA box (what the localizer
  always did); ``psf`` first blurs the frame with the Gaussian that gives it, after the resize,
  the map's own blur (``map_psf_sigma_px`` map pixels: the satellite's optics plus its pixel
  box), so detail the map cannot hold is not offered to the matcher.
* **Grey-level normalisation** (``normalise``): ``none``; ``clahe`` (contrast-limited
  adaptive histogram equalisation of each image's lightness, in cells of equal pixels and so
  of equal ground in both images); ``meanstd`` (each image's
  channels to a common mean and spread on its valid pixels); ``histmatch`` (the tile's
  channels mapped onto the frame's histogram, so the frame's features, computed once per
  frame, stay valid for every tile).

Both work on uint8 RGB (H, W, 3) or grey (H, W) images and return a new array of the same kind.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from aeromap_fg.errors import ConfigError

#: names of ``antialias``
ANTIALIAS = ("area", "psf")
#: names of ``normalise``
NORMALISE = ("none", "clahe", "meanstd", "histmatch")

# the spread of a box of one pixel (a pixel integrates its footprint): its variance is 1/12
_BOX_VAR = 1.0 / 12.0


def psf_sigma_px(uav_gsd_m: float, match_gsd_m: float, map_gsd_m: float, map_psf_sigma_px: float) -> float:
    """Gaussian sigma (full-resolution UAV pixels) to blur the frame with before it is
    box-resampled to ``match_gsd_m``, so that its total blur equals the map's:
    ``map_psf_sigma_px`` x ``map_gsd_m`` on the ground (the map's PSF, box included).

    Variances add: target^2 = sigma^2 + uav box + match box; 0 when the frame is already as
    blurred as the map (a frame coarser than the map, or a target of 0)."""
    if not (uav_gsd_m > 0 and match_gsd_m > 0 and map_gsd_m > 0) or map_psf_sigma_px < 0:
        raise ValueError(f"psf_sigma_px: GSDs must be positive and the PSF >= 0, got {uav_gsd_m}, {match_gsd_m}, {map_gsd_m}, {map_psf_sigma_px}")
    target_var = (map_psf_sigma_px * map_gsd_m) ** 2
    var = target_var - _BOX_VAR * (uav_gsd_m**2 + match_gsd_m**2)
    return math.sqrt(var) / uav_gsd_m if var > 0 else 0.0


def resize_for_matching(image: np.ndarray, size: tuple[int, int], antialias: str = "area", sigma_px: float = 0.0) -> np.ndarray:
    """``image`` resampled to ``size`` (width, height) for matching: with ``antialias`` ``psf``
    blurred by ``sigma_px`` (see :func:`psf_sigma_px`) first; downsampling by INTER_AREA,
    upsampling bilinear, as the localizer always did."""
    if antialias not in ANTIALIAS:
        raise ConfigError(f"frontend.antialias must be one of {', '.join(ANTIALIAS)}, got {antialias!r}")
    src = image
    if antialias == "psf" and sigma_px > 0.3:  # below 0.3 px a Gaussian kernel is a no-op
        src = cv2.GaussianBlur(image, (0, 0), sigmaX=float(sigma_px), borderType=cv2.BORDER_REFLECT)
    down = size[0] < image.shape[1]
    return cv2.resize(src, (int(size[0]), int(size[1])), interpolation=cv2.INTER_AREA if down else cv2.INTER_LINEAR)


def _channels(image: np.ndarray) -> list[np.ndarray]:
    return [image] if image.ndim == 2 else [image[..., c] for c in range(image.shape[2])]


def _stack(channels: list[np.ndarray], like: np.ndarray) -> np.ndarray:
    return channels[0] if like.ndim == 2 else np.stack(channels, axis=-1)


def clahe(image: np.ndarray, clip_limit: float = 2.0, cell_px: int = 64) -> np.ndarray:
    """CLAHE on the lightness (L of CIELAB for RGB, the image itself for grey) in cells of
    about ``cell_px`` pixels: local contrast is equalised, colour kept.

    The cells are counted in pixels, not as a fixed grid, so that the frame and the tile (at
    the same matching resolution, the tile several footprints wide) equalise the same
    ground area per cell."""
    h, w = image.shape[:2]
    grid = (max(1, round(w / cell_px)), max(1, round(h / cell_px)))
    op = cv2.createCLAHE(clipLimit=float(clip_limit), tileGridSize=grid)
    if image.ndim == 2:
        return op.apply(np.ascontiguousarray(image, np.uint8))
    lab = cv2.cvtColor(np.ascontiguousarray(image[..., :3], np.uint8), cv2.COLOR_RGB2LAB)
    lab[..., 0] = op.apply(lab[..., 0])
    return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)


def mean_std(image: np.ndarray, valid: np.ndarray | None = None, mean: float = 128.0, std: float = 48.0) -> np.ndarray:
    """Each channel affinely mapped to ``mean`` and ``std`` (8-bit units) measured on the
    ``valid`` pixels (all when None); invalid pixels stay 0."""
    out = []
    for ch in _channels(image):
        v = ch[valid] if valid is not None else ch.ravel()
        if v.size == 0:
            out.append(ch.copy())
            continue
        m, s = float(v.mean()), float(v.std())
        scaled = (ch.astype(np.float32) - m) * (std / max(s, 1.0)) + mean
        res = np.clip(np.rint(scaled), 0, 255).astype(np.uint8)
        if valid is not None:
            res[~valid] = 0
        out.append(res)
    return _stack(out, image)


def histogram_match(source: np.ndarray, reference: np.ndarray, source_valid: np.ndarray | None = None) -> np.ndarray:
    """``source`` with each channel's grey levels mapped monotonically so that its histogram
    (on ``source_valid`` pixels) matches ``reference``'s: the tone curve, haze and colour cast
    of one image carried onto the other. Invalid pixels stay as they were."""
    if source.ndim != reference.ndim:
        raise ValueError(f"histogram_match: {source.ndim}-D source and {reference.ndim}-D reference")
    levels = np.arange(256)
    out = []
    for src, ref in zip(_channels(source), _channels(reference)):
        s = src[source_valid] if source_valid is not None else src.ravel()
        if s.size == 0:
            out.append(src.copy())
            continue
        cdf_s = np.cumsum(np.bincount(s, minlength=256)).astype(np.float64)
        cdf_r = np.cumsum(np.bincount(ref.ravel(), minlength=256)).astype(np.float64)
        cdf_s /= cdf_s[-1]
        cdf_r /= cdf_r[-1]
        lut = np.clip(np.rint(np.interp(cdf_s, cdf_r, levels)), 0, 255).astype(np.uint8)
        res = lut[src]
        if source_valid is not None:
            res[~source_valid] = src[~source_valid]
        out.append(res)
    return _stack(out, source)


def normalise_pair(uav: np.ndarray, tile: np.ndarray, method: str = "none", tile_valid: np.ndarray | None = None,
                   clahe_clip: float = 2.0, clahe_cell_px: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(frame, tile) after the grey-level normalisation ``method`` (see the module docstring);
    ``tile_valid``: the tile's pixels that lie on the map (the rest are 0 and ignored).

    The frame is changed only by per-image methods (``clahe``, ``meanstd``), so it is the
    same array content for every tile of one frame (matchers cache its features)."""
    if method not in NORMALISE:
        raise ConfigError(f"frontend.normalise must be one of {', '.join(NORMALISE)}, got {method!r}")
    if method == "none":
        return uav, tile
    if method == "clahe":
        out = clahe(tile, clahe_clip, clahe_cell_px)
        if tile_valid is not None:
            out[~tile_valid] = 0
        return clahe(uav, clahe_clip, clahe_cell_px), out
    if method == "meanstd":
        return mean_std(uav), mean_std(tile, tile_valid)
    return uav, histogram_match(tile, uav, tile_valid)
