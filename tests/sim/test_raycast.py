"""The ray caster is exact for the prism heightfield: compare with brute-force marching."""

from __future__ import annotations

import numpy as np
import pytest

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


def _random_world(seed):
    rng = np.random.default_rng(seed)
    dsm = np.full((180, 210), 100.0) + rng.normal(0, 0.2, (180, 210))
    for _ in range(80):
        i, j = rng.integers(0, 175), rng.integers(0, 205)
        dsm[i : i + rng.integers(2, 14), j : j + rng.integers(2, 14)] += rng.uniform(3, 40)
    return rng, dsm


def _mixed_rays(rng, n=6000):
    """Steep and grazing rays, rays along the grid axes, upward rays and rays that leave the grid."""
    d = rng.normal(size=(n, 3))
    d[:, 2] = -np.abs(d[:, 2]) * rng.uniform(0.02, 3.0, n)
    d[:40, 2] = np.abs(d[:40, 2]) + 0.1  # upward: miss
    d[40:200, 0] = 0.0  # along north-south: runs exactly along cell columns
    d[200:360, 1] = 0.0  # along east-west
    d[360:400, :2] = 0.0  # straight down
    d[400:600, 2] = -1e-3  # almost horizontal: leave the grid
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_numba_and_numpy_traversals_agree():
    pytest.importorskip("numba")
    rng, dsm = _random_world(3)
    ref = HeightfieldTracer(dsm, 0.5, -60.0, 50.0, backend="numpy")
    jit = HeightfieldTracer(dsm, 0.5, -60.0, 50.0, backend="numba")
    assert (ref.backend, jit.backend) == ("numpy", "numba")
    # origins inside, at a cell corner (rays along the axes then run along walls), and outside the grid
    for o in ([1.0, -2.0, 180.0], [-60.0 + 0.5 * 40, 50.0 - 0.5 * 30, 150.0], [-80.0, 70.0, 200.0]):
        d = _mixed_rays(rng)
        a, b = ref.trace(np.array(o), d), jit.trace(np.array(o), d)
        assert np.array_equal(a.kind, b.kind)
        assert np.array_equal(np.isnan(a.t), np.isnan(b.t))
        hit = np.isfinite(a.t)
        assert np.all(np.abs(a.t[hit] - b.t[hit]) <= 1e-6 * a.t[hit])
        assert a.iterations == b.iterations
        assert np.all(a.kind[:40] == MISS)
        if o[0] > -60.0:  # from inside: every kind occurs, grazing rays leave the grid
            assert {MISS, TOP, FACADE_X, FACADE_Y} <= set(np.unique(a.kind).tolist())
            assert np.mean(a.kind[400:600] == MISS) > 0.5
    # beams of image rays (the renderer's layout)
    uu, vv = np.meshgrid(np.arange(64), np.arange(48))
    rays = BlockedRays(np.stack([(uu - 32) / 40.0, (vv - 24) / 40.0], -1), 8)
    c, s = np.cos(0.4), np.sin(0.4)
    R = np.array([[1, 0, 0], [0, -c, s], [0, -s, -c]])  # 0.4 rad off nadir
    a, b = ref.trace(np.array([5.0, -10.0, 170.0]), rays.rotated(R)), jit.trace(np.array([5.0, -10.0, 170.0]), rays.rotated(R))
    assert np.array_equal(a.kind, b.kind) and np.allclose(a.t, b.t, rtol=1e-6, atol=0, equal_nan=True)


def test_numpy_traversal_survives_finished_rays_leaving_the_grid():
    # a finished ray kept in the lock-step arrays used to step out of the grid to a NaN position
    # and crash the table look-up once another ray left the grid too
    rng, dsm = _random_world(1)
    tr = HeightfieldTracer(dsm, 0.5, -60.0, 50.0, backend="numpy")
    d = _mixed_rays(rng, 3000)
    d[600] = (-0.75691242, 0.0, -0.65351633)
    o = np.array([20.0, -40.0, 190.0])
    res = tr.trace(o, d)
    for k in (600, 601, 1000):
        ref = _brute(dsm, 0.5, -60.0, 50.0, o, d[k], t_max=400.0)
        assert np.isnan(ref) == np.isnan(res.t[k]) and (np.isnan(ref) or abs(ref - res.t[k]) < 0.01)


def test_unknown_backend_is_rejected():
    with pytest.raises(ValueError, match="backend"):
        HeightfieldTracer(np.zeros((4, 4)), 1.0, 0.0, 4.0, backend="cuda")


def test_without_numba_auto_falls_back_to_numpy(monkeypatch):
    import aeromap_fg.sim.raycast as raycast

    monkeypatch.setattr(raycast, "numba", None)
    tr = HeightfieldTracer(np.zeros((8, 8)), 1.0, 0.0, 8.0)
    assert tr.backend == "numpy"
    res = tr.trace(np.array([4.0, 4.0, 10.0]), np.array([[0.0, 0.0, -1.0]]))
    assert res.kind[0] == TOP and abs(res.t[0] - 10.0) < 1e-5
    with pytest.raises(ImportError, match="numba"):
        HeightfieldTracer(np.zeros((8, 8)), 1.0, 0.0, 8.0, backend="numba")
