"""Batched SE(3) composition for the back end: odometry chains in a few numpy calls.

The estimators compose odometry between measurement epochs.  Step by step that is
``D <- D U_i`` and ``C <- Ad(U_i^-1) C Ad(U_i^-1)^T + Q_i`` (``lie.propagate_cov``), a
few microseconds of arithmetic but tens of microseconds of Python per step.  The same
numbers come from whole arrays:

* prefix products ``D_j = U_1 ... U_j`` by a Hillis-Steele scan (log2(m) batched
  matmuls);
* covariances ``C_j = Ad(D_j^-1) (C_0 + sum_{i<=j} Ad(D_i) Q_i Ad(D_i)^T) Ad(D_j^-1)^T``,
  since ``Ad(D_ij^-1) = Ad(D_j^-1) Ad(D_i)`` for the increment ``D_ij`` from i to j:
  the noise of every step is carried to the chain's start frame, summed, and carried
  back once.  Chains are processed in blocks of ``BLOCK`` steps so that the lever
  arms in ``Ad`` (metres of travel) stay short and rounding stays at the 1e-12 level.

Every function takes leading batch dimensions (``(..., m, 4, 4)``): many chains of one
length at once (the smoothed output's segments between keys).
"""

from __future__ import annotations

import numpy as np

BLOCK = 64


def prefix_products(U: np.ndarray) -> np.ndarray:
    """(..., m,4,4) -> (..., m,4,4) with ``out[j] = U[0] @ ... @ U[j]`` along the chain axis."""
    out = np.array(U, dtype=float, copy=True)
    s = 1
    m = out.shape[-3]
    while s < m:
        out[..., s:, :, :] = out[..., :-s, :, :] @ out[..., s:, :, :]
        s *= 2
    return out


def adjoints(T: np.ndarray) -> np.ndarray:
    """Batched ``lie.adjoint``: (..., 4,4) -> (..., 6,6) for the [rot, trans] tangent."""
    R, t = T[..., :3, :3], T[..., :3, 3]
    A = np.zeros((*T.shape[:-2], 6, 6))
    A[..., :3, :3] = R
    A[..., 3:, 3:] = R
    A[..., 3:, :3] = _skew(t) @ R
    return A


def adjoints_inv(T: np.ndarray) -> np.ndarray:
    """Batched ``lie.adjoint_inv``: Ad(T^-1) for each pose of (..., 4,4)."""
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    t = T[..., :3, 3]
    A = np.zeros((*T.shape[:-2], 6, 6))
    A[..., :3, :3] = Rt
    A[..., 3:, 3:] = Rt
    A[..., 3:, :3] = -Rt @ _skew(t)
    return A


def _inverse_of_adjoint(A: np.ndarray) -> np.ndarray:
    """``Ad(T)^-1 = Ad(T^-1)`` from ``Ad(T)`` itself: each 3x3 block transposed in place
    (``[[R, 0], [t^ R, R]]`` -> ``[[R^T, 0], [-R^T t^, R^T]]``)."""
    shape = A.shape
    return np.swapaxes(A.reshape(*shape[:-2], 2, 3, 2, 3), -3, -1).reshape(shape)


def _skew(v: np.ndarray) -> np.ndarray:
    S = np.zeros((*v.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def chain(U: np.ndarray, Q: np.ndarray, C0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Every prefix of the chain U_1 .. U_m: (D (...,m,4,4), C (...,m,6,6)), ``C_0 = C0`` (zero if None).

    Equal, to rounding, to ``D_j = D_{j-1} @ U_j``, ``C_j = propagate_cov(C_{j-1}, U_j, Q_j)``.
    """
    U = np.asarray(U, dtype=float)
    batch, m = U.shape[:-3], U.shape[-3]
    D = np.empty((*batch, m, 4, 4))
    C = np.empty((*batch, m, 6, 6))
    D_prev = np.broadcast_to(np.eye(4), (*batch, 4, 4))
    C_prev = np.zeros((*batch, 6, 6)) if C0 is None else np.asarray(C0, dtype=float)
    for s in range(0, m, BLOCK):
        e = min(m, s + BLOCK)
        Dl = prefix_products(U[..., s:e, :, :])  # local to the block's start
        A = adjoints(Dl)
        S = np.cumsum(A @ Q[..., s:e, :, :] @ np.swapaxes(A, -1, -2), axis=-3)
        S += C_prev[..., None, :, :]
        Ai = _inverse_of_adjoint(A)
        Cb = Ai @ S @ np.swapaxes(Ai, -1, -2)
        C[..., s:e, :, :] = 0.5 * (Cb + np.swapaxes(Cb, -1, -2))
        D[..., s:e, :, :] = D_prev[..., None, :, :] @ Dl
        D_prev, C_prev = D[..., e - 1, :, :], C[..., e - 1, :, :]
    return D, C


def compose(U: np.ndarray, Q: np.ndarray, C0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The whole chain only: (D_m, C_m); identity and C0 (or zero) for an empty chain."""
    if len(U) == 0:
        return np.eye(4), (np.zeros((6, 6)) if C0 is None else np.array(C0, dtype=float))
    D, C = chain(U, Q, C0)
    return D[-1], C[-1]


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """Batched ``lie.exp_se3`` (GTSAM's ``Pose3.Expmap``, [rot, trans]): (m,6) -> (m,4,4)."""
    xi = np.asarray(xi, dtype=float)
    w, v = xi[:, :3], xi[:, 3:]
    th2 = np.einsum("ij,ij->i", w, w)
    th = np.sqrt(th2)
    small = th2 < 1e-10
    ths = np.where(small, 1.0, th)
    # sin(t)/t, (1-cos t)/t^2, (t-sin t)/t^3 with their series where t is tiny
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(ths)) / ths**2)
    c = np.where(small, 1.0 / 6.0 - th2 / 120.0, (ths - np.sin(ths)) / ths**3)
    W = _skew(w)
    W2 = W @ W
    out = np.zeros((len(xi), 4, 4))
    out[:, :3, :3] = np.eye(3) + a[:, None, None] * W + b[:, None, None] * W2
    V = np.eye(3) + b[:, None, None] * W + c[:, None, None] * W2
    out[:, :3, 3] = (V @ v[:, :, None])[:, :, 0]
    out[:, 3, 3] = 1.0
    return out


def inv(T: np.ndarray) -> np.ndarray:
    """Batched rigid inverse of (..., 4,4)."""
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out
