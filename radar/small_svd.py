"""Thin singular value decomposition of small complex matrices, compiled (one-sided Jacobi).

The split decision (radar.fmcw_split) decomposes the span of a few steering
vectors (a K x P matrix, K = 8 channels, P = 5 face points) several times a
group; LAPACK's SVD through numba costs microseconds a call in copies and
workspace for so small a matrix. One-sided (Hestenes) Jacobi rotates pairs of
columns until all are orthogonal: then the columns' norms are the singular
values and the normalised columns the left singular vectors. For K x P with
P <= K it converges in a few sweeps of P (P - 1) / 2 rotations of O(K) each,
and is at least as accurate as LAPACK's (Jacobi computes even small singular
values to high relative accuracy).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Columns count as orthogonal when |a_p^H a_q| <= ORTHO_TOL M |a_p| |a_q| (M rows: the
#: rounding of the product itself is about M machine epsilons).
ORTHO_TOL = 4.0 * np.finfo(np.float64).eps
#: Most sweeps over all column pairs (convergence is quadratic; small matrices need < 10).
MAX_SWEEPS = 40


@njit(cache=True)
def _norms2(wr, wi, norm2) -> None:
    """Squared norms of the columns (rows of ``wr`` + j ``wi``) into ``norm2``."""
    for c in range(wr.shape[0]):
        acc = 0.0
        for r in range(wr.shape[1]):
            acc += wr[c, r] * wr[c, r] + wi[c, r] * wi[c, r]
        norm2[c] = acc


@njit(cache=True)
def _orthogonalise(wr, wi, norm2, p, q, tol) -> bool:
    """Rotate columns p and q (rows of ``wr`` + j ``wi``) to be orthogonal, updating
    their squared norms; False if they already are (within ``tol``)."""
    m = wr.shape[1]
    # gamma = a_p^H a_q
    g_re = 0.0
    g_im = 0.0
    for r in range(m):
        g_re += wr[p, r] * wr[q, r] + wi[p, r] * wi[q, r]
        g_im += wr[p, r] * wi[q, r] - wi[p, r] * wr[q, r]
    g_abs = np.sqrt(g_re * g_re + g_im * g_im)
    alpha, beta = norm2[p], norm2[q]
    if g_abs <= tol * np.sqrt(alpha * beta) or g_abs == 0.0:
        return False
    # a_q e^(-j phi) makes the pair's Gram matrix real; then the real rotation.
    e_re, e_im = g_re / g_abs, -g_im / g_abs
    zeta = (beta - alpha) / (2.0 * g_abs)
    t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
    cs = 1.0 / np.sqrt(1.0 + t * t)
    sn = cs * t
    for r in range(m):
        qr = wr[q, r] * e_re - wi[q, r] * e_im
        qi = wr[q, r] * e_im + wi[q, r] * e_re
        pr, pi = wr[p, r], wi[p, r]
        wr[p, r] = cs * pr - sn * qr
        wi[p, r] = cs * pi - sn * qi
        wr[q, r] = sn * pr + cs * qr
        wi[q, r] = sn * pi + cs * qi
    norm2[p] = alpha - t * g_abs
    norm2[q] = beta + t * g_abs
    return True


@njit(cache=True)
def thin_svd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left singular vectors (M, R) and singular values (R,), largest first, of a (M, N)
    complex matrix, R = min(M, N): what ``np.linalg.svd(a, full_matrices=False)``
    gives as its first two outputs, up to a unit phase of each left vector. (N > M,
    not the case this is for, goes to LAPACK.)

    A left vector whose singular value is zero (exactly; a rank-deficient ``a``)
    is returned as zeros: it is arbitrary, and the callers use only the left
    vectors of nonzero singular values.
    """
    m, n = a.shape
    if n > m:
        left_l, sv_l, _ = np.linalg.svd(a, full_matrices=False)
        return left_l, sv_l
    wr = np.empty((n, m))
    wi = np.empty((n, m))
    for c in range(n):
        for r in range(m):
            wr[c, r] = a[r, c].real
            wi[c, r] = a[r, c].imag
    norm2 = np.empty(n)
    _norms2(wr, wi, norm2)
    tol = ORTHO_TOL * max(m, 1)
    for _ in range(MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                rotated |= _orthogonalise(wr, wi, norm2, p, q, tol)
        _norms2(wr, wi, norm2)  # afresh: the updates accumulate rounding
        if not rotated:
            break
    order = np.argsort(-norm2, kind="mergesort")
    left = np.zeros((m, n), np.complex128)
    sv = np.empty(n)
    for i in range(n):
        c = order[i]
        s = np.sqrt(max(norm2[c], 0.0))
        sv[i] = s
        if s > 0.0:
            for r in range(m):
                left[r, i] = complex(wr[c, r] / s, wi[c, r] / s)
    return left, sv
