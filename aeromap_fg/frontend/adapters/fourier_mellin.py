"""The ``fourier-mellin`` adapter: training-free scale and rotation by log-polar phase correlation.

Classical Fourier-Mellin registration (Reddy & Chatterji 1996): the magnitude of the
Fourier transform is invariant to translation, and a rotation / scaling of the image
rotates / inversely scales its spectrum, which the log-polar resampling turns into a
translation found by phase correlation.  The magnitude spectrum is point-symmetric, so
rotation is known only modulo 180 deg: both candidates (theta, theta + pi) are rectified,
aligned in translation by a second phase correlation, and scored by normalised
cross-correlation of gradient-magnitude images over their overlap (gradient magnitude is
indifferent to the contrast inversions between seasons and years); the better one wins
and its correlation is the confidence.  The tile is first cropped to the footprint the
prior expects (base.prepare_crops).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from aeromap_fg.errors import ConfigError
from aeromap_fg.frontend.adapters.base import AdapterPrior, AdapterResult, ScaleYawAdapter, prepare_crops, resize_square


def _gray(rgb: np.ndarray, px: int) -> np.ndarray:
    g = cv2.cvtColor(resize_square(rgb, px), cv2.COLOR_RGB2GRAY).astype(np.float32)
    return g


def _grad_mag(gray: np.ndarray) -> np.ndarray:
    g = cv2.GaussianBlur(gray, (0, 0), 1.0)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return cv2.magnitude(gx, gy)


def _highpass(n: int) -> np.ndarray:
    """Reddy-Chatterji emphasis filter on the centred spectrum: suppresses the DC region."""
    f = np.fft.fftshift(np.fft.fftfreq(n)).astype(np.float32)
    x = np.cos(np.pi * f)[:, None] * np.cos(np.pi * f)[None, :]
    return (1 - x) * (2 - x)


def _top_peaks(a: np.ndarray, b: np.ndarray, window: np.ndarray, k: int) -> list[tuple[float, float, float]]:
    """Phase correlation of b against a: the k strongest separated peaks as (dx, dy, height).

    Same sign convention as cv2.phaseCorrelate(a, b) (b is a shifted by (dx, dy)); periodic
    wrap-around gives shifts in [-n/2, n/2); sub-pixel by a 3-point parabola per axis.
    """
    fa = np.fft.fft2(a * window)
    fb = np.fft.fft2(b * window)
    cross = fb * np.conj(fa)
    r = np.real(np.fft.ifft2(cross / (np.abs(cross) + 1e-9)))
    h, w = r.shape
    work = r.copy()
    out = []
    for _ in range(k):
        iy, ix = np.unravel_index(int(np.argmax(work)), work.shape)
        peak = float(r[iy, ix])

        def sub(m1: float, c: float, p1: float) -> float:
            den = m1 - 2 * c + p1
            return 0.0 if abs(den) < 1e-12 else 0.5 * (m1 - p1) / den

        fx = ix + sub(r[iy, (ix - 1) % w], r[iy, ix], r[iy, (ix + 1) % w])
        fy = iy + sub(r[(iy - 1) % h, ix], r[iy, ix], r[(iy + 1) % h, ix])
        out.append((((fx + w / 2) % w) - w / 2, ((fy + h / 2) % h) - h / 2, peak))
        # suppress a neighbourhood (wrapping) before looking for the next peak
        ys = np.arange(iy - 3, iy + 4) % h
        xs = np.arange(ix - 3, ix + 4) % w
        work[np.ix_(ys, xs)] = -np.inf
    return out


def _ncc(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    m = mask > 0.5
    if m.sum() < 0.1 * mask.size:
        return -1.0
    x, y = a[m].astype(np.float64), b[m].astype(np.float64)
    x -= x.mean()
    y -= y.mean()
    d = math.sqrt(float((x * x).sum() * (y * y).sum()))
    return float((x * y).sum() / d) if d > 0 else -1.0


class FourierMellinAdapter(ScaleYawAdapter):
    """Log-polar phase correlation on windowed, high-passed magnitude spectra.

    px: working resolution of both crops; n_angles: log-polar rows over 360 deg;
    spectrum: ``gray`` or ``gradient`` (spectra of gradient-magnitude images, less
    sensitive to seasonal colour changes); use_footprint: crop the tile to the prior's
    expected footprint first; scale_range: estimates outside it (relative to the crops)
    are rejected; peaks: strongest log-polar peaks tried (each with its half-turn twin);
    zooms: centre-crop fractions of the tile crop to try (e.g. (1.0, 0.6) also handles a
    UAV that sees far less ground than the prior footprint, at twice the cost).  The
    default is the full crop only: across years the zoomed hypothesis often wins on
    unrelated content with a scale too small by its factor (cross-year NAIP: it won 53 of
    90 pairs and was right once; without it the scale is within 10 % on 43 % of held-out
    pairs instead of 37 %, and SIFT's registration rises from 60 % to 77 %; see
    ``results/registration/README.md``).
    """

    name = "fourier-mellin"

    def __init__(self, px: int = 256, n_angles: int = 360, spectrum: str = "gray", use_footprint: bool = True, scale_range: tuple[float, float] = (0.33, 3.0), peaks: int = 3, zooms: tuple[float, ...] = (1.0,)) -> None:
        if spectrum not in ("gray", "gradient"):
            raise ConfigError(f"fourier-mellin: spectrum must be 'gray' or 'gradient', got {spectrum!r}")
        if int(px) < 64 or int(n_angles) < 90:
            raise ConfigError("fourier-mellin: px must be >= 64 and n_angles >= 90")
        self.px = int(px)
        self.n_angles = int(n_angles)
        self.spectrum = spectrum
        self.use_footprint = bool(use_footprint)
        self.scale_range = (float(scale_range[0]), float(scale_range[1]))
        if int(peaks) < 1:
            raise ConfigError("fourier-mellin: peaks must be >= 1")
        self.peaks = int(peaks)
        self.zooms = tuple(float(z) for z in zooms)
        if not self.zooms or not all(0.2 <= z <= 1.0 for z in self.zooms):
            raise ConfigError(f"fourier-mellin: zooms must be fractions in [0.2, 1], got {zooms}")
        self._win = cv2.createHanningWindow((self.px, self.px), cv2.CV_32F)
        self._hp = _highpass(self.px)
        self.n_rho = self.px
        self._lp_win = cv2.createHanningWindow((self.n_rho, self.n_angles), cv2.CV_32F)
        # rho = M ln(r) with M = n_rho / ln(max_radius) (cv2.warpPolar, WARP_POLAR_LOG)
        self._m = self.n_rho / math.log(self.px / 2)

    def _logpolar_spectrum(self, img: np.ndarray) -> np.ndarray:
        x = (img - img.mean()) * self._win
        mag = np.abs(np.fft.fftshift(np.fft.fft2(x))).astype(np.float32) * self._hp
        mag = np.log1p(mag)
        c = self.px / 2
        return cv2.warpPolar(mag, (self.n_rho, self.n_angles), (c, c), c, cv2.INTER_LINEAR | cv2.WARP_POLAR_LOG)

    def _rectify(self, tile: np.ndarray, scale: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """The tile crop resampled into the UAV square's geometry (crop scale, yaw) + validity mask.

        UAV px (u, v) -> ground offset (dx right, dy up) of side scale*T -> rotate by the
        heading -> tile px: the site.tile convention with the tile as the map.
        """
        n = self.px
        c = (n - 1) / 2
        cy, sy = math.cos(yaw), math.sin(yaw)
        s = scale  # ground per UAV px in tile px units
        # tile_u = c + s*((u-c) cy - (v-c) sy ... ) ; derived from E = dx cy + dy sy, N = -dx sy + dy cy,
        # dx = (u-c) s, dy = -(v-c) s, tile_u = c + E, tile_v = c - N
        a = np.array([[s * cy, -s * sy], [s * sy, s * cy]])
        t = np.array([c, c]) - a @ np.array([c, c])
        m = np.hstack([a, t[:, None]]).astype(np.float64)
        warped = cv2.warpAffine(tile, m, (n, n), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=float(tile.mean()))
        mask = cv2.warpAffine(np.ones_like(tile), m, (n, n), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return warped, mask

    def _score(self, uav_g: np.ndarray, tile_g: np.ndarray, scale: float, yaw: float) -> tuple[float, tuple[float, float]]:
        warped, mask = self._rectify(tile_g, scale, yaw)
        (dx, dy), _ = cv2.phaseCorrelate(uav_g, warped, self._win)
        shift = np.float32([[1, 0, -dx], [0, 1, -dy]])
        n = self.px
        warped = cv2.warpAffine(warped, shift, (n, n), borderMode=cv2.BORDER_CONSTANT, borderValue=float(warped.mean()))
        mask = cv2.warpAffine(mask, shift, (n, n), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return _ncc(uav_g, warped, mask), (float(dx), float(dy))

    def _estimate(self, uav: np.ndarray, tile: np.ndarray, prior: AdapterPrior) -> AdapterResult:
        crops = prepare_crops(uav, tile, prior, self.use_footprint)
        ug = _gray(crops.uav, self.px)
        ug_e = _grad_mag(ug)
        lp_u = self._logpolar_spectrum(ug_e if self.spectrum == "gradient" else ug)
        cands = []
        n_tile = crops.tile.shape[0]
        for zoom in self.zooms:
            # a tighter centre crop as well: when the UAV sees much less ground than the prior
            # footprint, the full crop's spectrum is dominated by content the UAV never saw
            cpx = max(16, int(round(zoom * n_tile)))
            o = (n_tile - cpx) // 2
            tg = _gray(crops.tile[o : o + cpx, o : o + cpx], self.px)
            tg_e = _grad_mag(tg)
            lp_t = self._logpolar_spectrum(tg_e if self.spectrum == "gradient" else tg)
            for c in self._candidates(lp_u, lp_t, ug_e, tg_e):
                c["zoom"] = cpx / n_tile
                cands.append(c)
        if not cands:
            return AdapterResult(crops.to_contract_scale, prior.heading_rad or 0.0, 0.0, {"reason": "no log-polar peak in scale_range"})
        cands.sort(key=lambda c: -c["ncc"])
        best = cands[0]
        # "ncc": [best, its half-turn twin] (the ambiguity the check resolves)
        twin = next(c["ncc"] for c in cands if c["crop_scale"] == best["crop_scale"] and c["zoom"] == best["zoom"] and c is not best)
        extras = {"crop_scale": best["crop_scale"] * best["zoom"], "ncc": [best["ncc"], twin], "shift_px": best["shift_px"],
                  "lp_peak": best["peak"], "zoom": best["zoom"], "candidates": len(cands)}
        return AdapterResult(best["crop_scale"] * best["zoom"] * crops.to_contract_scale, best["yaw"], max(0.0, best["ncc"]), extras)

    def _candidates(self, lp_u: np.ndarray, lp_t: np.ndarray, ug_e: np.ndarray, tg_e: np.ndarray) -> list[dict]:
        # UAV content looks shrunk by the crop scale s (it covers s times more ground), so
        # its spectrum is stretched by s: rho_uav = rho_tile + M ln s.  A UAV heading psi
        # rotates the ground content by -psi in the image, and the spectrum with it.
        # The strongest peak is not always the true one across seasons: the few strongest
        # (in the allowed scale range) each give two half-turn candidates, all checked by NCC.
        out = []
        for d_rho, d_ang, height in _top_peaks(lp_t, lp_u, self._lp_win, self.peaks):
            crop_scale = math.exp(d_rho / self._m)
            if not self.scale_range[0] <= crop_scale <= self.scale_range[1]:
                continue
            theta = -math.radians(d_ang * 360.0 / self.n_angles)
            for yaw in (theta, theta + math.pi):
                ncc, shift = self._score(ug_e, tg_e, crop_scale, yaw)
                out.append({"ncc": ncc, "yaw": yaw, "crop_scale": crop_scale, "shift_px": shift, "peak": height})
        return out
