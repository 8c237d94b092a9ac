"""A procedural site: bare-earth DEM, roads and land use, buildings with heights, trees, OSM layer.

Everything lives on the site's north-up grid (row 0 = north edge). The true surface is
``dsm = dem + max(building height, tree height)``; buildings have horizontal flat roofs at
``dem(centroid) + height`` or gabled roofs (eaves to ridge) on smaller houses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy import ndimage
from shapely import affinity
from shapely.geometry import Polygon, box

from aeromap_fg.sim.config import SiteConfig
from aeromap_fg.sim.noise import fractal_noise, value_noise

# land-cover classes of the ground raster
GRASS, FIELD, FOREST, ROAD, PAVED, WATER, ROOF, BARE, GARDEN = range(9)
CLASS_NAMES = ["grass", "field", "forest", "road", "paved", "water", "roof", "bare", "garden"]

URBAN, SUBURBAN, RURAL_FIELD, RURAL_FOREST, PARK, SAND = range(6)


@dataclass
class Building:
    polygon: Polygon  # site (E, N)
    height_m: float  # roof top (ridge) above the DEM at the centroid
    roof: str  # "flat" | "gabled"
    eave_height_m: float
    base_m: float  # DEM at the centroid (ellipsoidal)
    colour: int  # roof palette index
    ridge_angle: float  # direction of the ridge (rad, from east, counter-clockwise)


@dataclass
class World:
    """All layers of one simulated site (grid arrays are (H, W), row 0 north)."""

    config: SiteConfig
    width: int
    height: int
    gsd: float
    e_min: float
    n_max: float
    dem: np.ndarray
    building_height: np.ndarray  # absolute roof height above the DEM where a building stands, else 0
    building_id: np.ndarray  # int32, -1 outside buildings
    tree_height: np.ndarray  # canopy height above the DEM
    tree_id: np.ndarray  # int32 crown index (colour variation), -1 none
    landcover: np.ndarray  # uint8 classes above
    field_id: np.ndarray  # int32 crop field index, -1 none
    field_crop: np.ndarray  # crop type per field
    field_angle: np.ndarray  # row direction per field (rad)
    road_marking: np.ndarray  # float32 0..1 coverage of lane markings
    buildings: list[Building]
    osm_footprints: list[Polygon]
    osm_source: list[int]  # index into buildings of each OSM footprint
    noise: dict[str, np.ndarray] = field(default_factory=dict)  # shared texture fields
    roof_detail: np.ndarray | None = None  # float32 brightness factor of roof furniture (1 = plain roof)
    street_angle: float = 0.0  # direction of the street grid (rad, from east, counter-clockwise)

    @property
    def dsm(self) -> np.ndarray:
        return self.dem + np.maximum(self.building_height, self.tree_height)

    def pixel_centres(self) -> tuple[np.ndarray, np.ndarray]:
        e = self.e_min + (np.arange(self.width, dtype=np.float64) + 0.5) * self.gsd
        n = self.n_max - (np.arange(self.height, dtype=np.float64) + 0.5) * self.gsd
        return e, n

    def transform(self):
        from rasterio.transform import Affine

        return Affine(self.gsd, 0.0, self.e_min, 0.0, -self.gsd, self.n_max)


def _rasterize(shapes, world_shape, transform, fill=-1, dtype=np.int32) -> np.ndarray:
    from rasterio.features import rasterize

    shapes = list(shapes)
    if not shapes:
        return np.full(world_shape, fill, dtype=dtype)
    return rasterize(shapes, out_shape=world_shape, transform=transform, fill=fill, dtype=dtype)


def _roof_furniture(buildings: list[Building], per_100m2: float, shape, transform, rng: np.random.Generator) -> np.ndarray:
    """Brightness factors of small boxes on flat roofs, aligned with each building (1 elsewhere)."""
    items = []
    for b in buildings:
        if b.roof != "flat" or per_100m2 <= 0:
            continue
        poly = b.polygon
        n = rng.poisson(per_100m2 * poly.area / 100.0)
        inner = poly.buffer(-0.8)
        x0, y0, x1, y1 = poly.bounds
        angle = math.degrees(b.ridge_angle)
        for _ in range(n):
            for _try in range(6):  # centres inside the roof, by rejection
                c = (rng.uniform(x0, x1), rng.uniform(y0, y1))
                w, h = rng.uniform(1.2, 5.0), rng.uniform(1.0, 3.5)
                item = affinity.rotate(box(c[0] - w / 2, c[1] - h / 2, c[0] + w / 2, c[1] + h / 2), angle, origin=c)
                if inner.contains(item):
                    # dark vents/ducts or bright HVAC housings and skylights
                    items.append((item, float(rng.choice([rng.uniform(0.45, 0.7), rng.uniform(1.25, 1.6)]))))
                    break
    if not items:
        return np.ones(shape, dtype=np.float32)
    return _rasterize(items, shape, transform, fill=1.0, dtype=np.float32)


def _lognormal_clipped(rng, lo, median, hi, sigma=0.55):
    return float(np.clip(median * np.exp(sigma * rng.standard_normal()), lo, hi))


class _Layout:
    """Street grid in coordinates (a, b) rotated by ``angle`` from (E, N)."""

    def __init__(self, angle, a_lines, b_lines, a_width, b_width):
        self.angle = angle
        self.a_lines, self.b_lines = a_lines, b_lines
        self.a_width, self.b_width = a_width, b_width

    def to_ab(self, e, n):
        c, s = np.cos(self.angle), np.sin(self.angle)
        return e * c + n * s, -e * s + n * c

    def poly_to_en(self, poly: Polygon) -> Polygon:
        # (a, b) -> (E, N) is a rotation by +angle
        return affinity.rotate(poly, self.angle, origin=(0, 0), use_radians=True)


def generate_world(cfg: SiteConfig, rng: np.random.Generator) -> World:
    """Build a procedural site from its configuration and a random generator."""
    gsd = float(cfg.gsd_m)
    width = int(round(cfg.size_m[0] / gsd))
    height = int(round(cfg.size_m[1] / gsd))
    e_min = -width * gsd / 2.0
    n_max = height * gsd / 2.0
    shape = (height, width)
    lay_cfg = cfg.layout

    # --- terrain -------------------------------------------------------------------------
    t = cfg.terrain
    relief = fractal_noise(shape, gsd, max(t.wavelength_m, 8 * gsd), max(t.wavelength_m / 16, 4 * gsd), rng, 0.5)
    tilt = rng.normal(size=2) * 0.3
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    relief += (tilt[0] * (xx / width - 0.5) + tilt[1] * (yy / height - 0.5)).astype(np.float32)
    span = float(relief.max() - relief.min()) or 1.0
    dem = (t.base_height_m + t.relief_m * (relief - relief.min()) / span - t.relief_m / 2).astype(np.float32)
    del xx, yy

    # --- street grid and blocks ----------------------------------------------------------
    angle = float(rng.uniform(0, np.pi / 2))
    diag = 0.5 * np.hypot(width * gsd, height * gsd) + 200.0

    def lines():
        pos, out = -diag, []
        while pos < diag:
            out.append(pos)
            pos += rng.uniform(*lay_cfg.block_size_m)
        return np.array(out)

    a_lines, b_lines = lines().astype(np.float32), lines().astype(np.float32)
    a_width = rng.uniform(*lay_cfg.road_width_m, size=a_lines.size).astype(np.float32)
    b_width = rng.uniform(*lay_cfg.road_width_m, size=b_lines.size).astype(np.float32)
    layout = _Layout(angle, a_lines, b_lines, a_width, b_width)
    na, nb = a_lines.size - 1, b_lines.size - 1

    # land use per block from a smooth "urbanness" field sampled at the block centres
    urban_field = value_noise((na, nb), 3.0, rng) + 0.35 * rng.standard_normal((na, nb)).astype(np.float32)
    forest_field = value_noise((na, nb), 2.5, rng)
    order = np.argsort(-urban_field.ravel())
    use = np.full(na * nb, RURAL_FIELD, dtype=np.int8)
    n_urban = int(round(lay_cfg.urban_fraction * use.size))
    n_sub = int(round(lay_cfg.suburban_fraction * use.size))
    use[order[:n_urban]] = URBAN
    use[order[n_urban : n_urban + n_sub]] = SUBURBAN
    rural = np.flatnonzero(use == RURAL_FIELD)
    if rural.size:
        fr = forest_field.ravel()[rural]
        k = int(round(lay_cfg.forest_fraction * rural.size))
        use[rural[np.argsort(-fr)[:k]]] = RURAL_FOREST
    park = (use == URBAN) & (rng.random(use.size) < 0.08)
    use[park] = PARK
    if lay_cfg.sand_fraction > 0:  # drawn only when asked: other presets keep their random stream
        fields_left = np.flatnonzero(use == RURAL_FIELD)
        k = int(round(lay_cfg.sand_fraction * fields_left.size))
        if k:
            use[rng.choice(fields_left, size=k, replace=False)] = SAND
    use = use.reshape(na, nb)

    # roads: every line in built-up areas, every third ("main roads") in the countryside
    built = (use == URBAN) | (use == SUBURBAN) | (use == PARK)
    main_a = (np.arange(a_lines.size) % 3) == 0
    main_b = (np.arange(b_lines.size) % 3) == 0
    # active[i, j]: segment of a-line i along block row j
    act_a = np.zeros((a_lines.size, nb), dtype=bool)
    act_a[:-1] |= built
    act_a[1:] |= built
    act_a |= main_a[:, None]
    act_b = np.zeros((b_lines.size, na), dtype=bool)
    act_b[:-1] |= built.T
    act_b[1:] |= built.T
    act_b |= main_b[:, None]

    e_c = e_min + (np.arange(width, dtype=np.float32) + 0.5) * gsd
    n_c = n_max - (np.arange(height, dtype=np.float32) + 0.5) * gsd
    E, N = np.meshgrid(e_c, n_c)
    A, B = layout.to_ab(E, N)
    del E, N
    ia = np.clip(np.searchsorted(a_lines, A) - 1, 0, na - 1)
    ib = np.clip(np.searchsorted(b_lines, B) - 1, 0, nb - 1)
    da0, da1 = A - a_lines[ia], a_lines[ia + 1] - A
    db0, db1 = B - b_lines[ib], b_lines[ib + 1] - B
    near_a = np.where(da0 < da1, ia, ia + 1)
    dist_a = np.minimum(da0, da1)
    near_b = np.where(db0 < db1, ib, ib + 1)
    dist_b = np.minimum(db0, db1)
    road_a = (dist_a < a_width[near_a] / 2) & act_a[near_a, ib]
    road_b = (dist_b < b_width[near_b] / 2) & act_b[near_b, ia]
    road = road_a | road_b
    # dashed centre lines on the wider roads
    dash_b = (np.mod(B, 9.0) < 3.0) & (a_width[near_a] > 9.0)
    dash_a = (np.mod(A, 9.0) < 3.0) & (b_width[near_b] > 9.0)
    marking = np.where(road_a & dash_b, np.clip(1.0 - dist_a / (0.6 * gsd + 0.1), 0, 1), 0.0)
    marking = np.maximum(marking, np.where(road_b & dash_a, np.clip(1.0 - dist_b / (0.6 * gsd + 0.1), 0, 1), 0.0))
    marking = marking.astype(np.float32)
    block_use = use[ia, ib]
    sidewalk = ~road & (((dist_a < a_width[near_a] / 2 + 2.5) & act_a[near_a, ib]) | ((dist_b < b_width[near_b] / 2 + 2.5) & act_b[near_b, ia]))
    del A, B, da0, da1, db0, db1, near_a, near_b, dist_a, dist_b, dash_a, dash_b

    landcover = np.full(shape, GRASS, dtype=np.uint8)
    landcover[block_use == URBAN] = PAVED
    landcover[block_use == SUBURBAN] = GARDEN
    landcover[block_use == RURAL_FOREST] = FOREST
    landcover[block_use == RURAL_FIELD] = FIELD
    landcover[block_use == PARK] = GRASS
    landcover[block_use == SAND] = BARE
    landcover[sidewalk & ((block_use == URBAN) | (block_use == SUBURBAN) | (block_use == PARK))] = PAVED
    landcover[road] = ROAD

    # --- objects per block -----------------------------------------------------------------
    transform = _affine(gsd, e_min, n_max)
    bounds = box(e_min, n_max - height * gsd, e_min + width * gsd, n_max)
    buildings: list[Building] = []
    trees: list[tuple[float, float, float, float]] = []  # E, N, crown radius, height
    fields: list[tuple[Polygon, int, float]] = []
    paved_yards: list[Polygon] = []
    th_lo, th_hi = lay_cfg.tree_height_m
    dens = lay_cfg.tree_density

    def add_tree_ab(a, b, scale=1.0):
        e, n = _ab_to_en(layout, a, b)
        if shapely.contains_xy(bounds, e, n):
            hgt = rng.uniform(th_lo, th_hi) * scale
            trees.append((e, n, max(1.2, hgt * rng.uniform(0.18, 0.3)), hgt))

    for i in range(na):
        for j in range(nb):
            a0 = a_lines[i] + a_width[i] / 2
            a1 = a_lines[i + 1] - a_width[i + 1] / 2
            b0 = b_lines[j] + b_width[j] / 2
            b1 = b_lines[j + 1] - b_width[j + 1] / 2
            if a1 - a0 < 12 or b1 - b0 < 12:
                continue
            centre = layout.poly_to_en(box(a0, b0, a1, b1))
            if not centre.intersects(bounds):
                continue
            u = use[i, j]
            if u == URBAN:
                _urban_block(rng, layout, (a0 + 2.5, a1 - 2.5, b0 + 2.5, b1 - 2.5), lay_cfg, buildings, add_tree_ab, paved_yards)
            elif u == SUBURBAN:
                _suburban_block(rng, layout, (a0 + 2.5, a1 - 2.5, b0 + 2.5, b1 - 2.5), lay_cfg, buildings, add_tree_ab)
            elif u == PARK:
                for _ in range(int(rng.poisson(dens * (a1 - a0) * (b1 - b0) / 250.0))):
                    add_tree_ab(rng.uniform(a0 + 3, a1 - 3), rng.uniform(b0 + 3, b1 - 3))
            elif u == SAND:
                continue  # open sand: no trees, fields or farmsteads
            elif u == RURAL_FOREST:
                spacing = rng.uniform(4.5, 6.5) / np.sqrt(max(dens, 1e-3))
                aa = np.arange(a0 + 1.5, a1 - 1.5, spacing)
                bb = np.arange(b0 + 1.5, b1 - 1.5, spacing)
                ga, gb = np.meshgrid(aa, bb)
                ga = ga.ravel() + rng.uniform(-0.4, 0.4, ga.size) * spacing
                gb = gb.ravel() + rng.uniform(-0.4, 0.4, gb.size) * spacing
                keep = rng.random(ga.size) < 0.85
                for a, b in zip(ga[keep], gb[keep]):
                    add_tree_ab(a, b)
            else:
                _fields(rng, layout, (a0, a1, b0, b1), fields, add_tree_ab, dens)
                if rng.random() < 0.12:  # a farmstead
                    ca, cb = rng.uniform(a0 + 25, max(a0 + 26, a1 - 25)), rng.uniform(b0 + 25, max(b0 + 26, b1 - 25))
                    for _ in range(rng.integers(1, 4)):
                        la, lb = rng.uniform(10, 30), rng.uniform(8, 16)
                        oa, ob = ca + rng.uniform(-15, 15), cb + rng.uniform(-15, 15)
                        _add_building(rng, layout, box(oa, ob, oa + la, ob + lb), rng.uniform(5, 10), buildings,
                                      gable_p=0.8, colour_pool=(1, 2, 4, 6))

    # clip to the site; drop what falls (mostly) outside
    buildings = _non_overlapping([b for b in buildings if bounds.contains(b.polygon)])


    # --- water: low-lying blobs in the countryside -----------------------------------------
    water = np.zeros(shape, dtype=bool)
    if cfg.layout.water_fraction > 0:
        blob = value_noise(shape, 350.0 / gsd, rng) - 0.8 * (dem - dem.mean()) / max(t.relief_m, 1.0)
        rural_mask = (block_use == RURAL_FIELD) | (block_use == RURAL_FOREST) | (block_use == PARK) | (block_use == SAND)
        cand = blob[rural_mask & ~road]
        if cand.size:
            thr = np.quantile(cand, max(0.0, 1.0 - lay_cfg.water_fraction * blob.size / cand.size))
            water = rural_mask & ~road & (blob > thr)
            water = ndimage.binary_opening(water, iterations=3)
            labels, n_lakes = ndimage.label(water)
            if n_lakes:
                level = np.full(n_lakes, np.inf, dtype=np.float32)
                np.minimum.at(level, labels[water] - 1, dem[water])
                dem = np.where(water, level[np.maximum(labels - 1, 0)], dem).astype(np.float32)
                # lake shores: blend the terrain down to the water over ~10 m (on a 4x coarser grid)
                f = 4
                dist, nearest = ndimage.distance_transform_edt(~water[::f, ::f], return_indices=True)
                lab_near = labels[::f, ::f][nearest[0], nearest[1]]
                del nearest
                dist = np.repeat(np.repeat(dist, f, 0), f, 1)[:height, :width]
                lab_near = np.repeat(np.repeat(lab_near, f, 0), f, 1)[:height, :width]
                w = np.clip(dist * (f * gsd / 10.0), 0, 1).astype(np.float32)
                shore = (lab_near > 0) & (w < 1)
                dem = np.where(shore, w * dem + (1 - w) * level[np.maximum(lab_near - 1, 0)], dem).astype(np.float32)
        landcover[water] = WATER
    buildings = [b for b in buildings if not _touches_mask(b.polygon, water, transform)]
    trees = [tr for tr in trees if not _mask_at(water, transform, tr[0], tr[1])]

    # --- fields ----------------------------------------------------------------------------
    field_id = _rasterize(((p, k) for k, (p, _, _) in enumerate(fields)), shape, transform)
    field_id[landcover != FIELD] = -1
    field_crop = np.array([c for _, c, _ in fields] or [0], dtype=np.int32)
    field_angle = np.array([a for _, _, a in fields] or [0.0], dtype=np.float32)
    yard = _rasterize(((p, 1) for p in paved_yards), shape, transform, fill=0, dtype=np.uint8)
    landcover[(yard > 0) & (landcover == GARDEN)] = PAVED

    # --- buildings: footprints, base heights, roof shapes -----------------------------------
    for b in buildings:
        c = b.polygon.centroid
        b.base_m = float(_sample(dem, transform, c.x, c.y))
    building_id = _rasterize(((b.polygon, k) for k, b in enumerate(buildings)), shape, transform)
    building_height = np.zeros(shape, dtype=np.float32)
    inside = building_id >= 0
    if inside.any():
        ids = building_id[inside]
        base = np.array([b.base_m for b in buildings], dtype=np.float32)
        top = np.array([b.height_m for b in buildings], dtype=np.float32)
        eave = np.array([b.eave_height_m for b in buildings], dtype=np.float32)
        gabled = np.array([b.roof == "gabled" for b in buildings])
        roof_abs = base[ids] + top[ids]
        g_pix = gabled[ids]
        if g_pix.any():
            # gabled: height falls linearly from the ridge line to the eaves
            rows, cols = np.nonzero(inside)
            pe = e_min + (cols[g_pix] + 0.5) * gsd
            pn = n_max - (rows[g_pix] + 0.5) * gsd
            gid = ids[g_pix]
            cx = np.array([b.polygon.centroid.x for b in buildings])[gid]
            cy = np.array([b.polygon.centroid.y for b in buildings])[gid]
            ang = np.array([b.ridge_angle for b in buildings])[gid]
            half = np.array([_half_width(b) for b in buildings])[gid]
            d = np.abs(-(pe - cx) * np.sin(ang) + (pn - cy) * np.cos(ang))
            frac = np.clip(1.0 - d / np.maximum(half, 1e-3), 0.0, 1.0)
            roof_abs[g_pix] = base[gid] + eave[gid] + (top[gid] - eave[gid]) * frac
        building_height[inside] = np.maximum(roof_abs - dem[inside], 0.5)
        landcover[inside] = ROOF

    # --- trees -----------------------------------------------------------------------------
    tree_height, tree_id = _stamp_trees(trees, shape, gsd, e_min, n_max)
    tree_height[inside | road | water] = 0.0
    tree_id[tree_height <= 0] = -1

    # --- OSM: incomplete, slightly wrong copies of the true footprints -----------------------
    osm_cfg = cfg.osm
    n_keep = int(round(osm_cfg.completeness * len(buildings)))
    keep = np.sort(rng.permutation(len(buildings))[:n_keep])
    osm_footprints, osm_source = [], []
    for k in keep:
        p = buildings[k].polygon
        p = affinity.rotate(p, rng.normal(0, osm_cfg.rotation_sigma_deg), origin="centroid")
        p = affinity.translate(p, *rng.normal(0, osm_cfg.offset_sigma_m, 2))
        grown = p.buffer(rng.normal(0, osm_cfg.buffer_sigma_m), join_style=2)
        if not grown.is_empty and grown.geom_type == "Polygon":
            p = grown
        osm_footprints.append(p)
        osm_source.append(int(k))

    noise = {
        "fine": fractal_noise(shape, gsd, 8.0, max(gsd, 0.5), rng, 0.7),
        "mid": fractal_noise(shape, gsd, 64.0, 4.0, rng, 0.6),
        "coarse": fractal_noise(shape, gsd, 512.0, 64.0, rng, 0.6),
    }
    # drawn last, from its own stream, so the layers above do not depend on it
    roof_detail = _roof_furniture(buildings, cfg.layout.roof_detail_per_100m2, shape, transform,
                                  np.random.default_rng(rng.integers(2**63)))
    return World(
        config=cfg, width=width, height=height, gsd=gsd, e_min=e_min, n_max=n_max, dem=dem, roof_detail=roof_detail,
        building_height=building_height, building_id=building_id.astype(np.int32), tree_height=tree_height,
        tree_id=tree_id, landcover=landcover, field_id=field_id, field_crop=field_crop, field_angle=field_angle,
        road_marking=marking, buildings=buildings, osm_footprints=osm_footprints, osm_source=osm_source, noise=noise,
        street_angle=angle,
    )


def vegetation_layer(world: World, completeness: float, rng: np.random.Generator) -> np.ndarray:
    """The site's OSM-like vegetation mask: tree crowns grouped as OSM maps them, some groups missing.

    Crowns that touch (a forest, a tree row, a garden's trees) form one group, the way OSM
    maps a wood or a row as one object; each group is in the layer with probability
    ``completeness``. The mask covers the crowns grown by one cell (OSM outlines are drawn
    around the canopy, not through it).
    """
    canopy = world.tree_height > 0
    if not canopy.any():
        return np.zeros(canopy.shape, dtype=bool)
    grown = ndimage.binary_dilation(canopy, iterations=1)
    labels, n = ndimage.label(grown)
    keep = np.concatenate([[False], rng.random(n) < completeness])
    return keep[labels]


# ----------------------------------------------------------------------------- helpers
def _affine(gsd, e_min, n_max):
    from rasterio.transform import Affine

    return Affine(gsd, 0.0, e_min, 0.0, -gsd, n_max)


def _ab_to_en(layout: _Layout, a, b):
    c, s = np.cos(layout.angle), np.sin(layout.angle)
    return a * c - b * s, a * s + b * c


def _sample(grid, transform, e, n):
    col = int(np.clip((e - transform.c) / transform.a, 0, grid.shape[1] - 1))
    row = int(np.clip((n - transform.f) / transform.e, 0, grid.shape[0] - 1))
    return grid[row, col]


def _mask_at(mask, transform, e, n) -> bool:
    return bool(_sample(mask, transform, e, n))


def _touches_mask(poly: Polygon, mask, transform) -> bool:
    if not mask.any():
        return False
    x0, y0, x1, y1 = poly.bounds
    c0 = int(max(0, (x0 - transform.c) / transform.a))
    c1 = int(min(mask.shape[1], (x1 - transform.c) / transform.a + 1))
    r0 = int(max(0, (y1 - transform.f) / transform.e))
    r1 = int(min(mask.shape[0], (y0 - transform.f) / transform.e + 1))
    return bool(mask[r0:r1, c0:c1].any())


def _non_overlapping(buildings: list[Building]) -> list[Building]:
    """Drop buildings that overlap (or nearly touch) one kept earlier: every roof has one height."""
    from shapely.strtree import STRtree

    if not buildings:
        return buildings
    grown = [b.polygon.buffer(0.6, join_style=2) for b in buildings]
    tree = STRtree(grown)
    kept: list[int] = []
    kept_set: set[int] = set()
    for i, g in enumerate(grown):
        if not any(j in kept_set for j in tree.query(g, predicate="intersects") if j < i):
            kept.append(i)
            kept_set.add(i)
    return [buildings[i] for i in kept]


def _half_width(b: Building) -> float:
    """Half the extent of the footprint across its ridge."""
    p = affinity.rotate(b.polygon, -b.ridge_angle, origin="centroid", use_radians=True)
    x0, y0, x1, y1 = p.bounds
    return (y1 - y0) / 2.0


def _add_building(rng, layout, poly_ab: Polygon, height, out, gable_p=0.0, colour_pool=(0, 1, 2, 3, 4, 5, 6, 7)):
    poly = layout.poly_to_en(poly_ab)
    x0, y0, x1, y1 = poly_ab.bounds
    along_a = (x1 - x0) >= (y1 - y0)
    gabled = rng.random() < gable_p and poly_ab.area < 400
    ridge_angle = layout.angle + (0.0 if along_a else np.pi / 2)
    eave = height * rng.uniform(0.55, 0.7) if gabled else height
    out.append(Building(poly, float(height), "gabled" if gabled else "flat", float(eave), 0.0,
                        int(rng.choice(colour_pool)), float(ridge_angle)))


def _block_rows(rect, split_depth_m: float) -> tuple[bool, list[tuple[float, float]], float, float]:
    """How a block (a0, a1, b0, b1) is cut into lots: along its longer side, in two rows back
    to back when it is deeper than ``split_depth_m``.

    Returns ``(long_a, rows, length_lo, length_hi)``: whether the lots run along a, each
    row's (d0, d1) across the block, and the span the lots are laid along.
    """
    a0, a1, b0, b1 = rect
    long_a = (a1 - a0) >= (b1 - b0)
    depth = (b1 - b0) if long_a else (a1 - a0)
    n = 2 if depth > split_depth_m else 1
    rows = []
    for r in range(n):
        d0 = (b0 if long_a else a0) + r * depth / n
        rows.append((d0, d0 + depth / n))
    length_lo, length_hi = (a0, a1) if long_a else (b0, b1)
    return long_a, rows, length_lo, length_hi


def _urban_block(rng, layout, rect, cfg, buildings, add_tree, yards):
    a0, a1, b0, b1 = rect
    lo, med, hi = cfg.urban_height_m
    long_a, rows, length_lo, length_hi = _block_rows(rect, 36)
    pos = length_lo
    while pos < length_hi - 10:
        wpar = min(rng.uniform(14, 40), length_hi - pos)
        for r, (d0, d1) in enumerate(rows):
            cov = np.sqrt(cfg.building_coverage) * rng.uniform(0.85, 1.1)
            bw, bd = wpar * min(cov, 0.97), (d1 - d0) * min(cov, 0.95)
            # front-aligned: towards the street of this row
            front = d0 if r == 0 else d1 - bd
            p0 = pos + (wpar - bw) / 2
            shape = box(p0, front, p0 + bw, front + bd)
            k = rng.random()
            if k < 0.12 and bw > 18 and bd > 18:  # courtyard
                inner = shape.buffer(-min(bw, bd) * 0.3, join_style=2)
                if not inner.is_empty:
                    shape = shape.difference(inner)
            elif k < 0.35:  # L shape
                cut = box(p0 + bw * rng.uniform(0.4, 0.7), front + bd * rng.uniform(0.4, 0.7), p0 + bw + 1, front + bd + 1)
                shape = shape.difference(cut)
            if not long_a:
                shape = affinity.affine_transform(shape, [0, 1, 1, 0, 0, 0])  # swap a/b
            if shape.geom_type != "Polygon" or shape.area < 20:
                continue
            _add_building(rng, layout, shape, _lognormal_clipped(rng, lo, med, hi), buildings, gable_p=0.05)
        pos += wpar
    # street trees along one side, courtyards paved
    if rng.random() < 0.5:
        for s in np.arange(a0 + 4, a1 - 4, rng.uniform(9, 14)):
            add_tree(s, b0 - 1.5, 0.7)
    yards.append(layout.poly_to_en(box(a0, b0, a1, b1)))


def _suburban_block(rng, layout, rect, cfg, buildings, add_tree):
    lo, hi = cfg.suburban_height_m
    long_a, rows, length_lo, length_hi = _block_rows(rect, 40)
    pos = length_lo
    while pos < length_hi - 12:
        wpar = min(rng.uniform(16, 30), length_hi - pos)
        for r, (d0, d1) in enumerate(rows):
            if rng.random() < 0.08:
                continue  # empty lot
            hw, hd = min(rng.uniform(8, 15), wpar - 4), min(rng.uniform(8, 12), (d1 - d0) - 8)
            if hw < 5 or hd < 5:
                continue
            setback = rng.uniform(3, 8)
            front = d0 + setback if r == 0 else d1 - setback - hd
            p0 = pos + rng.uniform(2, max(2.1, wpar - hw - 2))
            parts = [(box(p0, front, p0 + hw, front + hd), rng.uniform(lo + 2, hi), 0.7)]
            if rng.random() < 0.35:  # garage / shed
                gw, gd = rng.uniform(3, 6), rng.uniform(3, 6)
                g0 = p0 + hw + 0.8 if p0 + hw + gw + 1 < pos + wpar else p0 - gw - 0.8
                parts.append((box(g0, front, g0 + gw, front + gd), rng.uniform(lo, lo + 1.0), 0.0))
            # back garden trees
            back0, back1 = (front + hd + 1, d1 - 1) if r == 0 else (d0 + 1, front - 1)
            for _ in range(rng.poisson(1.6 * cfg.tree_density)):
                if back1 - back0 > 2:
                    t_l = rng.uniform(pos + 1, pos + wpar - 1)
                    t_d = rng.uniform(back0, back1)
                    add_tree(*((t_l, t_d) if long_a else (t_d, t_l)), 0.75)
            for shape, h, gp in parts:
                if not long_a:
                    shape = affinity.affine_transform(shape, [0, 1, 1, 0, 0, 0])
                _add_building(rng, layout, shape, h, buildings, gable_p=gp, colour_pool=(0, 1, 2, 3, 4, 5))
        pos += wpar


def _fields(rng, layout, rect, fields, add_tree, dens):
    a0, a1, b0, b1 = rect
    n = int(rng.integers(1, 5))
    along_a = rng.random() < 0.5
    cuts = np.sort(rng.uniform(0, 1, n - 1))
    edges = np.concatenate([[0.0], cuts, [1.0]])
    for k in range(n):
        if along_a:
            poly = box(a0 + edges[k] * (a1 - a0), b0, a0 + edges[k + 1] * (a1 - a0), b1)
        else:
            poly = box(a0, b0 + edges[k] * (b1 - b0), a1, b0 + edges[k + 1] * (b1 - b0))
        row_angle = layout.angle + (np.pi / 2 if rng.random() < 0.5 else 0.0)
        fields.append((layout.poly_to_en(poly), int(rng.integers(0, 6)), float(row_angle)))
    # a hedgerow along one edge, sometimes
    if rng.random() < 0.35 * dens:
        for s in np.arange(a0 + 2, a1 - 2, rng.uniform(5, 8)):
            add_tree(s, b0 + 1.0, 0.8)


def _stamp_trees(trees, shape, gsd, e_min, n_max):
    """Crowns as ellipsoidal caps over a trunk; max-composited into a canopy height raster."""
    h, w = shape
    height = np.zeros(shape, dtype=np.float32)
    ident = np.full(shape, -1, dtype=np.int32)
    if not trees:
        return height, ident
    arr = np.asarray(trees, dtype=np.float64)
    col = (arr[:, 0] - e_min) / gsd - 0.5
    row = (n_max - arr[:, 1]) / gsd - 0.5
    rad_px = arr[:, 2] / gsd
    flat_h = height.ravel()
    flat_id = ident.ravel()
    r_all = np.ceil(rad_px).astype(int)
    for r_int, sel_all in ((r, np.flatnonzero(r_all == r)) for r in np.unique(r_all)):
        chunk = max(1, 2_000_000 // (2 * r_int + 1) ** 2)
        for c0 in range(0, sel_all.size, chunk):
            sel = sel_all[c0 : c0 + chunk]
            dy, dx = np.mgrid[-r_int : r_int + 1, -r_int : r_int + 1]
            dy, dx = dy.ravel(), dx.ravel()
            rr = np.rint(row[sel])[:, None] + dy[None]
            cc = np.rint(col[sel])[:, None] + dx[None]
            dist = np.hypot(rr - row[sel][:, None], cc - col[sel][:, None]) / rad_px[sel][:, None]
            hh = arr[sel, 3][:, None]
            trunk = 0.35 * hh
            val = trunk + (hh - trunk) * np.sqrt(np.clip(1.0 - dist**2, 0.0, 1.0))
            ok = (dist < 1.0) & (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
            lin = (rr * w + cc)[ok].astype(np.int64)
            v = val[ok].astype(np.float32)
            tid = np.broadcast_to(sel[:, None], ok.shape)[ok]
            # max-composite: sort by height so that the tallest write wins
            order = np.argsort(v, kind="stable")
            lin, v, tid = lin[order], v[order], tid[order]
            higher = v > flat_h[lin]
            flat_h[lin[higher]] = v[higher]
            flat_id[lin[higher]] = tid[higher]
    return height, ident
