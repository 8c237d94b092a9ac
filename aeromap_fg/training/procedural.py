"""Procedural orthophotos for adapter training: field mosaics, roads, lakes, farmsteads, trees.

Each call makes one *layout* (where fields, roads, lakes and buildings are) and renders it
in several *appearances* ("years": field colours, crop stripes, lake extent, haze), so a
pair drawn from two appearances has the same geometry and a real-looking appearance gap,
as the NAIP years do.  numpy + OpenCV only (no torch), deterministic given the seed.
"""

from __future__ import annotations

import cv2
import numpy as np

# Field colours (RGB): crops at several stages, bare soil, stubble, pasture.
_PALETTE = np.array(
    [
        [92, 120, 60], [120, 140, 70], [150, 160, 90], [170, 150, 100], [140, 110, 80],
        [110, 90, 70], [190, 175, 130], [80, 100, 55], [130, 150, 110], [160, 130, 90],
        [100, 130, 80], [200, 190, 150],
    ],
    dtype=np.float32,
)


def _smooth_noise(rng: np.random.Generator, size: int, scale_px: float) -> np.ndarray:
    """Zero-mean, unit-std band-limited noise field of correlation length ~scale_px."""
    small = max(2, int(size / scale_px))
    field = rng.standard_normal((small, small)).astype(np.float32)
    field = cv2.resize(field, (size, size), interpolation=cv2.INTER_CUBIC)
    field = cv2.GaussianBlur(field, (0, 0), max(0.5, scale_px / 4))
    return (field - field.mean()) / (field.std() + 1e-6)


def _split_fields(rng: np.random.Generator, x0: int, y0: int, x1: int, y1: int, min_side: int, out: list) -> None:
    """Recursive rectangle subdivision: the quarter-section pattern of mid-western farmland."""
    w, h = x1 - x0, y1 - y0
    if (w < 2 * min_side and h < 2 * min_side) or (rng.random() < 0.12 and w < 6 * min_side and h < 6 * min_side):
        out.append((x0, y0, x1, y1))
        return
    if w >= h:
        cut = int(x0 + w * rng.uniform(0.3, 0.7))
        _split_fields(rng, x0, y0, cut, y1, min_side, out)
        _split_fields(rng, cut, y0, x1, y1, min_side, out)
    else:
        cut = int(y0 + h * rng.uniform(0.3, 0.7))
        _split_fields(rng, x0, y0, x1, cut, min_side, out)
        _split_fields(rng, x0, cut, x1, y1, min_side, out)


def procedural_world(seed: int, size: int = 1024, n_appearances: int = 3) -> list[np.ndarray]:
    """One procedural layout rendered in ``n_appearances`` appearances, each (size, size, 3) uint8.

    The layout is drawn on a canvas 1.5x larger and rotated by a random angle so that
    field boundaries are not all aligned with the image axes (unlike NAIP, whose section
    grid is north-aligned: the mix teaches the adapter both cases).
    """
    rng = np.random.default_rng(seed)
    big = int(size * 1.5)
    fields: list[tuple[int, int, int, int]] = []
    _split_fields(rng, 0, 0, big, big, int(rng.uniform(25, 60)), fields)
    field_id = np.zeros((big, big), np.int32)
    for k, (x0, y0, x1, y1) in enumerate(fields):
        field_id[y0:y1, x0:x1] = k
    n_fields = len(fields)
    stripe_angle = rng.choice([0.0, np.pi / 2], size=n_fields) + rng.normal(0, 0.05, n_fields)
    stripe_period = rng.uniform(3, 9, n_fields)

    lake_field = _smooth_noise(rng, big, rng.uniform(80, 200))
    lake_level = rng.uniform(0.8, 1.6)
    road_mask = np.zeros((big, big), np.uint8)
    for x0, y0, x1, y1 in fields:
        if rng.random() < 0.35:
            cv2.line(road_mask, (x0, y0), (x1, y0), 255, int(rng.integers(2, 4)))
        if rng.random() < 0.35:
            cv2.line(road_mask, (x0, y0), (x0, y1), 255, int(rng.integers(2, 4)))
    # a few diagonal / curved roads and a river-like path break the grid
    for _ in range(int(rng.integers(1, 4))):
        pts = np.cumsum(rng.normal(0, 40, (12, 2)), axis=0) + rng.uniform(0, big, 2)
        cv2.polylines(road_mask, [pts.astype(np.int32)], False, 255, int(rng.integers(2, 5)))
    houses = []
    for _ in range(int(rng.integers(30, 90))):
        cx, cy = rng.uniform(0, big, 2)
        for _ in range(int(rng.integers(1, 6))):
            w, h = rng.uniform(3, 9, 2)
            a = rng.uniform(0, 180)
            box = cv2.boxPoints(((cx + rng.normal(0, 8), cy + rng.normal(0, 8)), (w, h), a))
            houses.append(box.astype(np.int32))
    tree_noise = _smooth_noise(rng, big, 6.0)
    tree_cover = _smooth_noise(rng, big, 60.0)

    yy, xx = np.mgrid[0:big, 0:big].astype(np.float32)
    angle = rng.uniform(0, 360)
    rot = cv2.getRotationMatrix2D((big / 2, big / 2), angle, 1.0)
    rot[:, 2] += (size - big) / 2  # crop the centre after rotation

    outs = []
    for app in range(n_appearances):
        arng = np.random.default_rng(seed * 1009 + app + 1)
        colours = _PALETTE[arng.integers(0, len(_PALETTE), n_fields)] * arng.uniform(0.85, 1.15, (n_fields, 1))
        img = colours[field_id]
        # crop rows / tillage stripes, per field
        phase = (xx * np.cos(stripe_angle[field_id]) + yy * np.sin(stripe_angle[field_id])) / stripe_period[field_id]
        stripe_amp = arng.uniform(0, 18, n_fields)[field_id]
        img += (stripe_amp * np.sin(2 * np.pi * phase))[..., None]
        img += (_smooth_noise(arng, big, 20.0) * arng.uniform(4, 12))[..., None]
        # trees: dark green blobs where the cover field is high
        trees = (tree_cover > arng.uniform(0.9, 1.4)) & (tree_noise > 0.2)
        img[trees] = np.array([45, 65, 40], np.float32) * arng.uniform(0.8, 1.2)
        # lakes: extent changes between appearances (wet / dry years)
        water = lake_field > lake_level + arng.normal(0, 0.12)
        water_col = np.array([30, 45, 60], np.float32) * arng.uniform(0.7, 1.4, 3)
        img[water] = water_col
        img[road_mask > 0] = np.array([165, 160, 150], np.float32) * arng.uniform(0.8, 1.1)
        canvas = np.clip(img, 0, 255).astype(np.uint8)
        for box in houses:
            shade = arng.uniform(120, 230)
            cv2.fillPoly(canvas, [box], (int(shade), int(shade * 0.95), int(shade * 0.9)))
        canvas = cv2.warpAffine(canvas, rot, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        # global radiometry (sun, haze, sensor) differs per year
        gain = arng.uniform(0.8, 1.2, 3)
        haze = arng.uniform(0, 25)
        out = canvas.astype(np.float32) * gain + haze
        outs.append(np.clip(out, 0, 255).astype(np.uint8))
    return outs
