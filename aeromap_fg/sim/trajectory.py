"""Smooth multirotor flights: ground tracks, altitude and speed profiles, body attitude, gimbal.

Ground tracks are splines through waypoints (random walks, loops, lawnmower patterns or
given points), flown at a smoothly varying speed and height above the bare earth. The
body attitude follows from the acceleration (differential flatness of a multirotor with
linear drag): thrust along body z balances gravity, manoeuvre and drag, so turns bank and
accelerations pitch. The gimbal holds the camera nadir (or at a fixed forward tilt) with
small smooth errors, image top along the heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from aeromap_fg.errors import InputError
from aeromap_fg.flight import gimbal_angles
from aeromap_fg.sim.config import FlightConfig

GRAVITY = 9.80665
DRAG_PER_S = 0.07  # linear drag / mass: forward tilt ~ atan(0.07 v / g)


@dataclass
class FlightPath:
    """Ground truth at the pose rate: times, T_world_body (N, 4, 4), gimbal (N, 3) deg."""

    t: np.ndarray
    T_world_body: np.ndarray
    gimbal_rpy_deg: np.ndarray
    length_m: float


def _smooth_profile(n: int, lo: float, hi: float, rng, corr: int) -> np.ndarray:
    """A smooth random profile in [lo, hi] of n samples with correlation length ~corr samples."""
    if hi <= lo:
        return np.full(n, lo)
    x = gaussian_filter1d(rng.standard_normal(n + 4 * corr), corr, mode="reflect")[2 * corr : 2 * corr + n]
    x = (x - x.min()) / max(np.ptp(x), 1e-9)
    return lo + (hi - lo) * x


def _random_walk(rng, box, length, heading_deg):
    """Waypoints of a wandering track inside box (e0, n0, e1, n1) of about ``length`` metres."""
    e0, n0, e1, n1 = box
    p = np.array([rng.uniform(e0, e1), rng.uniform(n0, n1)])
    heading = np.radians(heading_deg) if heading_deg is not None else rng.uniform(0, 2 * np.pi)
    pts, total = [p.copy()], 0.0
    seg = max(80.0, min(350.0, 0.3 * min(e1 - e0, n1 - n0)))
    while total < length * 1.15:
        for _ in range(50):
            d = rng.uniform(0.6, 1.0) * seg
            turn = rng.uniform(-1.6, 1.6)
            hdg = heading + turn
            q = p + d * np.array([np.sin(hdg), np.cos(hdg)])
            if e0 <= q[0] <= e1 and n0 <= q[1] <= n1:
                break
        else:  # head back to the centre
            c = np.array([(e0 + e1) / 2, (n0 + n1) / 2])
            v = c - p
            hdg = np.arctan2(v[0], v[1])
            q = p + min(seg, np.linalg.norm(v)) * np.array([np.sin(hdg), np.cos(hdg)])
        total += np.linalg.norm(q - p)
        pts.append(q)
        p, heading = q, hdg
    return np.array(pts), False


def _loop(rng, box, length, heading_deg):
    e0, n0, e1, n1 = box
    c = np.array([(e0 + e1) / 2, (n0 + n1) / 2])
    axis = np.radians(heading_deg) if heading_deg is not None else rng.uniform(0, np.pi)
    ratio = rng.uniform(0.45, 0.85)
    # ellipse perimeter (Ramanujan) for semi-axes a, a*ratio -> fit the length, cap by the box
    def perim(a):
        b = a * ratio
        return np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))

    a = length / perim(1.0)
    half = 0.5 * min(e1 - e0, n1 - n0)
    laps = 1
    while a > half:
        laps += 1
        a = length / laps / perim(1.0)
    s = np.linspace(0, 2 * np.pi * laps, 24 * laps + 1)
    wobble = 1.0 + 0.06 * np.sin(3 * s + rng.uniform(0, 6)) + 0.04 * np.sin(5 * s + rng.uniform(0, 6))
    x, y = a * np.cos(s) * wobble, a * ratio * np.sin(s) * wobble
    ca, sa = np.cos(axis), np.sin(axis)
    pts = np.stack([c[0] + x * sa - y * ca, c[1] + x * ca + y * sa], 1)  # x along the axis heading
    return pts, True


def _lawnmower(rng, box, length, heading_deg):
    e0, n0, e1, n1 = box
    axis = np.radians(heading_deg) if heading_deg is not None else rng.uniform(0, np.pi)
    u = np.array([np.sin(axis), np.cos(axis)])  # along the lines
    w = np.array([u[1], -u[0]])  # across
    c = np.array([(e0 + e1) / 2, (n0 + n1) / 2])
    half = 0.5 * min(e1 - e0, n1 - n0)
    spacing = rng.uniform(100.0, 180.0)
    line = min(2 * half * 0.95, max(200.0, length / 4))
    n_lines = max(2, int(round(length / (line + spacing))))
    while (n_lines - 1) * spacing > 2 * half * 0.95 and spacing > 40:
        spacing *= 0.8
    pts = []
    for k in range(n_lines):
        off = (k - (n_lines - 1) / 2) * spacing
        a, b = c + w * off - u * line / 2, c + w * off + u * line / 2
        seg = [a, b] if k % 2 == 0 else [b, a]
        pts.extend([seg[0], 0.5 * (seg[0] + seg[1]), seg[1]])
    return np.array(pts), False


def ground_track(cfg: FlightConfig, box, rng) -> tuple[np.ndarray, np.ndarray]:
    """Dense ground track (M, 2) sampled every ~1 m, and its cumulative arc length."""
    if cfg.pattern == "waypoints":
        pts, closed = np.asarray(cfg.waypoints, dtype=float)[:, :2], False
    elif cfg.pattern == "loop":
        pts, closed = _loop(rng, box, cfg.length_m, cfg.heading_deg)
    elif cfg.pattern == "lawnmower":
        pts, closed = _lawnmower(rng, box, cfg.length_m, cfg.heading_deg)
    else:
        pts, closed = _random_walk(rng, box, cfg.length_m, cfg.heading_deg)
    # drop repeated points, then a chord-length cubic spline through the waypoints
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6])
    pts = pts[keep]
    if len(pts) < 2:
        raise InputError(f"flight {cfg.name}: fewer than 2 distinct waypoints")
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if len(pts) == 2:
        s = np.linspace(0, chord[-1], max(2, int(chord[-1]) + 1))
        track = pts[0] + (pts[1] - pts[0]) * (s / chord[-1])[:, None]
    else:
        spline = CubicSpline(chord, pts, bc_type="natural")
        s = np.linspace(0, chord[-1], max(2, int(chord[-1] * 2) + 1))
        track = spline(s)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(track, axis=0), axis=1))])
    if cfg.pattern != "waypoints" and arc[-1] > cfg.length_m:
        cut = np.searchsorted(arc, cfg.length_m) + 1
        track, arc = track[:cut], arc[:cut]
    return track, arc


def fly(
    cfg: FlightConfig,
    box,
    terrain_height,
    surface_max,
    rng: np.random.Generator,
    rate_hz: float = 30.0,
    clearance_m: float = 20.0,
) -> FlightPath:
    """Simulate one flight over ``box`` (e0, n0, e1, n1) in the site frame.

    ``terrain_height(E, N)`` is the bare earth, ``surface_max(E, N)`` a conservative top of
    the surface (buildings, trees) to keep ``clearance_m`` above.
    """
    track, arc = ground_track(cfg, box, rng)
    length = float(arc[-1])
    n_s = len(arc)
    ds = length / max(n_s - 1, 1)
    corr = max(2, int(250.0 / max(ds, 1e-3)))
    agl = _smooth_profile(n_s, *cfg.altitude_agl_m, rng, corr)
    speed = _smooth_profile(n_s, *cfg.speed_mps, rng, corr)
    ground = terrain_height(track[:, 0], track[:, 1])
    # altitude follows the smoothed terrain (climbs and descents) and clears the surface
    ground_s = gaussian_filter1d(ground, max(1.0, 60.0 / max(ds, 1e-3)), mode="nearest")
    z = ground_s + agl
    top = surface_max(track[:, 0], track[:, 1]) + clearance_m
    z = np.maximum(z, top)
    z = gaussian_filter1d(z, max(1.0, 30.0 / max(ds, 1e-3)), mode="nearest")
    z = np.maximum(z, top)

    # time along the track: dt = ds / v; then sample at the pose rate
    dt = np.diff(arc) / (0.5 * (speed[1:] + speed[:-1]))
    t_arc = np.concatenate([[0.0], np.cumsum(dt)])
    duration = float(t_arc[-1])
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    if len(t) < 4:
        raise InputError(f"flight {cfg.name}: too short ({length:.0f} m, {duration:.1f} s)")
    s_t = np.interp(t, t_arc, arc)
    pos = np.column_stack([np.interp(s_t, arc, track[:, 0]), np.interp(s_t, arc, track[:, 1]), np.interp(s_t, arc, z)])
    # smooth the sampled path slightly (removes the 1 m polyline kinks) before differentiating
    pos = gaussian_filter1d(pos, 3.0, axis=0, mode="nearest")
    h = 1.0 / rate_hz
    vel = np.gradient(pos, h, axis=0)
    acc = gaussian_filter1d(np.gradient(vel, h, axis=0), 4.0, axis=0, mode="nearest")

    # body attitude by differential flatness: z_b along thrust = acc + g e3 + drag * vel
    thrust = acc + np.array([0.0, 0.0, GRAVITY]) + DRAG_PER_S * vel
    z_b = thrust / np.linalg.norm(thrust, axis=1, keepdims=True)
    v_h = vel[:, :2]
    yaw = np.unwrap(np.arctan2(v_h[:, 1], v_h[:, 0]))
    yaw = gaussian_filter1d(yaw, 3.0, mode="nearest")
    x_c = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])
    y_b = np.cross(z_b, x_c)
    y_b /= np.linalg.norm(y_b, axis=1, keepdims=True)
    x_b = np.cross(y_b, z_b)
    R_wb = np.stack([x_b, y_b, z_b], axis=2)
    T = np.tile(np.eye(4), (len(t), 1, 1))
    T[:, :3, :3] = R_wb
    T[:, :3, 3] = pos

    # gimbal: camera nadir (or tilted forward), image top along the heading, small smooth errors
    n = len(t)
    jitter = np.stack([_smooth_profile(n, -1, 1, rng, int(rate_hz)) for _ in range(3)], 1) * cfg.gimbal_jitter_deg
    tilt = np.radians(cfg.off_nadir_deg)
    cy, sy = np.cos(yaw), np.sin(yaw)
    Rz = np.zeros((n, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = cy, -sy, sy, cy, 1.0
    Ry = np.array([[np.cos(-tilt), 0, np.sin(-tilt)], [0, 1, 0], [-np.sin(-tilt), 0, np.cos(-tilt)]])
    R_world_gimbal_des = Rz @ Ry  # the level, heading-aligned gimbal frame, tilted
    G = np.einsum("nji,njk->nik", R_wb, R_world_gimbal_des)  # R_wb^T R_des (T_body_gimbal rotation = I)
    rpy = gimbal_angles(G) + jitter
    return FlightPath(t=t, T_world_body=T, gimbal_rpy_deg=rpy, length_m=float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))))

