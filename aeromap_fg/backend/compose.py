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

The functions take leading batch dimensions (``(..., m, 4, 4)``: many chains of one
length at once), except ``compose`` (one chain); ``segments`` and ``compose_many`` take
many segments of one timeline (the smoothed output's segments between keys).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator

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
    """Batched ``lie.adjoint``: Ad(T) for each pose of (..., 4,4).  Deprecated (it was removed
    without a deprecation in ad6cdb8 and is kept as this alias): use ``lie.adjoint`` per pose, or ``transport``."""
    warnings.warn("aeromap_fg.backend.compose.adjoints is deprecated; use lie.adjoint or compose.transport",
                  DeprecationWarning, stacklevel=2)
    return _adjoint_set(np.asarray(T, dtype=float))[0]


def adjoints_inv(T: np.ndarray) -> np.ndarray:
    """Batched ``lie.adjoint_inv``: Ad(T^-1) for each pose of (..., 4,4), [rot, trans] tangent."""
    return _adjoint_set(T)[2]


def transport(C: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``Ad(T^-1) C Ad(T^-1)^T`` for each pose of (..., 4,4): a covariance at the start of
    ``T`` carried to its end (``C`` broadcasts: one (6,6) for all poses, or one each)."""
    R = T[..., :3, :3]
    B = _skew(T[..., :3, 3]) @ R
    # only the two blocks it needs (``_adjoint_set``'s Ad(T^-1) and its transpose)
    return _blocks(R.swapaxes(-1, -2), B.swapaxes(-1, -2), True) @ C @ _blocks(R, B, False)


_SKEW_INDEX = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_SKEW_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])


def _skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices, in two array operations."""
    return v[..., _SKEW_INDEX] * _SKEW_SIGN


def _blocks(diag: np.ndarray, off: np.ndarray, lower: bool) -> np.ndarray:
    """(..., 6, 6) ``[[d, 0], [o, d]]`` (``lower``) or ``[[d, o], [0, d]]``, contiguous."""
    out = np.zeros((*diag.shape[:-2], 6, 6))
    out[..., :3, :3] = diag
    out[..., 3:, 3:] = diag
    if lower:
        out[..., 3:, :3] = off
    else:
        out[..., :3, 3:] = off
    return out


def _adjoint_set(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``Ad(T)``, ``Ad(T)^T``, ``Ad(T^-1)``, ``Ad(T^-1)^T`` of (..., 4,4), each contiguous.

    With ``B = t^ R``: ``Ad(T) = [[R, 0], [B, R]]`` and ``Ad(T^-1) = [[R^T, 0], [B^T, R^T]]``
    (since ``(R^T t)^ = R^T t^ R``), so all four are blocks of ``R`` and ``B``; built
    contiguous because numpy's batched matmul is several times slower on a transposed view."""
    R = T[..., :3, :3]
    B = _skew(T[..., :3, 3]) @ R
    Rt, Bt = R.swapaxes(-1, -2), B.swapaxes(-1, -2)
    return _blocks(R, B, True), _blocks(Rt, Bt, False), _blocks(Rt, Bt, True), _blocks(R, B, False)


def chain(U: np.ndarray, Q: np.ndarray, C0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Every prefix of the chain U_1 .. U_m: (D (...,m,4,4), C (...,m,6,6)), ``C_0 = C0`` (zero if None).

    Equal, to rounding, to ``D_j = D_{j-1} @ U_j``, ``C_j = propagate_cov(C_{j-1}, U_j, Q_j)``.
    """
    U = np.asarray(U, dtype=float)
    batch, m = U.shape[:-3], U.shape[-3]
    D = np.empty((*batch, m, 4, 4))
    C = np.empty((*batch, m, 6, 6))
    D_prev = None  # identity
    C_prev = None if C0 is None else np.asarray(C0, dtype=float)
    for s in range(0, m, BLOCK):
        e = min(m, s + BLOCK)
        Dl = prefix_products(U[..., s:e, :, :])  # local to the block's start
        A, At, Ai, Ait = _adjoint_set(Dl)
        S = _cumsum(A @ Q[..., s:e, :, :] @ At)
        if C_prev is not None:
            S += C_prev[..., None, :, :]
        Cb = Ai @ S @ Ait
        C[..., s:e, :, :] = 0.5 * (Cb + Cb.swapaxes(-1, -2))
        D[..., s:e, :, :] = Dl if D_prev is None else D_prev[..., None, :, :] @ Dl
        D_prev, C_prev = D[..., e - 1, :, :], C[..., e - 1, :, :]
    return D, C


def _cumsum(G: np.ndarray) -> np.ndarray:
    """Cumulative sum along the chain axis of (..., m, 6, 6) (flattened: faster in numpy)."""
    shape = G.shape
    return np.cumsum(G.reshape(*shape[:-2], 36), axis=-2).reshape(shape)


def compose(U: np.ndarray, Q: np.ndarray, C0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The whole chain only: (D_m, C_m); identity and C0 (or zero) for an empty chain.

    One chain (``U`` (m,4,4), ``Q`` (m,6,6), ``C0`` (6,6)), no batch dimensions: many
    segments of one timeline go to ``compose_many``.  ``chain``'s last entry without its
    per-prefix covariances: the noise of every step is carried to its block's start and
    summed, and only the sum is carried to the end."""
    U, Q = np.asarray(U, dtype=float), np.asarray(Q, dtype=float)
    C = np.zeros((6, 6)) if C0 is None else np.array(C0, dtype=float)
    if U.ndim != 3 or U.shape[1:] != (4, 4) or Q.shape != (len(U), 6, 6) or C.shape != (6, 6):
        raise ValueError(f"compose: one chain, U (m,4,4), Q (m,6,6), C0 (6,6); got U {U.shape}, Q {Q.shape}, "
                         f"C0 {C.shape} (many segments: compose_many)")
    if len(U) == 0:
        return np.eye(4), C
    return _compose_blocks(U, Q, C)


def _compose_blocks(U: np.ndarray, Q: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(D_m, C_m) of chains (..., m,4,4) (m >= 1) from ``C`` (..., 6,6), block by block:
    each step's noise carried to its block's start and summed (``_block_noise``), the sum
    carried to the block's end once."""
    m = U.shape[-3]
    D = None
    for s in range(0, m, BLOCK):
        e = min(m, s + BLOCK)
        Dl = prefix_products(U[..., s:e, :, :])
        C = transport(C + _block_noise(Dl, Q[..., s:e, :, :]), Dl[..., -1, :, :])
        C = 0.5 * (C + C.swapaxes(-1, -2))
        D = Dl[..., -1, :, :] if D is None else D @ Dl[..., -1, :, :]
    return D, C


def _block_noise(Dl: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``sum_i Ad(Dl_i) Q_i Ad(Dl_i)^T`` along the chain axis of (..., m,4,4), (..., m,6,6):
    a block's step noises carried to its start (only ``Ad`` and its transpose are built)."""
    R = Dl[..., :3, :3]
    B = _skew(Dl[..., :3, 3]) @ R
    A = _blocks(R, B, True)
    return (A @ Q @ _blocks(R.swapaxes(-1, -2), B.swapaxes(-1, -2), False)).sum(axis=-3)


def padded_groups(U: np.ndarray, Q: np.ndarray | None, a: np.ndarray, b: np.ndarray,
                   batch: int) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]]:
    """The steps of segments ``(a_s, b_s)``, grouped by padded length (``_by_width``), at
    most ``batch`` steps per group: ``(g, valid, Ug, Qg)`` with ``g`` the segments'
    positions in ``a``, ``valid`` (len(g), L) where ``j < b - a``, ``Ug`` (len(g), L, 4,4)
    padded with identity steps and ``Qg`` with zero noise (None when ``Q`` is None)."""
    m = b - a
    for L, group in _by_width(m):
        per = max(1, batch // L)
        j = np.arange(L)
        for s in range(0, len(group), per):
            g = group[s:s + per]
            valid = j[None, :] < m[g, None]
            idx = np.where(valid, a[g, None] + 1 + j[None, :], 0)
            Ug = np.where(valid[..., None, None], U[idx], np.eye(4))
            Qg = None if Q is None else np.where(valid[..., None, None], Q[idx], 0.0)
            yield g, valid, Ug, Qg


def conditional_offsets(D: np.ndarray, Q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``xi_p = Ad(D_p^-1) sum_{q<=p} Ad(D_q) Q_q Ad(D_q)^T v`` for the prefixes ``D``
    (k, L, 4,4) of k chains, their steps' noise ``Q`` (k, L, 6,6) and one ``v`` (k, 6) per
    chain: (k, L, 6).

    ``C_p Ad(D_p)^T v`` with ``C_p`` the chain's covariance at prefix p (``chain``), since
    ``C_p = Ad(D_p^-1) S_p Ad(D_p^-1)^T`` and ``Ad(D_p^-1)^T Ad(D_p)^T = I``: the noise carried
    to the chain's start acts on a vector per step, so no 6x6 covariance is formed per
    step (``Ad`` applied as its 3x3 blocks ``R`` and ``B = t^ R``)."""
    R = D[..., :3, :3]
    Rt = R.swapaxes(-1, -2)
    B = _skew(D[..., :3, 3]) @ R
    Bt = B.swapaxes(-1, -2)
    vr, vt = v[:, None, :3, None], v[:, None, 3:, None]
    u = np.concatenate([Rt @ vr + Bt @ vt, Rt @ vt], axis=-2)  # Ad(D_q)^T v
    y = Q @ u
    z = np.concatenate([R @ y[..., :3, :], B @ y[..., :3, :] + R @ y[..., 3:, :]], axis=-2)  # Ad(D_q) Q_q u
    S = np.cumsum(z, axis=1)
    return np.concatenate([Rt @ S[..., :3, :], Bt @ S[..., :3, :] + Rt @ S[..., 3:, :]], axis=-2)[..., 0]


def segments(U: np.ndarray, Q: np.ndarray | None, a: np.ndarray, b: np.ndarray,
             batch: int = 16384) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]]:
    """Many chains of one timeline at once: for each segment ``(a_s, b_s)`` (``a_s < b_s``)
    the prefixes of ``U[a_s+1] ... U[b_s]`` (``U[i]``: the step into index ``i``).

    Yields ``(g, D, C, valid)`` per group of segments: ``g`` their positions in ``a``,
    ``D`` (len(g), L, 4,4) with ``D[s, j]`` the chain from ``a`` to ``a + 1 + j``, ``C``
    its covariances (``chain``; None when ``Q`` is None: poses only), ``valid`` (len(g), L)
    where ``j < b - a``.  Segments are grouped by length, padded (to the next power of two
    up to 16 steps, to the next multiple of 16 above: ``_by_width``) with identity steps of
    zero noise (which leave every prefix unchanged), at most ``batch`` steps per group
    (bounds the memory)."""
    a, b = np.asarray(a, dtype=int), np.asarray(b, dtype=int)
    for g, valid, Ug, Qg in padded_groups(U, Q, a, b, batch):
        if Qg is None:
            yield g, prefix_products(Ug), None, valid
        else:
            D, C = chain(Ug, Qg)
            yield g, D, C, valid


def _by_width(m: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
    """Segments of lengths ``m`` grouped by the length they are padded to: the next power
    of two up to 16 steps, the next multiple of 16 above (a third fewer padded steps than
    powers of two for the one-second segments of a 1 Hz flight)."""
    m = np.maximum(m, 1)
    width = np.where(m <= 16, 2 ** np.ceil(np.log2(m)).astype(int), -(-m // 16) * 16)
    for L in np.unique(width):
        yield int(L), np.flatnonzero(width == L)


def compose_many(U: np.ndarray, Q: np.ndarray, a: np.ndarray, b: np.ndarray, C0: np.ndarray,
                 batch: int = 16384) -> tuple[np.ndarray, np.ndarray]:
    """``compose`` of many segments ``(a_s, b_s)`` (``a_s < b_s``) of one timeline at once
    (``U[i]``: the step into index ``i``), each from its own ``C0[s]``: (D (k,4,4), C (k,6,6)).
    Grouped and padded as ``segments``, composed block by block as ``compose``."""
    a, b = np.asarray(a, dtype=int), np.asarray(b, dtype=int)
    D_out = np.empty((len(a), 4, 4))
    C_out = np.empty((len(a), 6, 6))
    for g, _, Ug, Qg in padded_groups(U, Q, a, b, batch):
        D_out[g], C_out[g] = _compose_blocks(Ug, Qg, np.array(C0[g], dtype=float))
    return D_out, C_out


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
    Rt = T[..., :3, :3].swapaxes(-1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out
