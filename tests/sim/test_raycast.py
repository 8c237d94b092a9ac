"""The ray caster is exact for the prism heightfield: compare with brute-force marching."""

from __future__ import annotations

import numpy as np

from aeromap_fg.sim.raycast import FACADE_X, FACADE_Y, MISS, TOP, BlockedRays, HeightfieldTracer


def _brute(dsm, gsd, e_min, n_max, o, d, step=0.002, t_max=250.0):
    ts = np.arange(0.0, t_max, step)
    p = o + ts[:, None] * d
    X = (p[:, 0] - e_min) / gsd
    Y = (n_max - p[:, 1]) / gsd
    ok = (X >= 0) & (X < dsm.shape[1]) & (Y >= 0) & (Y < dsm.shape[0])
    z = np.full(len(ts), -np.inf)  # no surface outside the grid
    z[ok] = dsm[Y[ok].astype(int), X[ok].astype(int)]
    hit = np.nonzero(p[:, 2] <= z)[0]
    return ts[hit[0]] if hit.size else np.nan


def test_matches_brute_force_marching():
    rng = np.random.default_rng(0)
    dsm = np.full((200, 240), 100.0) + rng.normal(0, 0.2, (200, 240))
    for _ in range(60):
        i, j = rng.integers(0, 190), rng.integers(0, 230)
        dsm[i : i + rng.integers(3, 12), j : j + rng.integers(3, 12)] += rng.uniform(3, 30)
    tr = HeightfieldTracer(dsm, 0.5, -60.0, 50.0)
    o = np.array([1.0, -2.0, 180.0])
    d = rng.normal(size=(250, 3))
    d[:, 2] = -np.abs(d[:, 2]) - 1.2
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    res = tr.trace(o, d)
    ref = np.array([_brute(dsm, 0.5, -60.0, 50.0, o, dd) for dd in d])
    both = np.isfinite(ref) & np.isfinite(res.t)
    assert np.array_equal(np.isfinite(ref), np.isfinite(res.t))
    err = np.abs(ref[both] - res.t[both])
    assert np.mean(err < 0.005) > 0.99 and err.max() < 0.05  # marching at 2 mm misses grazing corners
    assert set(np.unique(res.kind[both])) <= {TOP, FACADE_X, FACADE_Y}
    assert np.any(res.kind == FACADE_X) or np.any(res.kind == FACADE_Y)
    assert np.all(res.kind[~np.isfinite(res.t)] == MISS)


def test_blocked_image_rays_round_trip():
    h, w = 50, 70
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    xy = np.stack([(uu - w / 2) / 60.0, (vv - h / 2) / 60.0], -1)
    rays = BlockedRays(xy, 8)
    back = rays.to_image(rays.directions)
    ref = np.concatenate([xy, np.ones((h, w, 1))], -1)
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    assert np.allclose(back, ref, atol=1e-6)
    # a flat ground plane: range = height / cos(angle)
    tr = HeightfieldTracer(np.zeros((400, 400)), 0.5, -100.0, 100.0)
    R = np.diag([1.0, -1.0, -1.0])  # camera looking straight down
    res = tr.trace(np.array([0.0, 0.0, 50.0]), rays.rotated(R))
    t = rays.to_image(res.t)
    assert np.allclose(t * ref[..., 2], 50.0, atol=1e-3)
