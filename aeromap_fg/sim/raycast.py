"""Exact ray casting against a piecewise-constant DSM heightfield, vectorised in numpy.

The surface is the DSM as a field of vertical prisms: cell (row i, column j) is a column
whose flat top lies at ``dsm[i, j]``; the walls between cells are vertical (building
facades). A ray hits either the top of a cell or the wall it enters through.

Speed comes from two conservative bounds, no approximation:

1. *Beam bounds per pixel block*: for a B x B block of rays, the horizontal region the
   block can cross between two heights is a box; the max (min) of the DSM over that box,
   read from a max (min) pyramid, bounds the height of the first hit from above (below).
   A few rounds shrink the box and give every ray a start height close to the surface.
2. *Quadtree traversal of a max pyramid* (the "maximum mipmap" of quadtree displacement
   mapping): a ray skips a whole level-L cell when it stays above that cell's maximum,
   climbs a level after each cell it leaves and descends where it may hit something.

The DSM is in grid units: X = (E - e_min) / gsd (cell j spans X in [j, j+1)),
Y = (n_max - N) / gsd, Z = U in metres.

The traversal runs in a numba-compiled per-ray loop when numba imports (``backend="auto"``;
compiled once and cached on disk) and otherwise in lock-step numpy over all rays, which is
the reference: both evaluate the same float32 expressions in the same order, so they give
the same hit kind and range for every ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Result codes of a ray: what it hit.
MISS, TOP, FACADE_X, FACADE_Y = 0, 1, 2, 3

#: Traversal implementations; "auto" picks numba when it imports.
BACKENDS = ("auto", "numba", "numpy")

try:  # optional: the compiled traversal
    import numba
except ImportError:  # pragma: no cover - exercised where numba is not installed
    numba = None


def numba_available() -> bool:
    """Whether the compiled traversal can be used (numba imports)."""
    return numba is not None


def _jit(**options):
    """numba.njit with ``options`` (lazy: compiles on the first call), or no-op without numba."""
    return numba.njit(**options) if numba is not None else (lambda f: f)


@_jit(inline="always")
def _fmin(a, b):
    # np.minimum semantics (a NaN operand wins), unlike Python's min
    if a != a:
        return a
    if b != b:
        return b
    return a if a <= b else b


@_jit(inline="always")
def _fmax(a, b):
    # np.maximum semantics
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


# cache=True: the machine code is stored next to this module (__pycache__) and reused by later
# processes; single-threaded on purpose (the renderer's budget is per core)
@_jit(cache=True, nogil=True, error_model="numpy")
def _march_rays(idx, t, level, dx, dy, inv_dx, inv_dy, inv_dz, eps_x, eps_y, step_x, step_y,
                lx, ly, lz, flat, base_lin, stride, w_loc, h_loc, may_leave, top_level, max_iterations,
                t_out, kind_out):  # fmt: skip
    """Per-ray form of :meth:`HeightfieldTracer._march_numpy` (compiled by numba; also runs as Python).

    Every float32 operation of the numpy loop is repeated here in the same order and type
    (no fused multiply-add, no fast-math), so the results are identical. Returns the number
    of steps each ray took.
    """
    n = idx.shape[0]
    steps = np.zeros(n, dtype=np.int64)
    zero32 = np.float32(0.0)
    wall_tol = np.float32(1e-4)
    w_f, h_f = np.float32(w_loc), np.float32(h_loc)
    for k in range(n):
        tk = t[k]
        lev = np.int64(level[k])
        dxk, dyk, idz = dx[k], dy[k], inv_dz[k]
        idx_k, idy_k = inv_dx[k], inv_dy[k]
        ex, ey = eps_x[k], eps_y[k]
        sx, sy = np.int64(step_x[k]), np.int64(step_y[k])
        it = 0
        while it < max_iterations:
            it += 1
            x = tk * dxk + lx
            y = tk * dyk + ly
            if x >= zero32 and x < w_f and y >= zero32 and y < h_f:
                xi = np.int64(np.int32(x))
                yi = np.int64(np.int32(y))
            elif may_leave:
                break  # leaves the grid: a miss
            else:  # cannot happen (see trace); keeps the table look-up in bounds regardless
                xi = 0
                yi = 0
            cx = xi >> lev
            cy = yi >> lev
            t_m = (flat[base_lin[lev] + cx + cy * stride] - lz) * idz
            tx = (np.float32(np.int32((cx + sx) << lev)) - lx) * idx_k
            ty = (np.float32(np.int32((cy + sy) << lev)) - ly) * idy_k
            t_exit = _fmin(tx, ty)
            t_next = _fmin(tx + ex, ty + ey)
            above = t_m > tk
            top_in = above and t_m < t_exit
            if lev == 0 and (not above or top_in):
                j = idx[k]
                if not above and t_m < tk - wall_tol:
                    fx = abs(x - np.rint(x))
                    fy = abs(y - np.rint(y))
                    if fx * abs(dyk) <= fy * abs(dxk):  # the x wall was crossed last
                        t_out[j] = tk - ex
                        kind_out[j] = 2
                    else:
                        t_out[j] = tk - ey
                        kind_out[j] = 3
                else:
                    t_out[j] = _fmax(t_m, tk)
                    kind_out[j] = 1
                break
            if top_in:
                t_next = t_m
            if above:
                tk = t_next
            lev += 1 if (above and not top_in) else -1
            if lev < 0:
                lev = 0
            elif lev > top_level:
                lev = top_level
        steps[k] = it
    return steps


def _pool(a: np.ndarray, op) -> np.ndarray:
    """2x2 reduction with odd edges padded by the neutral element of ``op``."""
    h, w = a.shape
    fill = -np.inf if op is np.maximum else np.inf
    if h % 2 or w % 2:
        p = np.full((h + h % 2, w + w % 2), fill, dtype=a.dtype)
        p[:h, :w] = a
        a = p
    return op(op(a[0::2, 0::2], a[1::2, 0::2]), op(a[0::2, 1::2], a[1::2, 1::2]))


@dataclass
class TraceResult:
    """Per ray: range ``t`` (m along the unit direction; NaN on a miss) and the hit ``kind``."""

    t: np.ndarray
    kind: np.ndarray
    iterations: int


class HeightfieldTracer:
    """Casts rays against a DSM given on a north-up grid (see the module docstring).

    ``backend``: "auto" (numba when it imports, else numpy), "numba" or "numpy"; the one in
    use is :attr:`backend`. After :meth:`trace`, ``last_iterations`` is the most steps any ray
    took and ``last_work`` the mean steps per ray (numpy: including the idle steps of finished
    rays that wait for a compaction).
    """

    def __init__(self, dsm: np.ndarray, gsd_m: float, e_min: float, n_max: float, backend: str = "auto") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown ray-casting backend {backend!r} (one of {', '.join(BACKENDS)})")
        if backend == "numba" and not numba_available():
            raise ImportError("the numba ray-casting backend needs numba (pip install numba)")
        #: the traversal in use: "numba" or "numpy"
        self.backend = "numba" if backend == "numba" or (backend == "auto" and numba_available()) else "numpy"
        dsm = np.asarray(dsm, dtype=np.float64)
        if dsm.ndim != 2 or not np.all(np.isfinite(dsm)):
            raise ValueError("the DSM must be a finite 2D array")
        self.height, self.width = dsm.shape
        self.gsd, self.e_min, self.n_max = float(gsd_m), float(e_min), float(n_max)
        self.dsm = dsm
        max_levels, min_levels = [dsm], [dsm]
        while max(max_levels[-1].shape) > 1:
            max_levels.append(_pool(max_levels[-1], np.maximum))
            min_levels.append(_pool(min_levels[-1], np.minimum))
        self.max_levels, self.min_levels = max_levels, min_levels
        self.n_levels = len(max_levels)
        # Atlas of the max pyramid with one common row stride (the level-0 width): level 0
        # on top, the coarser levels side by side below it, so a cell of any level is at
        # ``offset[L] + row * stride + col`` (one small table look-up per ray and step).
        w0, h0 = self.width, self.height
        h1 = max_levels[1].shape[0] if self.n_levels > 1 else 0
        stride = max(w0, sum(m.shape[1] for m in max_levels[1:])) + 1
        atlas = np.full((h0 + h1, stride), -np.inf, dtype=np.float32)
        atlas[:h0, :w0] = dsm
        offsets = [0]
        col = 0
        for lv in range(1, self.n_levels):
            lh, lw = max_levels[lv].shape
            atlas[h0 : h0 + lh, col : col + lw] = max_levels[lv]
            offsets.append(h0 * stride + col)
            col += lw
        self._stride = stride
        self._offsets = np.array(offsets, dtype=np.int64)
        self._flat_max = atlas.ravel()
        self.z_max = float(max_levels[-1][0, 0])
        self.z_min = float(min_levels[-1][0, 0])

    # ------------------------------------------------------------------ region queries
    def _box_query(self, x0, x1, y0, y1, use_max: bool) -> np.ndarray:
        """Conservative max (or min) of the DSM over boxes [x0,x1] x [y0,y1] (grid units).

        Picks per box the pyramid level whose cells are at least as large as the box, so
        the box touches at most 2 x 2 cells; boxes are clipped to the grid.
        """
        x0 = np.clip(x0, 0, self.width - 1e-6)
        x1 = np.clip(x1, 0, self.width - 1e-6)
        y0 = np.clip(y0, 0, self.height - 1e-6)
        y1 = np.clip(y1, 0, self.height - 1e-6)
        size = np.maximum(x1 - x0, y1 - y0)
        level = np.clip(np.ceil(np.log2(np.maximum(size, 1.0))).astype(np.int64), 0, self.n_levels - 1)
        levels = self.max_levels if use_max else self.min_levels
        out = np.empty(x0.shape)
        for lv in np.unique(level):
            sel = level == lv
            grid = levels[lv]
            cx0 = x0[sel].astype(np.int64) >> lv
            cx1 = x1[sel].astype(np.int64) >> lv
            cy0 = y0[sel].astype(np.int64) >> lv
            cy1 = y1[sel].astype(np.int64) >> lv
            a, b = grid[cy0, cx0], grid[cy0, cx1]
            c, d = grid[cy1, cx0], grid[cy1, cx1]
            op = np.maximum if use_max else np.minimum
            out[sel] = op(op(a, b), op(c, d))
        return out

    def _beam_bounds(self, origin_xyz, rx, ry, rounds: int = 4) -> tuple[np.ndarray, np.ndarray]:
        """Height interval [z_lo, z_hi] that contains the first hit of every ray of each block.

        ``rx``, ``ry`` (n_blocks, 2): min/max over the block of dX/dZ and dY/dZ (dZ < 0).
        """
        ox, oy, oz = origin_xyz
        n = rx.shape[0]
        z_hi = np.full(n, min(self.z_max, oz))
        z_lo = np.full(n, self.z_min)
        for _ in range(rounds):
            # X(Z) = ox + (Z - oz) * r with Z - oz <= 0: extremes at the ends of both ranges
            dz_hi, dz_lo = z_hi - oz, z_lo - oz
            cand_x = np.stack([dz_hi * rx[:, 0], dz_hi * rx[:, 1], dz_lo * rx[:, 0], dz_lo * rx[:, 1]])
            cand_y = np.stack([dz_hi * ry[:, 0], dz_hi * ry[:, 1], dz_lo * ry[:, 0], dz_lo * ry[:, 1]])
            x0, x1 = ox + cand_x.min(0), ox + cand_x.max(0)
            y0, y1 = oy + cand_y.min(0), oy + cand_y.max(0)
            z_hi = np.minimum(z_hi, self._box_query(x0, x1, y0, y1, use_max=True))
            z_lo = np.maximum(z_lo, self._box_query(x0, x1, y0, y1, use_max=False))
            z_lo = np.minimum(z_lo, z_hi)
        return z_lo, z_hi

    # ------------------------------------------------------------------------- tracing
    def trace(self, origin_enu, directions_enu: np.ndarray, max_iterations: int = 400) -> TraceResult:
        """First hit of rays from ``origin_enu`` along unit ``directions_enu``.

        ``directions_enu`` is (n_blocks, n_rays_per_block, 3) for rays grouped in beams
        (neighbouring pixels, see :class:`BlockedRays`) or (n, 3) for independent rays.
        Upward rays and rays leaving the grid miss (t = NaN, kind = MISS). The result has
        the leading shape of ``directions_enu``.
        """
        d = np.asarray(directions_enu, dtype=np.float32)
        blocks = d if d.ndim == 3 else d.reshape(-1, 1, 3)
        g = np.float32(self.gsd)
        ox = (float(origin_enu[0]) - self.e_min) / self.gsd
        oy = (self.n_max - float(origin_enu[1])) / self.gsd
        oz = float(origin_enu[2])
        f32 = np.float32
        bdx = blocks[..., 0] / g
        bdy = blocks[..., 1] / -g
        bdz = blocks[..., 2]
        bdx[np.abs(bdx) < 1e-7] = 0.0
        bdy[np.abs(bdy) < 1e-7] = 0.0
        down = bdz < -1e-7
        safe_dz = np.where(down, bdz, f32(-1.0))
        rxs, rys = bdx / safe_dz, bdy / safe_dz
        big = f32(1e12)
        rx = np.stack([np.where(down, rxs, big).min(1), np.where(down, rxs, -big).max(1)], 1).astype(np.float64)
        ry = np.stack([np.where(down, rys, big).min(1), np.where(down, rys, -big).max(1)], 1).astype(np.float64)
        any_down = down.any(1)
        rx[~any_down] = 0.0
        ry[~any_down] = 0.0
        z_lo, z_hi = self._beam_bounds((ox, oy, oz), rx, ry)

        per_block = blocks.shape[1]
        n_total = bdx.size
        t_out = np.full(n_total, np.nan, dtype=np.float32)
        kind_out = np.zeros(n_total, dtype=np.int8)
        active = np.flatnonzero(down.ravel())
        if active.size == 0:
            return TraceResult(t_out.reshape(d.shape[:-1]), kind_out.reshape(d.shape[:-1]), 0)
        if active.size == n_total:  # all rays point down (the usual camera): no gathers needed
            dx, dy, dz = bdx.ravel(), bdy.ravel(), bdz.ravel()
            zr_hi = np.repeat(z_hi.astype(f32), per_block)
            zr_lo = np.repeat(z_lo.astype(f32), per_block)
        else:
            dx, dy, dz = bdx.ravel()[active], bdy.ravel()[active], bdz.ravel()[active]
            block_of = active // per_block
            zr_hi, zr_lo = z_hi[block_of].astype(f32), z_lo[block_of].astype(f32)
        lz = f32(oz)
        inv_dz = f32(1.0) / dz
        t = np.maximum((zr_hi - lz) * inv_dz, f32(0.0))
        adx, ady = np.abs(dx), np.abs(dy)
        # start level: cells about as large as the horizontal travel down to z_lo
        travel = (zr_hi - zr_lo) * np.maximum(adx, ady) * -inv_dz
        top_level = int(min(self.n_levels - 1, 10))
        level = np.clip(np.ceil(np.log2(travel + f32(1.0))) - 1, 0, top_level).astype(np.int32)

        # Work in float32 in a local frame whose origin is aligned to the coarsest cell used,
        # so positions stay small (float32 resolution ~ 1e-4 cell) and shifts stay exact.
        cell = 1 << top_level
        s_end = (zr_lo - lz) * inv_dz
        x_end, y_end = ox + s_end * dx, oy + s_end * dy
        x_min, x_max = min(ox, float(x_end.min())), max(ox, float(x_end.max()))
        y_min, y_max = min(oy, float(y_end.min())), max(oy, float(y_end.max()))
        # rays end above z_lo inside this box: when it lies in the grid no ray can leave it
        may_leave = x_min < 0.5 or y_min < 0.5 or x_max > self.width - 0.5 or y_max > self.height - 0.5
        bx0 = int(np.floor(max(0.0, x_min) / cell)) * cell
        by0 = int(np.floor(max(0.0, y_min) / cell)) * cell
        lx, ly = f32(ox - bx0), f32(oy - by0)
        flat, stride = self._flat_max, self._stride
        # level-L cell (cy, cx) in local coordinates is the global cell (cy + by0>>L, cx + bx0>>L)
        lv = np.arange(top_level + 1)
        base_lin = self._offsets[: top_level + 1] + (by0 >> lv) * stride + (bx0 >> lv)
        base_lin = base_lin.astype(np.int64)
        w_loc, h_loc = self.width - bx0, self.height - by0

        with np.errstate(divide="ignore"):
            inv_dx = np.where(dx != 0, f32(1.0) / np.where(dx != 0, dx, f32(1.0)), f32(np.inf)).astype(f32)
            inv_dy = np.where(dy != 0, f32(1.0) / np.where(dy != 0, dy, f32(1.0)), f32(np.inf)).astype(f32)
        # the nudge past a cell wall, per exit axis: moves >= 2e-3 cell across it (float32 positions
        # resolve ~1e-4 cell); capped at 5 cm for walls crossed almost tangentially
        eps_x = np.clip(f32(2e-3) / np.maximum(adx, f32(1e-12)), 1e-4, 0.05).astype(f32)
        eps_y = np.clip(f32(2e-3) / np.maximum(ady, f32(1e-12)), 1e-4, 0.05).astype(f32)
        step_x = (inv_dx >= 0).astype(np.int32)
        step_y = (inv_dy >= 0).astype(np.int32)
        march = self._march_numba if self.backend == "numba" else self._march_numpy
        # finished rays that wait for compaction in the numpy loop may step to inf/NaN positions
        # (their results are already stored): not worth a warning
        with np.errstate(invalid="ignore", over="ignore"):
            iterations, work = march(
                active.astype(np.int64), t, level, dx, dy, inv_dx, inv_dy, inv_dz, eps_x, eps_y, step_x, step_y,
                lx, ly, lz, base_lin, w_loc, h_loc, may_leave, top_level, max_iterations, t_out, kind_out,
            )  # fmt: skip
        self.last_iterations = iterations
        self.last_work = work / max(1, active.size)
        return TraceResult(t_out.reshape(d.shape[:-1]), kind_out.reshape(d.shape[:-1]), iterations)

    def _march_numba(self, idx, t, level, dx, dy, inv_dx, inv_dy, inv_dz, eps_x, eps_y, step_x, step_y,
                     lx, ly, lz, base_lin, w_loc, h_loc, may_leave, top_level, max_iterations, t_out, kind_out):  # fmt: skip
        """The traversal of :meth:`_march_numpy`, one ray at a time in compiled code."""
        steps = _march_rays(
            idx, t, level.astype(np.int32), dx, dy, inv_dx, inv_dy, inv_dz, eps_x, eps_y, step_x, step_y,
            np.float32(lx), np.float32(ly), np.float32(lz), self._flat_max, base_lin, int(self._stride),
            int(w_loc), int(h_loc), bool(may_leave), int(top_level), int(max_iterations), t_out, kind_out,
        )  # fmt: skip
        return int(steps.max()), int(steps.sum())

    def _march_numpy(self, idx, t, level, dx, dy, inv_dx, inv_dy, inv_dz, eps_x, eps_y, step_x, step_y,
                     lx, ly, lz, base_lin, w_loc, h_loc, may_leave, top_level, max_iterations, t_out, kind_out):  # fmt: skip
        """Lock-step traversal of all rays in numpy (the reference; fills ``t_out``, ``kind_out``).

        Returns (iterations, ray steps computed); rays that finished stay in the arrays until
        a compaction, so the second figure counts some idle steps.
        """
        f32 = np.float32
        flat, stride = self._flat_max, self._stride
        alive = np.ones(idx.size, dtype=bool)
        n_alive = idx.size

        # Work buffers, allocated once: fresh large arrays every step would page-fault.
        n_max = idx.size
        fb = {k: np.empty(n_max, dtype=f32) for k in ("x", "y", "tx", "ty", "tm", "te")}
        ib = {k: np.empty(n_max, dtype=np.int32) for k in ("xi", "yi", "cx", "cy", "tmp")}
        ib["lin"] = np.empty(n_max, dtype=np.int64)
        bb = {k: np.empty(n_max, dtype=bool) for k in ("above", "top", "fine", "exit", "tmp")}

        iterations = 0
        work = 0
        while n_alive and iterations < max_iterations:
            iterations += 1
            n = idx.size
            work += n
            x, y, tx, ty, t_m, t_exit = (fb[k][:n] for k in ("x", "y", "tx", "ty", "tm", "te"))
            xi, yi, cx, cy, lin, itmp = (ib[k][:n] for k in ("xi", "yi", "cx", "cy", "lin", "tmp"))
            above, top_in, fine, exit_, btmp = (bb[k][:n] for k in ("above", "top", "fine", "exit", "tmp"))
            np.multiply(t, dx, out=x)
            x += lx
            np.multiply(t, dy, out=y)
            y += ly
            np.copyto(xi, x, casting="unsafe")
            np.copyto(yi, y, casting="unsafe")
            outside = None
            if may_leave:
                # written so that NaN counts as outside: finished rays that are not compacted
                # yet keep stepping and may leave the grid with a non-finite position
                outside = ~((x >= 0) & (x < w_loc) & (y >= 0) & (y < h_loc))
                if outside.any():
                    xi[outside] = 0
                    yi[outside] = 0
                else:
                    outside = None
            np.right_shift(xi, level, out=cx)
            np.right_shift(yi, level, out=cy)
            np.take(base_lin, level, out=lin)
            lin += cx
            np.multiply(cy, stride, out=itmp)
            lin += itmp
            np.take(flat, lin, out=t_m)
            t_m -= lz
            t_m *= inv_dz  # where the ray falls to this cell's maximum
            # where it leaves the cell, just past the wall
            cx += step_x
            cx <<= level
            np.copyto(tx, cx, casting="unsafe")
            tx -= lx
            tx *= inv_dx
            cy += step_y
            cy <<= level
            np.copyto(ty, cy, casting="unsafe")
            ty -= ly
            ty *= inv_dy
            np.minimum(tx, ty, out=t_exit)
            tx += eps_x
            ty += eps_y
            np.minimum(tx, ty, out=tx)  # the next position when leaving: just past the wall
            np.greater(t_m, t, out=above)  # the ray is still above this cell's maximum
            np.less(t_m, t_exit, out=top_in)
            top_in &= above  # ... and falls to it inside the cell
            np.equal(level, 0, out=fine)
            fine &= alive
            if outside is not None:
                fine |= outside & alive
            if fine.any():
                # finished: at level 0 below the top (wall) or reaching it (top), or outside
                np.logical_not(above, out=btmp)
                btmp |= top_in
                btmp &= fine
                if outside is not None:
                    btmp |= outside & alive
                sel = np.flatnonzero(btmp)
                if sel.size:
                    hit = sel if outside is None else sel[~outside[sel]]
                    tm_s, t_s = t_m[hit], t[hit]
                    wall = ~above[hit] & (tm_s < t_s - f32(1e-4))
                    # the wall crossed last is the one the position is closest to; undo its nudge
                    fx, fy = x[hit], y[hit]
                    fx = np.abs(fx - np.rint(fx))
                    fy = np.abs(fy - np.rint(fy))
                    x_wall = fx * np.abs(dy[hit]) <= fy * np.abs(dx[hit])  # t to the x wall <= t to the y wall
                    t_wall = t_s - np.where(x_wall, eps_x[hit], eps_y[hit])
                    t_out[idx[hit]] = np.where(wall, t_wall, np.maximum(tm_s, t_s))
                    kind_out[idx[hit]] = np.where(wall, np.where(x_wall, FACADE_X, FACADE_Y), TOP)
                    alive[sel] = False
                    n_alive -= sel.size
            # advance: to the cell's maximum when the ray falls to it inside the cell, else past
            # the exit wall; a ray already below the maximum stays (and descends a level)
            np.copyto(tx, t_m, where=top_in)
            np.copyto(t, tx, where=above)
            np.greater(above, top_in, out=exit_)
            level += exit_
            level += exit_
            level -= 1
            np.clip(level, 0, top_level, out=level)
            if n_alive < 0.7 * n:
                keep = np.flatnonzero(alive)
                idx, t, level, alive = idx[keep], t[keep], level[keep], alive[keep]
                dx, dy, inv_dx, inv_dy, inv_dz = dx[keep], dy[keep], inv_dx[keep], inv_dy[keep], inv_dz[keep]
                eps_x, eps_y, step_x, step_y = eps_x[keep], eps_y[keep], step_x[keep], step_y[keep]
        return iterations, work


class BlockedRays:
    """The pixel rays of a camera in the camera frame, grouped in ``block`` x ``block`` beams.

    ``undistorted_xy`` (h, w, 2) are normalised image coordinates of the pixel centres.
    ``directions`` is (n_blocks, block*block, 3) float32 (unit); :meth:`to_image` puts a
    per-ray result back into image layout.
    """

    def __init__(self, undistorted_xy: np.ndarray, block: int = 8) -> None:
        h, w = undistorted_xy.shape[:2]
        d = np.concatenate([undistorted_xy, np.ones((h, w, 1))], axis=-1)
        self._layout(d / np.linalg.norm(d, axis=-1, keepdims=True), block)

    @classmethod
    def of_directions(cls, directions: np.ndarray, block: int = 8) -> "BlockedRays":
        """Blocks of given (h, w, 3) unit directions (e.g. world rays of a non-pinhole view)."""
        rays = cls.__new__(cls)
        rays._layout(np.asarray(directions), block)
        return rays

    def _layout(self, d: np.ndarray, block: int) -> None:
        h, w = d.shape[:2]
        self.shape, self.block = (h, w), block
        hb, wb = -(-h // block), -(-w // block)
        self._hb, self._wb = hb, wb
        pad = np.pad(d, ((0, hb * block - h), (0, wb * block - w), (0, 0)), mode="edge")
        self.directions = (
            pad.reshape(hb, block, wb, block, 3).transpose(0, 2, 1, 3, 4).reshape(hb * wb, block * block, 3).astype(np.float32)
        )

    def rotated(self, R_world_camera: np.ndarray) -> np.ndarray:
        """The ray directions in the world frame."""
        return self.directions @ np.asarray(R_world_camera, dtype=np.float32).T

    def to_image(self, values: np.ndarray) -> np.ndarray:
        b, hb, wb = self.block, self._hb, self._wb
        a = np.asarray(values).reshape(hb, wb, b, b, *np.shape(values)[2:])
        a = a.swapaxes(1, 2).reshape(hb * b, wb * b, *np.shape(values)[2:])
        return a[: self.shape[0], : self.shape[1]]


def kernel_cache_stats() -> dict[str, int]:
    """numba's on-disk cache hits and misses of the traversal kernel (empty without numba)."""
    if numba is None:
        return {}
    st = _march_rays.stats
    return {"cache_hits": sum(st.cache_hits.values()), "cache_misses": sum(st.cache_misses.values())}
