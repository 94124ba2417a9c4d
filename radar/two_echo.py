"""Coherent one- and two-echo least-squares fits of many array snapshots at once.

An array snapshot y (K channels) holding echoes from angles u = sin(theta) is
fitted by steering vectors a(u)_k = exp(j 2 pi m_k u) (m_k element positions in
wavelengths) after a per-snapshot nuisance projection P (which removes echoes
known to belong to other targets). The power one echo at u explains is
|a^H y|^2 / |a|^2 (a = P a(u)); two echoes at (u1, u2) explain

    J = (g22 |c1|^2 + g11 |c2|^2 - 2 Re(conj(c1) g12 c2)) / (g11 g22 - |g12|^2),

c_i = a_i^H y, g_ij = a_i^H a_j: the projection of y onto span(a1, a2). The
two-echo fit is a grid search over all pairs of a per-snapshot angle grid,
then three zooms of 11 x 11 candidates around the best pair, each a fifth of
the previous step. Every snapshot of a batch is fitted in the same array
operations: grids are padded to the longest and masked, and the pair search
over a grid of U angles is the U x U matrix of J, built from three real
matrix products (Re and Im of the Gram matrix, and Re of conj(c_i) g_ij c_j
= (B^H B)_ij with B = a diag(c)).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Zoom stages of the two-echo search after the grid, and their candidates per angle.
ZOOMS = 3
ZOOM_POINTS = 11
#: Snapshots fitted together (their U x U pair matrices should stay in cache).
CHUNK = 64


class PairFit(NamedTuple):
    """Best single echo on the grid and best echo pair (refined), per snapshot."""

    single_power: np.ndarray  # (Q,) power the best single grid echo explains
    single_u: np.ndarray  # (Q,)
    has_pair: np.ndarray  # (Q,) bool: some grid pair is at least the minimum separation apart
    pair_power: np.ndarray  # (Q,) power the best pair explains (-inf without a pair)
    pair_u: np.ndarray  # (Q, 2) the pair, u1 < u2


def steering(elem: np.ndarray, u: np.ndarray) -> np.ndarray:
    """exp(j 2 pi m_k u) as (..., K, U) for u of shape (..., U)."""
    return np.exp(2j * np.pi * elem[:, None] * u[..., None, :])


def fit_pairs(elem: np.ndarray, proj: np.ndarray, y: np.ndarray, grid_u: np.ndarray,
              n_grid: np.ndarray, min_sep_rad: float) -> PairFit:
    """Best single and two-echo fits of snapshots y (Q, K) on padded grids grid_u (Q, U).

    ``n_grid`` (Q,) is each snapshot's number of valid grid points (the rest
    is padding); ``proj`` (Q, K, K) the nuisance projections. Pairs closer
    than ``min_sep_rad`` (in angle) are not considered. Ties go to the first
    grid pair in row-major (u1, u2) order, as a sequential search would.
    Snapshots are fitted in chunks of similar grid length (less padding, and
    the U x U matrices stay in cache).
    """
    nq = n_grid.size
    out = PairFit(np.empty(nq), np.empty(nq), np.empty(nq, bool), np.empty(nq),
                  np.empty((nq, 2)))
    order = np.argsort(n_grid, kind="stable")
    for start in range(0, nq, CHUNK):
        sel = order[start:start + CHUNK]
        width = max(int(n_grid[sel].max()), 2)
        part = _fit_chunk(elem, proj[sel], y[sel], grid_u[sel, :width], n_grid[sel], min_sep_rad)
        for dst, src in zip(out, part, strict=True):
            dst[sel] = src
    return out


def _fit_chunk(elem, proj, y, grid_u, n_grid, min_sep_rad) -> PairFit:
    nq, nu = grid_u.shape
    valid = np.arange(nu) < n_grid[:, None]
    a = proj @ steering(elem, grid_u)  # (Q, K, U)
    c = np.einsum("qku,qk->qu", a.conj(), y)
    pc = c.real**2 + c.imag**2
    g_diag = np.sum(a.real**2 + a.imag**2, axis=1)  # (Q, U)
    single = np.where(valid, pc / np.maximum(g_diag, 1e-12), -np.inf)
    q1 = np.argmax(single, axis=1)
    rows = np.arange(nq)
    single_power, single_u = single[rows, q1], grid_u[rows, q1]

    ang = np.arcsin(grid_u)
    ok = ((ang[:, None, :] - ang[:, :, None] >= min_sep_rad)
          & valid[:, :, None] & valid[:, None, :])
    ok &= np.triu(np.ones((nu, nu), bool), k=1)
    j = _pair_power_matrix(a, c, pc, g_diag)
    j[~ok] = -np.inf
    flat = np.argmax(j.reshape(nq, -1), axis=1)
    has_pair = ok.reshape(nq, -1)[rows, flat]
    best = j.reshape(nq, -1)[rows, flat]
    u1 = grid_u[rows, flat // nu]
    u2 = grid_u[rows, flat % nu]

    # Zoom: step from the median grid spacing, then a fifth of it per stage.
    diffs = np.where(valid[:, 1:], np.diff(grid_u, axis=1), np.inf)
    diffs.sort(axis=1)
    m = np.maximum(n_grid - 1, 1)
    step = 0.5 * (diffs[rows, (m - 1) // 2] + diffs[rows, m // 2])
    active = has_pair.copy()
    frac = np.arange(ZOOM_POINTS)
    for _ in range(ZOOMS):
        # np.linspace(-step, step, ZOOM_POINTS), row by row.
        d = frac * (2.0 * step[:, None] / (ZOOM_POINTS - 1)) - step[:, None]
        d[:, -1] = step
        c1, c2 = u1[:, None] + d, u2[:, None] + d
        ok = (np.arcsin(np.clip(c2, -1, 1))[:, None, :]
              - np.arcsin(np.clip(c1, -1, 1))[:, :, None]) >= min_sep_rad
        active &= ok.reshape(nq, -1).any(axis=1)
        jj = _pair_power_cross(proj @ steering(elem, c1), proj @ steering(elem, c2), y)
        jj[~ok] = -np.inf
        q = np.argmax(jj.reshape(nq, -1), axis=1)
        jq = jj.reshape(nq, -1)[rows, q]
        better = active & (jq > best)
        u1 = np.where(better, c1[rows, q // ZOOM_POINTS], u1)
        u2 = np.where(better, c2[rows, q % ZOOM_POINTS], u2)
        best = np.where(better, jq, best)
        step = step / 5.0
    return PairFit(single_power, single_u, has_pair, np.where(has_pair, best, -np.inf),
                   np.stack([u1, u2], axis=1))


def ls_amplitudes(elem: np.ndarray, proj: np.ndarray, y: np.ndarray, us: np.ndarray) -> np.ndarray:
    """Least-squares complex amplitudes (Q, E) of echoes at us (Q, E) in snapshots y (Q, K)."""
    a = proj @ steering(elem, us)
    return (np.linalg.pinv(a) @ y[..., None])[..., 0]


def _pair_power_matrix(a, c, pc, g_diag):
    """J for every grid pair (i, j): (Q, U, U) from one grid's columns a (Q, K, U)."""
    re_im = np.concatenate([a.real, a.imag], axis=1)  # (Q, 2K, U)
    im_re = np.concatenate([a.imag, -a.real], axis=1)
    b = a * c[:, None, :]
    b_stack = np.concatenate([b.real, b.imag], axis=1)
    t = re_im.transpose(0, 2, 1)
    g_re = np.matmul(t, re_im)  # Re(a_i^H a_j)
    g_im = np.matmul(t, im_re)  # Im(a_i^H a_j)
    cross = np.matmul(b_stack.transpose(0, 2, 1), b_stack)  # Re(conj(c_i) g_ij c_j)
    num = g_diag[:, None, :] * pc[:, :, None]
    num += g_diag[:, :, None] * pc[:, None, :]
    cross *= 2.0
    num -= cross
    np.square(g_re, out=g_re)
    np.square(g_im, out=g_im)
    g_re += g_im
    det = np.multiply(g_diag[:, :, None], g_diag[:, None, :], out=g_im)
    det -= g_re
    np.maximum(det, 1e-12, out=det)
    num /= det
    return num


def _pair_power_cross(a1, a2, y):
    """J for pairs (a1 column i, a2 column j): (Q, I, J)."""
    g11 = np.sum(a1.real**2 + a1.imag**2, axis=1)
    g22 = np.sum(a2.real**2 + a2.imag**2, axis=1)
    g12 = np.matmul(a1.conj().transpose(0, 2, 1), a2)
    c1 = np.einsum("qki,qk->qi", a1.conj(), y)
    c2 = np.einsum("qkj,qk->qj", a2.conj(), y)
    num = (g22[:, None, :] * (c1.real**2 + c1.imag**2)[:, :, None]
           + g11[:, :, None] * (c2.real**2 + c2.imag**2)[:, None, :]
           - 2.0 * np.real(c1.conj()[:, :, None] * g12 * c2[:, None, :]))
    det = g11[:, :, None] * g22[:, None, :] - (g12.real**2 + g12.imag**2)
    return num / np.maximum(det, 1e-12)
