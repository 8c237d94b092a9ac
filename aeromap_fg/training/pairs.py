"""Synthetic (UAV view, north-up map tile) pairs with known scale and yaw, from orthophotos.

A pair is made from one orthophoto *layout* seen in two *appearances* (two NAIP years, or
two renderings of a procedural world): the map tile is a north-up square of ground side
``tile_size_m`` from appearance A, centred at a coarse prior; the UAV view is a pinhole
image from appearance B of a sampled flight state (altitude, horizontal FOV, heading,
small roll/pitch) whose nadir footprint has ground side ``scale * tile_size_m`` around
the true position.  Labels follow the adapter contract (docs in
``aeromap_fg.frontend.adapters.base``): ``site.tile(center, tile_size_m, px, yaw_rad=yaw,
scale=scale)`` covers the UAV image, same orientation; yaw = heading of the image top,
clockwise from north.  numpy + OpenCV only, so the benchmark and the tests can use it
without torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from aeromap_fg.errors import InputError


@dataclass
class Orthophoto:
    """One layout in several co-registered appearances, on a north-up grid of ``gsd_m``.

    Ground coordinates inside an orthophoto: x east, y north, metres, with pixel (row i,
    col j) centred at x = (j + 0.5) * gsd, y = (H - i - 0.5) * gsd.
    """

    name: str
    appearances: list[np.ndarray]  # each (H, W, 3) uint8 RGB, same grid
    labels: list[str]
    gsd_m: float
    pyramids: list[list[np.ndarray]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        shapes = {a.shape for a in self.appearances}
        if len(shapes) != 1 or len(self.appearances) < 1:
            raise InputError(f"{self.name}: appearances must share one (H, W, 3) shape, got {shapes}")
        if not self.pyramids:
            # pre-filtered levels so a view sampled coarser than the grid does not alias
            self.pyramids = [[a] + _pyramid(a, 3) for a in self.appearances]

    @property
    def extent_m(self) -> tuple[float, float]:
        h, w = self.appearances[0].shape[:2]
        return w * self.gsd_m, h * self.gsd_m

    def crop(self, x0_m: float, x1_m: float, name: str | None = None) -> "Orthophoto":
        """Columns covering ground x in [x0_m, x1_m) (for a spatial train/validation split)."""
        j0, j1 = int(round(x0_m / self.gsd_m)), int(round(x1_m / self.gsd_m))
        return Orthophoto(name or f"{self.name}[{x0_m:.0f}:{x1_m:.0f}m]", [a[:, j0:j1].copy() for a in self.appearances], list(self.labels), self.gsd_m)

    def dihedral(self, k: int) -> "Orthophoto":
        """The layout rotated by k*90 deg (k in 0..3) and mirrored for k >= 4: a new, equally valid world."""
        def t(a: np.ndarray) -> np.ndarray:
            a = np.rot90(a, k % 4)
            return np.ascontiguousarray(a[:, ::-1] if k >= 4 else a)
        return Orthophoto(f"{self.name}/d{k}", [t(a) for a in self.appearances], list(self.labels), self.gsd_m)


def _pyramid(img: np.ndarray, levels: int) -> list[np.ndarray]:
    out, cur = [], img
    for _ in range(levels):
        cur = cv2.pyrDown(cur)
        out.append(cur)
    return out


def load_naip_years(folder: str | Path) -> Orthophoto:
    """The NAIP quarter-quad years in ``folder`` (GeoTIFFs, RGBN) as one Orthophoto (RGB).

    The years are on the same 5 m grid up to < 1 px (their bounds differ by 1-3 m), which
    is below what the adapter resolves, so they are used as co-registered.
    """
    import rasterio

    paths = sorted(Path(folder).glob("*.tif"))
    if not paths:
        raise InputError(f"no GeoTIFFs in {folder}")
    images, labels, gsds = [], [], set()
    for p in paths:
        with rasterio.open(p) as ds:
            arr = ds.read([1, 2, 3])
            gsds.add(round(float(ds.res[0]), 3))
        images.append(np.ascontiguousarray(arr.transpose(1, 2, 0)))
        labels.append(p.stem.rsplit("_", 1)[-1][:4])
    h = min(a.shape[0] for a in images)
    w = min(a.shape[1] for a in images)
    # 2009 has one extra row at the top (its bounds start 2 m higher): crop to the common size
    images = [a[a.shape[0] - h :, :w] for a in images]
    if len(gsds) != 1:
        raise InputError(f"{folder}: years have different resolutions {gsds}")
    return Orthophoto(Path(folder).name, images, labels, gsds.pop())


@dataclass
class PairSpec:
    """How pairs are sampled.  Ranges are (low, high); scale and tile size are log-uniform."""

    px: int = 128  # side of both rendered images
    tile_size_m: tuple[float, float] = (300.0, 900.0)  # ground side of the north-up map tile, m
    scale: tuple[float, float] = (0.5, 2.0)  # UAV footprint / tile side (the adapter's scale)
    hfov_deg: tuple[float, float] = (50.0, 90.0)  # camera horizontal field of view
    max_tilt_deg: float = 8.0  # roll and pitch each uniform in +-this
    prior_offset_frac: float = 0.08  # std of the tile-centre error, as a fraction of the tile side
    cross_appearance_prob: float = 0.85  # else UAV and map from the same year
    photometric: bool = True  # photometric_jitter: channel gains, gamma, contrast, sometimes grey (the map tile at half strength)
    # per-image blur probability and maximum per-pixel noise std (at jitter strength 1; the
    # map tile gets half).  Both default to 0: they wipe out the fine texture that tells the
    # two images' ground resolutions apart, and with them on the training loss of the
    # from-scratch network stayed at chance (docs/experiments.md, "training augmentation").
    blur_prob: float = 0.0
    pixel_noise: float = 0.0
    max_tries: int = 200  # draws until both footprints fit the imagery, then InputError


@dataclass
class Pair:
    uav: np.ndarray  # (px, px, 3) uint8
    tile: np.ndarray  # (px, px, 3) uint8, north-up, ground side tile_size_m
    scale: float
    yaw_rad: float  # in [0, 2 pi)
    tile_size_m: float
    meta: dict


def _ground_to_px(ortho: Orthophoto, level: int) -> np.ndarray:
    """3x3 affine: ground (x east, y north, 1) -> pixel (u, v, 1) of pyramid level ``level``."""
    h = ortho.appearances[0].shape[0]
    f = 2.0**level
    g = ortho.gsd_m
    # level-0 pixel centre (j, i) at x=(j+.5)g, y=(h-i-.5)g; pyrDown halves (centre of 2x2 block)
    a0 = np.array([[1 / g, 0, -0.5], [0, -1 / g, h - 0.5], [0, 0, 1]])
    return np.array([[1 / f, 0, 0.5 / f - 0.5], [0, 1 / f, 0.5 / f - 0.5], [0, 0, 1]]) @ a0


def _level_for(ortho: Orthophoto, metres_per_px: float) -> int:
    lev = int(np.floor(np.log2(max(metres_per_px / ortho.gsd_m, 1.0))))
    return min(lev, len(ortho.pyramids[0]) - 1)


def render_tile(ortho: Orthophoto, appearance: int, center_xy: tuple[float, float], size_m: float, px: int, yaw_rad: float = 0.0) -> np.ndarray:
    """The ``site.tile`` convention on an orthophoto: side ``size_m``, up axis along heading ``yaw_rad``."""
    s = size_m / px
    c = (px - 1) / 2
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    # tile px -> (dx, dy) -> ground
    t2d = np.array([[s, 0, -c * s], [0, -s, c * s], [0, 0, 1]])
    d2g = np.array([[cy, sy, center_xy[0]], [-sy, cy, center_xy[1]], [0, 0, 1]])
    lev = _level_for(ortho, s)
    m = _ground_to_px(ortho, lev) @ d2g @ t2d
    return cv2.warpAffine(ortho.pyramids[appearance][lev], m[:2], (px, px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)


def uav_homography(center_xy: tuple[float, float], footprint_m: float, yaw_rad: float, hfov_rad: float, roll_rad: float, pitch_rad: float, px: int) -> np.ndarray:
    """3x3 homography ground (x, y, 1) -> UAV image px, for a camera whose nadir footprint side is ``footprint_m``.

    Camera (OpenCV axes) above ``center_xy`` at the altitude that gives that footprint
    with ``hfov_rad``; image top along heading ``yaw_rad``; then tilted by pitch (about
    the camera x axis) and roll (about the camera y axis).
    """
    f = (px / 2) / np.tan(hfov_rad / 2)
    h = footprint_m / (2 * np.tan(hfov_rad / 2))
    c = (px - 1) / 2
    k = np.array([[f, 0, c], [0, f, c], [0, 0, 1]])
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    r_wc = np.array([[cy, -sy, 0], [-sy, -cy, 0], [0, 0, -1]]).T  # rows x, y, z -> columns
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    ry = np.array([[cr, 0, sr], [0, 1, 0], [-sr, 0, cr]])
    r_wc = r_wc @ rx @ ry
    t = np.array([[1, 0, -center_xy[0]], [0, 1, -center_xy[1]], [0, 0, -h]])
    return k @ r_wc.T @ t


def render_uav(ortho: Orthophoto, appearance: int, h_ground_to_img: np.ndarray, px: int, footprint_m: float) -> np.ndarray:
    lev = _level_for(ortho, footprint_m / px)
    m = _ground_to_px(ortho, lev) @ np.linalg.inv(h_ground_to_img)
    return cv2.warpPerspective(ortho.pyramids[appearance][lev], m, (px, px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)


def _inside(points: np.ndarray, extent: tuple[float, float]) -> bool:
    return bool(np.all(points[:, 0] >= 0) and np.all(points[:, 0] <= extent[0]) and np.all(points[:, 1] >= 0) and np.all(points[:, 1] <= extent[1]))


def photometric_jitter(rng: np.random.Generator, img: np.ndarray, strength: float = 1.0, blur_prob: float = 0.3, pixel_noise: float = 0.03) -> np.ndarray:
    """Sensor / season / haze differences: channel gains, gamma, contrast, blur, noise, sometimes grey."""
    x = img.astype(np.float32) / 255.0
    x = x * rng.uniform(1 - 0.2 * strength, 1 + 0.2 * strength, 3)
    x = np.clip(x, 0, 1) ** rng.uniform(1 - 0.3 * strength, 1 + 0.3 * strength)
    m = x.mean()
    x = (x - m) * rng.uniform(1 - 0.3 * strength, 1 + 0.3 * strength) + m + rng.normal(0, 0.05 * strength)
    if rng.random() < blur_prob * strength:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.4, 1.2))
    if pixel_noise > 0:
        x = x + rng.normal(0, rng.uniform(0, pixel_noise * strength), x.shape).astype(np.float32)
    if rng.random() < 0.1 * strength:
        x = np.repeat(x.mean(axis=2, keepdims=True), 3, axis=2)
    return (np.clip(x, 0, 1) * 255 + 0.5).astype(np.uint8)


def sample_pair(rng: np.random.Generator, ortho: Orthophoto, spec: PairSpec, appearances: tuple[int, int] | None = None) -> Pair:
    """One random pair from ``ortho``; ``appearances`` = (map, uav) indices, else drawn per ``spec``."""
    n_app = len(ortho.appearances)
    if appearances is None:
        a = int(rng.integers(n_app))
        b = a
        if n_app > 1 and rng.random() < spec.cross_appearance_prob:
            b = int(rng.choice([i for i in range(n_app) if i != a]))
    else:
        a, b = appearances
    extent = ortho.extent_m
    px = spec.px
    corners_px = np.array([[0, 0, 1], [px - 1, 0, 1], [px - 1, px - 1, 1], [0, px - 1, 1]], float).T
    for _ in range(spec.max_tries):
        tile_size = float(np.exp(rng.uniform(*np.log(spec.tile_size_m))))
        scale = float(np.exp(rng.uniform(*np.log(spec.scale))))
        yaw = float(rng.uniform(0, 2 * np.pi))
        hfov = float(np.deg2rad(rng.uniform(*spec.hfov_deg)))
        tilt = np.deg2rad(spec.max_tilt_deg)
        roll, pitch = (float(v) for v in rng.uniform(-tilt, tilt, 2))
        footprint = tile_size * scale
        true_c = rng.uniform(0, 1, 2) * np.array(extent)
        prior_c = true_c + rng.normal(0, spec.prior_offset_frac * tile_size, 2)
        hmg = uav_homography(tuple(true_c), footprint, yaw, hfov, roll, pitch, px)
        uav_corners = np.linalg.inv(hmg) @ corners_px
        uav_corners = (uav_corners[:2] / uav_corners[2]).T
        half = tile_size / 2
        tile_corners = prior_c + np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        if _inside(uav_corners, extent) and _inside(tile_corners, extent):
            break
    else:
        raise InputError(f"{ortho.name}: cannot fit a {spec.tile_size_m} m tile at scale {spec.scale} inside {extent} m")
    tile = render_tile(ortho, a, tuple(prior_c), tile_size, px)
    uav = render_uav(ortho, b, hmg, px, footprint)
    if spec.photometric:
        tile = photometric_jitter(rng, tile, 0.5, spec.blur_prob, spec.pixel_noise)
        uav = photometric_jitter(rng, uav, 1.0, spec.blur_prob, spec.pixel_noise)
    meta = {
        "ortho": ortho.name, "map": ortho.labels[a], "uav": ortho.labels[b], "hfov_deg": float(np.rad2deg(hfov)),
        "roll_deg": float(np.rad2deg(roll)), "pitch_deg": float(np.rad2deg(pitch)),
        "altitude_m": float(footprint / (2 * np.tan(hfov / 2))), "prior_offset_m": (prior_c - true_c).tolist(),
    }
    return Pair(uav, tile, scale, yaw, tile_size, meta)


def sample_batch(rng: np.random.Generator, orthos: list[Orthophoto], weights: list[float] | None, spec: PairSpec, n: int) -> dict[str, np.ndarray]:
    """``n`` pairs as arrays: uav, tile (n, px, px, 3) uint8; scale, yaw (n,) float32."""
    p = None if weights is None else np.asarray(weights, float) / np.sum(weights)
    pairs = [sample_pair(rng, orthos[int(rng.choice(len(orthos), p=p))], spec) for _ in range(n)]
    return {
        "uav": np.stack([q.uav for q in pairs]),
        "tile": np.stack([q.tile for q in pairs]),
        "scale": np.array([q.scale for q in pairs], np.float32),
        "yaw": np.array([q.yaw_rad for q in pairs], np.float32),
    }


def spec_from(config: dict | None) -> PairSpec:
    """PairSpec from a plain mapping (YAML), converting lists to tuples."""
    data = dict(config or {})
    names = {f.name for f in dataclasses.fields(PairSpec)}
    unknown = sorted(set(data) - names)
    if unknown:
        from aeromap_fg.errors import ConfigError

        raise ConfigError(f"pairs: unknown keys {unknown} (allowed: {sorted(names)})")
    return PairSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
