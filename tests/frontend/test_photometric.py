"""aeromap_fg.frontend.photometric: PSF matching before the resize and grey-level normalisation."""

import math

import cv2
import numpy as np
import pytest

from aeromap_fg.errors import ConfigError
from aeromap_fg.frontend.photometric import (
    clahe,
    histogram_match,
    mean_std,
    normalise_pair,
    psf_sigma_px,
    resize_for_matching,
)


def test_psf_sigma_adds_variances_to_the_map_blur():
    # 5 cm frame matched at 0.125 m over a 0.5 m map whose blur is 0.65 map px
    s = psf_sigma_px(0.05, 0.125, 0.5, 0.65)
    total_m = math.sqrt((s * 0.05) ** 2 + (0.05**2 + 0.125**2) / 12)
    assert total_m == pytest.approx(0.65 * 0.5, rel=1e-9)
    # a frame already as coarse as the map: no blur; a sharper map target: less blur
    assert psf_sigma_px(0.5, 0.5, 0.5, 0.2) == 0.0
    assert psf_sigma_px(0.05, 0.125, 0.5, 0.4) < s
    with pytest.raises(ValueError):
        psf_sigma_px(0.0, 0.1, 0.5, 0.65)


def _stripes(period_px: int, size: int = 512) -> np.ndarray:
    x = np.arange(size)
    row = (127.5 + 100 * np.sin(2 * np.pi * x / period_px)).astype(np.uint8)
    return np.repeat(row[None, :], size, axis=0)


def test_psf_resize_removes_detail_the_map_cannot_hold():
    # stripes of 0.4 m at 5 cm/px (8 px): under the 0.5 m map's Nyquist, INTER_AREA to 0.125 m
    # keeps them (3.2 px period), the PSF-matched resize removes them
    img = _stripes(8)
    size = (205, 205)
    sigma = psf_sigma_px(0.05, 0.05 * 512 / 205, 0.5, 0.65)
    area = resize_for_matching(img, size, "area")
    psf = resize_for_matching(img, size, "psf", sigma)
    assert area.shape == psf.shape == (205, 205)
    assert area.astype(float).std() > 20
    assert psf.astype(float).std() < 0.1 * area.astype(float).std()
    # coarse structure (4 m stripes) survives
    coarse = resize_for_matching(_stripes(80), size, "psf", sigma)
    assert coarse.astype(float).std() > 50


def test_resize_area_is_the_old_behaviour_and_names_are_checked():
    img = np.random.default_rng(0).integers(0, 255, (100, 160, 3), dtype=np.uint8)
    expected = cv2.resize(img, (80, 50), interpolation=cv2.INTER_AREA)
    assert np.array_equal(resize_for_matching(img, (80, 50), "area"), expected)
    assert np.array_equal(resize_for_matching(img, (80, 50), "psf", 0.0), expected)
    up = resize_for_matching(img, (320, 200), "area")
    assert np.array_equal(up, cv2.resize(img, (320, 200), interpolation=cv2.INTER_LINEAR))
    with pytest.raises(ConfigError):
        resize_for_matching(img, (80, 50), "lanczos")


def test_histogram_match_carries_a_tone_curve_and_keeps_order():
    rng = np.random.default_rng(1)
    ref = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    # the same scene through a hazy, gamma-lifted sensor
    hazy = np.clip(255 * (ref / 255.0) ** (1 / 1.3) * 0.6 + 80, 0, 255).astype(np.uint8)
    out = histogram_match(hazy, ref)
    assert np.abs(out.astype(int) - ref.astype(int)).mean() < 3
    assert np.abs(hazy.astype(int) - ref.astype(int)).mean() > 30
    # monotone: grey-level order is kept in each channel
    for c in range(3):
        order = np.argsort(hazy[..., c].ravel(), kind="stable")
        assert np.all(np.diff(out[..., c].ravel()[order].astype(int)) >= 0)


def test_normalise_pair_keeps_invalid_tile_pixels_and_the_frame_for_per_pair_methods():
    rng = np.random.default_rng(2)
    uav = rng.integers(40, 90, (60, 80, 3), dtype=np.uint8)
    tile = rng.integers(100, 200, (70, 70, 3), dtype=np.uint8)
    valid = np.ones((70, 70), bool)
    valid[:, :20] = False
    tile[~valid] = 0
    for method in ("clahe", "meanstd", "histmatch"):
        u, t = normalise_pair(uav, tile, method, valid)
        assert u.shape == uav.shape and t.shape == tile.shape and t.dtype == np.uint8
        assert not t[~valid].any(), method
    u, t = normalise_pair(uav, tile, "histmatch", valid)
    assert u is uav  # the frame is untouched: its features stay cached across tiles
    assert abs(float(t[valid].mean()) - float(uav.mean())) < 3
    u, t = normalise_pair(uav, tile, "none", valid)
    assert u is uav and t is tile
    with pytest.raises(ConfigError):
        normalise_pair(uav, tile, "equalise")


def test_mean_std_and_clahe_raise_low_contrast():
    rng = np.random.default_rng(3)
    flat = (120 + rng.normal(0, 3, (128, 128))).clip(0, 255).astype(np.uint8)  # sand-like, low texture
    ms = mean_std(flat)
    assert abs(float(ms.mean()) - 128) < 1.5 and abs(float(ms.std()) - 48) < 2
    rgb = np.repeat(flat[..., None], 3, axis=2)
    eq = clahe(rgb, 4.0)
    assert eq.shape == rgb.shape and eq.dtype == np.uint8
    assert eq.astype(float).std() > 2 * rgb.astype(float).std()
    assert clahe(flat, 4.0).shape == flat.shape
