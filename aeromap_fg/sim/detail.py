"""Ground detail finer than the site grid: what a UAV 30-60 m up sees and a 0.5 m map does not.

Real frames at 3-10 cm per pixel hold paving joints, asphalt grain, grass, leaves, sand
ripples, roof gravel, vents and tiles, and vehicles; a 0.3-0.6 m satellite map has only
their average. :class:`GroundDetail` is that detail as a function of the ground point: a
multiplicative modulation of the site's top-down colour per land-cover class, plus vehicles
painted over roads and paved ground. It is procedural (integer-lattice hashes of the point
and a seed, no raster), so it costs no memory at any resolution and is identical wherever
it is evaluated: at the renderer's ray hits for the frames, and on a supersampled grid for
the map (:func:`composite_map`), which then gets the satellite's blur and noise.

Band limit: every noise octave of wavelength L is faded out where the sample's footprint
``fw`` (metres on the ground: range / focal length for a frame pixel, the sample spacing
for the map) exceeds L / 2, so a frame pixel shows the mean of what it cannot resolve
instead of aliased noise; thin lines (joints, cracks) keep their mean darkening.
"""

from __future__ import annotations

import cv2
import numpy as np

from aeromap_fg.sim.config import FineDetailConfig
from aeromap_fg.sim.world import BARE, FIELD, FOREST, GARDEN, GRASS, PAVED, ROAD, ROOF, WATER, World

TREE = 9  # crowns (tree_id >= 0) take precedence over the land cover below them
_M1, _M2, _M3, _M4 = (np.uint32(x) for x in (0x9E3779B1, 0x85EBCA77, 0x2C1B3C6D, 0x297A2D39))
_VEHICLE_CELL_M = 8.0  # one candidate vehicle per cell of the street grid, wholly inside it
_FURNITURE_CELL_M = 2.5  # one candidate vent / skylight per cell on flat roofs
_VEHICLE_COLOURS = np.array([(0.92, 0.92, 0.92), (0.10, 0.10, 0.11), (0.55, 0.56, 0.58), (0.75, 0.76, 0.78),
                             (0.62, 0.10, 0.09), (0.12, 0.22, 0.50), (0.30, 0.32, 0.35), (0.85, 0.82, 0.70)], dtype=np.float32)
_VEHICLE_P = np.array([0.26, 0.18, 0.16, 0.16, 0.07, 0.07, 0.06, 0.04])


def _hash(ix: np.ndarray, iy: np.ndarray, salt: int) -> np.ndarray:
    """uint32 hash of integer lattice points (wrapping arithmetic)."""
    h = (ix.astype(np.int64).astype(np.uint32) * _M1) ^ (iy.astype(np.int64).astype(np.uint32) * _M2) ^ np.uint32(salt & 0xFFFFFFFF)
    h ^= h >> np.uint32(15)
    h *= _M3
    h ^= h >> np.uint32(12)
    h *= _M4
    h ^= h >> np.uint32(15)
    return h


def _u01(h: np.ndarray) -> np.ndarray:
    return (h >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / 16777216.0)


def _noise(x: np.ndarray, y: np.ndarray, salt: int) -> np.ndarray:
    """Value noise in [-1, 1] on the unit lattice (smoothstep interpolation)."""
    fx0, fy0 = np.floor(x), np.floor(y)
    fx, fy = (x - fx0).astype(np.float32), (y - fy0).astype(np.float32)
    ix, iy = fx0.astype(np.int64), fy0.astype(np.int64)
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    a = _u01(_hash(ix, iy, salt))
    b = _u01(_hash(ix + 1, iy, salt))
    c = _u01(_hash(ix, iy + 1, salt))
    d = _u01(_hash(ix + 1, iy + 1, salt))
    top = a + (b - a) * sx
    bot = c + (d - c) * sx
    return (top + (bot - top) * sy) * np.float32(2.0) - np.float32(1.0)


def _fade(wavelength: float, fw: np.ndarray) -> np.ndarray:
    """Octave weight: 1 where the footprint resolves the wavelength (fw <= L/2), 0 at fw >= L."""
    return np.clip(np.float32(wavelength) / np.maximum(fw, np.float32(1e-4)) - np.float32(1.0), 0.0, 1.0)


def _line(d: np.ndarray, width: float, fw: np.ndarray) -> np.ndarray:
    """Coverage (0..1) of a line of ``width`` m at distance ``d`` m, box-filtered over the footprint."""
    w = np.maximum(fw, np.float32(width))
    return np.clip((np.float32(0.5) * (w + np.float32(width)) - d) / w, 0.0, 1.0) * np.float32(width) / w


class GroundDetail:
    """Fine ground detail of one world, deterministic from ``seed`` (see the module docstring)."""

    def __init__(self, world: World, cfg: FineDetailConfig, seed: int, texture_rgb: np.ndarray | None = None) -> None:
        self.world, self.cfg = world, cfg
        ss = np.random.SeedSequence(int(seed) & 0xFFFFFFFFFFFF)
        self.salts = [int(x) for x in ss.generate_state(24)]
        rng = np.random.default_rng(ss)
        self.paving_m = float(rng.uniform(0.3, 0.6))
        self.wind = float(rng.uniform(0, np.pi))  # sand ripple crests across the wind
        self.ripple_m = float(rng.uniform(0.09, 0.16))
        cls = world.landcover.astype(np.uint8).copy()
        cls[world.building_id >= 0] = ROOF
        cls[world.tree_id >= 0] = TREE
        self.cls = cls
        nb = max(len(world.buildings), 1)
        self.gabled = np.array([b.roof == "gabled" for b in world.buildings] + [False] * (nb - len(world.buildings)))
        self.ridge = np.array([b.ridge_angle for b in world.buildings] + [0.0] * (nb - len(world.buildings)), np.float32)
        c, s = np.cos(world.street_angle), np.sin(world.street_angle)
        self.street = (np.float32(c), np.float32(s))
        # vehicles are lit like the ground they stand on: the class's typical brightness
        self.ref_lum = {ROAD: 0.33, PAVED: 0.57}
        if texture_rgb is not None:
            lum = texture_rgb.astype(np.float32).mean(axis=2) / 255.0
            for k in (ROAD, PAVED):
                sel = cls == k
                if sel.sum() > 100:
                    self.ref_lum[k] = float(np.median(lum[sel]))

    # ------------------------------------------------------------------ lookups
    def classes(self, e: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Detail class (land cover, ROOF, TREE) of the cell under each point."""
        w = self.world
        col = np.clip(((e - w.e_min) / w.gsd).astype(np.int64), 0, w.width - 1)
        row = np.clip(((w.n_max - n) / w.gsd).astype(np.int64), 0, w.height - 1)
        return self.cls[row, col], row, col

    def _fbm(self, e, n, fw, octaves, salt_index) -> np.ndarray:
        out = np.zeros(e.shape, np.float32)
        for k, (wavelength, amp) in enumerate(octaves):
            wgt = _fade(wavelength, fw)
            live = wgt > 0
            if not live.any():
                continue
            inv = 1.0 / wavelength
            nz = _noise(e[live] * inv, n[live] * inv, self.salts[(salt_index + 3 * k) % len(self.salts)])
            out[live] += np.float32(amp) * wgt[live] * nz
        return out

    # ------------------------------------------------------------------ shading
    def shade(self, rgb: np.ndarray, e: np.ndarray, n: np.ndarray, fw: np.ndarray | float, epoch: str = "frame") -> np.ndarray:
        """Colour (N, 3) float in [0, 1] of ground points (``e``, ``n``) whose coarse colour is ``rgb``.

        ``fw``: each sample's footprint on the ground (m). ``epoch``: ``frame`` or ``map``
        (the map was taken at another time: only ``map_vehicle_keep`` of the vehicles).
        """
        e = np.asarray(e, np.float64).ravel()
        n = np.asarray(n, np.float64).ravel()
        rgb = np.asarray(rgb, np.float32).reshape(-1, 3)
        fw = np.broadcast_to(np.asarray(fw, np.float32), e.shape).astype(np.float32)
        if e.size == 0:
            return rgb.copy()
        S = np.float32(self.cfg.strength)
        cls, row, col = self.classes(e, n)
        factor = np.ones(e.shape, np.float32)
        tint = np.zeros(e.shape, np.float32)  # green-yellow shift of vegetation
        for k in np.unique(cls):
            sel = np.flatnonzero(cls == k)
            f, t = self._class_pattern(int(k), e[sel], n[sel], fw[sel], row[sel], col[sel])
            factor[sel] = 1.0 + S * f
            if t is not None:
                tint[sel] = S * t
        out = rgb * np.maximum(factor, np.float32(0.15))[:, None]
        if np.any(tint):
            out[:, 0] *= 1.0 + tint
            out[:, 2] *= 1.0 - tint
        if self.cfg.vehicles_per_100m2 > 0:
            self._vehicles(out, e, n, fw, cls, epoch)
        return np.clip(out, 0.0, 1.0)

    def _class_pattern(self, k, e, n, fw, row, col):
        """(modulation f, tint or None): colour *= 1 + f."""
        if k in (GRASS, GARDEN):
            f = self._fbm(e, n, fw, [(0.025, 0.30), (0.08, 0.18), (0.4, 0.10)], 0)
            return f, 0.06 * self._fbm(e, n, fw, [(0.9, 1.0)], 1)
        if k == FIELD:
            return self._fbm(e, n, fw, [(0.03, 0.22), (0.15, 0.12), (1.0, 0.06)], 2), None
        if k in (FOREST, TREE):
            f = self._fbm(e, n, fw, [(0.06, 0.35), (0.25, 0.30), (0.9, 0.15)], 4)
            return f, 0.05 * self._fbm(e, n, fw, [(1.5, 1.0)], 5)
        if k == ROAD:
            f = self._fbm(e, n, fw, [(0.015, 0.10), (0.06, 0.06), (2.0, 0.05)], 6)
            # cracks: zero lines of a noise (|noise| * L/2 ~ metres to the line), in worn patches only
            zero0 = np.zeros_like(fw)
            crack = np.abs(self._fbm(e, n, zero0, [(3.0, 1.0)], 7)) * np.float32(1.5)
            worn = self._fbm(e, n, zero0, [(12.0, 1.0)], 8) > 0.35
            f -= 0.45 * _line(crack, 0.015, fw) * worn
            return f, None
        if k == PAVED:
            c, s = self.street
            a = (e * c + n * s) / self.paving_m
            b = (-e * s + n * c) / self.paving_m
            ia, ib = np.floor(a), np.floor(b)
            da = np.minimum(a - ia, ia + 1 - a) * self.paving_m
            db = np.minimum(b - ib, ib + 1 - b) * self.paving_m
            slab = (_u01(_hash(ia, ib, self.salts[8])) - 0.5) * 0.20 * _fade(self.paving_m, fw)
            joint = np.maximum(_line(da, 0.025, fw), _line(db, 0.025, fw))
            return slab + self._fbm(e, n, fw, [(0.02, 0.06)], 9) - 0.30 * joint, None
        if k == BARE:  # sand: faint ripples and grains, little else (low texture)
            c, s = np.cos(self.wind), np.sin(self.wind)
            phase = (e * c + n * s) / self.ripple_m + 0.8 * self._fbm(e, n, np.zeros_like(fw), [(2.5, 1.0)], 10)
            f = 0.07 * _fade(self.ripple_m, fw) * np.sin(2 * np.pi * phase).astype(np.float32)
            return f + self._fbm(e, n, fw, [(0.01, 0.04), (1.5, 0.04)], 11), None
        if k == WATER:
            return self._fbm(e, n, fw, [(0.08, 0.02), (0.4, 0.03)], 12), None
        if k == ROOF:
            f = self._fbm(e, n, fw, [(0.02, 0.08), (0.2, 0.04)], 13)
            bid = np.clip(self.world.building_id[row, col], 0, len(self.gabled) - 1)
            g = self.gabled[bid]
            if g.any():  # tile rows parallel to the ridge
                ang = self.ridge[bid[g]]
                d = (-e[g] * np.sin(ang) + n[g] * np.cos(ang)) / 0.33
                dist = np.abs(d - np.rint(d)) * 0.33
                f[g] -= 0.35 * _line(dist.astype(np.float32), 0.06, fw[g])
            flat = ~g
            if flat.any():  # vents, skylights, small HVAC boxes: one candidate per cell
                cell = _FURNITURE_CELL_M
                ex, nx = e[flat], n[flat]
                ix, iy = np.floor(ex / cell), np.floor(nx / cell)
                h = _hash(ix, iy, self.salts[14])
                present = _u01(h) < 0.3
                half = 0.12 + 0.23 * _u01(_hash(ix, iy, self.salts[15]))
                cx = ix * cell + 0.35 + (cell - 0.7) * _u01(_hash(ix, iy, self.salts[16]))  # wholly in its cell
                cy = iy * cell + 0.35 + (cell - 0.7) * _u01(_hash(ix, iy, self.salts[17]))
                inside = present & (np.abs(ex - cx) < half) & (np.abs(nx - cy) < half)
                bright = _u01(_hash(ix, iy, self.salts[18])) < 0.5
                ff = f[flat]
                ff[inside] = np.where(bright[inside], 0.45, -0.45)
                f[flat] = ff
            return f, None
        return np.zeros(e.shape, np.float32), None

    def _vehicles(self, out, e, n, fw, cls, epoch) -> None:
        """Paint vehicles (4-5 m x 1.7-1.9 m, windows, a lighter roof) over roads and paved ground."""
        cand = np.flatnonzero((cls == ROAD) | (cls == PAVED))
        if cand.size == 0:
            return
        c, s = self.street
        ec, nc = e[cand], n[cand]
        a = ec * c + nc * s
        b = -ec * s + nc * c
        C = _VEHICLE_CELL_M
        ia, ib = np.floor(a / C), np.floor(b / C)
        p = min(0.9, self.cfg.vehicles_per_100m2 * C * C / 100.0)
        present = _u01(_hash(ia, ib, self.salts[19])) < p
        if epoch == "map":
            present &= _u01(_hash(ia, ib, self.salts[20])) < self.cfg.map_vehicle_keep
        if not present.any():
            return
        sel = np.flatnonzero(present)
        ia, ib, a, b = ia[sel], ib[sel], a[sel], b[sel]
        h = _hash(ia, ib, self.salts[21])
        u1, u2 = _u01(h), _u01(_hash(ia, ib, self.salts[22]))
        # the centre keeps the whole vehicle (half diagonal < 2.7 m) inside its cell
        ca = (ia * C + 2.7 + (C - 5.4) * u1).astype(np.float64)
        cb = (ib * C + 2.7 + (C - 5.4) * u2).astype(np.float64)
        # it stands where a vehicle can: the centre's cell is road or paved
        ce, cn = ca * c - cb * s, ca * s + cb * c
        ok = np.isin(self.classes(ce, cn)[0], (ROAD, PAVED))
        turn = (h & np.uint32(1)).astype(bool)  # along the a or the b streets
        jit = (_u01(_hash(ia, ib, self.salts[23])) - 0.5) * np.float32(0.12)
        ang = np.where(turn, np.float32(np.pi / 2), np.float32(0.0)) + jit
        da, db = a - ca, b - cb
        x = da * np.cos(ang) + db * np.sin(ang)  # along the vehicle
        y = -da * np.sin(ang) + db * np.cos(ang)
        length = 4.0 + 1.0 * u1
        width = 1.7 + 0.2 * u2
        inside = ok & (np.abs(x) < length / 2) & (np.abs(y) < width / 2)
        if not inside.any():
            return
        idx = cand[sel[inside]]
        x, y, length, width = x[inside], y[inside], length[inside], width[inside]
        u3 = _u01(_hash(ia[inside], ib[inside], self.salts[3]))
        colour_idx = np.searchsorted(np.cumsum(_VEHICLE_P) / _VEHICLE_P.sum(), u3)
        body = _VEHICLE_COLOURS[np.clip(colour_idx, 0, len(_VEHICLE_COLOURS) - 1)].copy()
        xr = x / length
        glass = ((xr > 0.12) & (xr < 0.30)) | ((xr > -0.40) & (xr < -0.30))
        roof = (xr >= -0.30) & (xr <= 0.12) & (np.abs(y) < 0.38 * width)
        body[glass] = (0.08, 0.09, 0.11)
        body[roof] *= 1.08
        edge = np.minimum(length / 2 - np.abs(x), width / 2 - np.abs(y))
        body *= (0.75 + 0.25 * np.clip(edge / 0.15, 0, 1))[:, None]  # rounded, darker outline
        ref = np.where(cls[idx] == ROAD, self.ref_lum[ROAD], self.ref_lum[PAVED]).astype(np.float32)
        light = np.clip(out[idx].mean(axis=1) / ref, 0.35, 1.25)  # in a building's shadow: darker
        out[idx] = np.clip(body * light[:, None], 0.0, 1.0)


def composite_map(world: World, texture_rgb: np.ndarray, detail: GroundDetail, cfg: FineDetailConfig, seed: int,
                  strip_rows: int = 48) -> np.ndarray:
    """The satellite map of the fine ground: per map pixel the mean of ``s x s`` samples of the
    detailed ground (coarse colour bilinear from ``texture_rgb``), then the sensor's Gaussian PSF
    and noise. RGB uint8 on the world grid."""
    H, W = world.height, world.width
    s = int(cfg.map_supersample)
    offsets = (np.arange(s, dtype=np.float32) + 0.5) / s - 0.5
    tex = np.ascontiguousarray(texture_rgb.astype(np.float32) / 255.0)
    fw = np.float32(world.gsd / s)
    out = np.empty((H, W, 3), np.float32)
    cols = np.arange(W, dtype=np.float32)
    for r0 in range(0, H, strip_rows):
        r1 = min(H, r0 + strip_rows)
        rows = np.arange(r0, r1, dtype=np.float32)
        acc = np.zeros((r1 - r0, W, 3), np.float32)
        for dy in offsets:
            for dx in offsets:
                u = np.broadcast_to(cols[None, :] + dx, (r1 - r0, W)).astype(np.float32)
                v = np.broadcast_to(rows[:, None] + dy, (r1 - r0, W)).astype(np.float32)
                base = cv2.remap(tex, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                e = world.e_min + (u.astype(np.float64) + 0.5) * world.gsd
                n = world.n_max - (v.astype(np.float64) + 0.5) * world.gsd
                acc += detail.shade(base.reshape(-1, 3), e.ravel(), n.ravel(), fw, epoch="map").reshape(acc.shape)
        out[r0:r1] = acc / np.float32(s * s)
    if cfg.map_psf_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), cfg.map_psf_sigma_px)
    img = out * np.float32(255.0)
    if cfg.map_noise_sigma > 0:
        img += np.random.default_rng(seed).standard_normal(img.shape).astype(np.float32) * np.float32(cfg.map_noise_sigma)
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)
