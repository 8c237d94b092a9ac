"""Vectorised WGS84 geodesy: geodetic (lat, lon, h) <-> ECEF <-> exact topocentric ENU.

Angles are in degrees at the interface, heights and coordinates in metres. Every function
broadcasts over numpy arrays of any shape.
"""

from __future__ import annotations

import numpy as np

#: WGS84 semi-major axis (m) and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared


def geodetic_to_ecef(lat_deg, lon_deg, h) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """WGS84 geodetic latitude/longitude (deg) and ellipsoidal height (m) to ECEF X, Y, Z (m)."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(h, dtype=float)
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)  # prime-vertical radius of curvature
    x = (n + h) * cos_lat * np.cos(lon)
    y = (n + h) * cos_lat * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * sin_lat
    return x, y, z


def ecef_to_geodetic(x, y, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF X, Y, Z (m) to WGS84 latitude/longitude (deg) and ellipsoidal height (m).

    Bowring's parametric-latitude start refined by Newton-like fixed-point steps; three
    iterations reach sub-micrometre accuracy for any point outside the Earth's core.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    # Bowring's initial estimate via the parametric latitude beta.
    beta = np.arctan2(z * WGS84_A, p * WGS84_B)
    lat = np.arctan2(z + WGS84_EP2 * WGS84_B * np.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3)
    for _ in range(3):
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
        lat = np.arctan2(z + WGS84_EP2 * WGS84_B * np.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3)
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)
    # Height formula that stays well-conditioned both near the equator and the poles.
    h = p * cos_lat + z * sin_lat - WGS84_A**2 / n
    return np.degrees(lat), np.degrees(lon), h


def ecef_to_enu_rotation(lat0_deg: float, lon0_deg: float) -> np.ndarray:
    """3x3 rotation R with enu = R @ (ecef - ecef0) for the local frame at (lat0, lon0)."""
    lat0, lon0 = np.radians(lat0_deg), np.radians(lon0_deg)
    sl, cl = np.sin(lat0), np.cos(lat0)
    so, co = np.sin(lon0), np.cos(lon0)
    return np.array(
        [
            [-so, co, 0.0],
            [-sl * co, -sl * so, cl],
            [cl * co, cl * so, sl],
        ]
    )


def ecef_to_enu(x, y, z, lat0_deg: float, lon0_deg: float, h0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF to exact topocentric East, North, Up (m) at the geodetic origin (lat0, lon0, h0)."""
    x0, y0, z0 = geodetic_to_ecef(lat0_deg, lon0_deg, h0)
    r = ecef_to_enu_rotation(lat0_deg, lon0_deg)
    dx = np.asarray(x, dtype=float) - x0
    dy = np.asarray(y, dtype=float) - y0
    dz = np.asarray(z, dtype=float) - z0
    e = r[0, 0] * dx + r[0, 1] * dy + r[0, 2] * dz
    n = r[1, 0] * dx + r[1, 1] * dy + r[1, 2] * dz
    u = r[2, 0] * dx + r[2, 1] * dy + r[2, 2] * dz
    return e, n, u


def enu_to_ecef(e, n, u, lat0_deg: float, lon0_deg: float, h0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact topocentric East, North, Up (m) at (lat0, lon0, h0) to ECEF X, Y, Z (m)."""
    x0, y0, z0 = geodetic_to_ecef(lat0_deg, lon0_deg, h0)
    r = ecef_to_enu_rotation(lat0_deg, lon0_deg)
    e = np.asarray(e, dtype=float)
    n = np.asarray(n, dtype=float)
    u = np.asarray(u, dtype=float)
    x = x0 + r[0, 0] * e + r[1, 0] * n + r[2, 0] * u
    y = y0 + r[0, 1] * e + r[1, 1] * n + r[2, 1] * u
    z = z0 + r[0, 2] * e + r[1, 2] * n + r[2, 2] * u
    return x, y, z


def geodetic_to_enu(lat_deg, lon_deg, h, lat0_deg: float, lon0_deg: float, h0: float):
    """WGS84 geodetic to exact topocentric ENU at (lat0, lon0, h0)."""
    return ecef_to_enu(*geodetic_to_ecef(lat_deg, lon_deg, h), lat0_deg, lon0_deg, h0)


def enu_to_geodetic(e, n, u, lat0_deg: float, lon0_deg: float, h0: float):
    """Exact topocentric ENU at (lat0, lon0, h0) to WGS84 geodetic (deg, deg, m)."""
    return ecef_to_geodetic(*enu_to_ecef(e, n, u, lat0_deg, lon0_deg, h0))
