"""Coherent one- and two-echo least-squares fits of many array snapshots at once.

An array snapshot y (K channels) holding echoes from angles u = sin(theta) is
fitted by steering vectors a(u)_k = exp(j 2 pi m_k u) (m_k element positions in
wavelengths) after a per-snapshot nuisance projection P (which removes echoes
known to belong to other targets). The power one echo at u explains is
s = |a^H y|^2 / |a|^2 (a = P a(u)); two echoes at (u1, u2) explain

    J = (g22 |c1|^2 + g11 |c2|^2 - 2 Re(conj(c1) g12 c2)) / (g11 g22 - |g12|^2)
      = (s1 + s2 - 2 Re(b1^H b2)) / (1 - |g12|^2 / (g11 g22)),

c_i = a_i^H y, g_ij = a_i^H a_j, b_i = a_i c_i / g_ii: the projection of y
onto span(a1, a2). The two-echo fit is a grid search over all pairs of a
per-snapshot angle grid, then three zooms of 11 x 11 candidates around the
best pair, each a fifth of the previous step. Every snapshot of a batch is
fitted in the same array operations: grids are padded (and masked), and the
pair search over U angles is the U x U matrix of J from three real matrix
products (Re and Im of the normalised Gram matrix, and
Re(b_i^H b_j)).
"""

from __future__ import annotations

from functools import lru_cache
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
    """exp(j 2 pi m_k u) as (..., K, U) for u of shape (..., U), complex128.

    For element positions symmetric about the centre (m_(K-1-k) = -m_k) only
    half the exponentials are computed; the other half are their conjugates.
    """
    half = _symmetric_half(tuple(elem.tolist()))
    if half is None:
        return np.exp(2j * np.pi * elem[:, None] * u[..., None, :])
    right = np.exp(2j * np.pi * elem[half:, None] * u[..., None, :])
    left = right[..., ::-1, :].conj() if 2 * half == elem.size else right[..., :0:-1, :].conj()
    return np.concatenate([left, right], axis=-2)


@lru_cache(maxsize=16)
def _symmetric_half(elem: tuple[float, ...]) -> int | None:
    """Index of the first non-negative position if positions are symmetric, else None."""
    m = np.asarray(elem)
    if m.size < 2 or not np.array_equal(m, -m[::-1]) or not np.all(np.diff(m) > 0):
        return None
    return m.size // 2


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
    order = np.argsort(n_grid, kind="stable") if nq > CHUNK else np.arange(nq)
    for start in range(0, nq, CHUNK):
        sel = order[start:start + CHUNK]
        width = max(int(n_grid[sel].max()), 2)
        part = _fit_chunk(elem, proj[sel], y[sel], grid_u[sel, :width], n_grid[sel], min_sep_rad)
        for dst, src in zip(out, part, strict=True):
            dst[sel] = src
    return out


def _fit_chunk(elem, proj, y, grid_u, n_grid, min_sep_rad) -> PairFit:
    """fit_pairs for one chunk."""
    nq, nu = grid_u.shape
    rows = np.arange(nq)
    s, an, b = _columns(elem, proj, y, grid_u)
    valid = np.arange(nu) < n_grid[:, None]
    single = np.where(valid, s, -np.inf)
    q1 = np.argmax(single, axis=1)
    single_power, single_u = single[rows, q1], grid_u[rows, q1]

    ang = np.where(valid, np.arcsin(grid_u), np.nan)
    ok = (ang[:, None, :] - ang[:, :, None]) >= min_sep_rad  # False wherever padding
    if min_sep_rad <= 0.0:
        ok &= np.triu(np.ones((nu, nu), bool), k=1)
    j = _pair_power(s, an, b, s, an, b)
    flat = np.argmax(np.where(ok, j, -np.inf).reshape(nq, -1), axis=1)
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
    z = ZOOM_POINTS
    for _ in range(ZOOMS):
        # np.linspace(-step, step, ZOOM_POINTS), row by row.
        d = frac * (2.0 * step[:, None] / (z - 1)) - step[:, None]
        d[:, -1] = step
        cand = np.concatenate([u1[:, None] + d, u2[:, None] + d], axis=1)  # (Q, 2Z)
        ang = np.arcsin(np.clip(cand, -1, 1))
        ok = (ang[:, None, z:] - ang[:, :z, None]) >= min_sep_rad
        active &= ok.reshape(nq, -1).any(axis=1)
        s, an, b = _columns(elem, proj, y, cand)
        jj = _pair_power(s[:, :z], an[..., :z], b[..., :z], s[:, z:], an[..., z:], b[..., z:])
        q = np.argmax(np.where(ok, jj, -np.inf).reshape(nq, -1), axis=1)
        jq = jj.reshape(nq, -1)[rows, q]
        better = active & (jq > best)
        u1 = np.where(better, cand[rows, q // z], u1)
        u2 = np.where(better, cand[rows, z + q % z], u2)
        best = np.where(better, jq, best)
        step = step / 5.0
    return PairFit(single_power, single_u, has_pair, np.where(has_pair, best, -np.inf),
                   np.stack([u1, u2], axis=1))


def _columns(elem, proj, y, u):
    """For steering columns a = P a(u) (Q, K, U): single-echo powers s (Q, U), the
    normalised columns a / |a| and b = sqrt(2) a c / |a|^2, both as real stacks
    (Q, 2K, U) of real over imaginary parts."""
    a = proj @ steering(elem, u)
    c = np.einsum("qku,qk->qu", a.conj(), y)
    g = np.einsum("qku,qku->qu", a.real, a.real) + np.einsum("qku,qku->qu", a.imag, a.imag)
    g = np.maximum(g, 1e-12)
    s = (c.real**2 + c.imag**2) / g
    an = a / np.sqrt(g)[:, None, :]
    b = a * (np.sqrt(2.0) * c / g)[:, None, :]
    return (s, np.concatenate([an.real, an.imag], axis=1),
            np.concatenate([b.real, b.imag], axis=1))


def _pair_power(s1, an1, b1, s2, an2, b2):
    """J for every pair of column i of set 1 and column j of set 2: (Q, I, J)."""
    k = an1.shape[1] // 2
    t1 = an1.transpose(0, 2, 1)
    g_re = np.matmul(t1, an2)  # Re(a_i^H a_j) / (|a_i| |a_j|)
    g_im = np.matmul(t1, np.concatenate([an2[:, k:], -an2[:, :k]], axis=1))  # Im(...)
    cross = np.matmul(b1.transpose(0, 2, 1), b2)  # 2 Re(b_i^H b_j)
    j = s1[:, :, None] + s2[:, None, :]
    j -= cross
    np.square(g_re, out=g_re)
    np.square(g_im, out=g_im)
    g_re += g_im
    np.subtract(1.0, g_re, out=g_re)
    np.maximum(g_re, 1e-12, out=g_re)
    j /= g_re
    return j


def ls_amplitudes(elem: np.ndarray, proj: np.ndarray, y: np.ndarray, us: np.ndarray) -> np.ndarray:
    """Least-squares complex amplitudes (Q, E) of E = 1 or 2 echoes at us (Q, E) in
    snapshots y (Q, K): the normal equations, solved in closed form."""
    a = proj @ steering(elem, us)
    ah = a.conj().transpose(0, 2, 1)
    gram = ah @ a
    rhs = (ah @ y[..., None])[..., 0]
    if us.shape[1] == 1:
        return rhs / np.maximum(gram[:, :, 0].real, 1e-300)
    det = np.maximum(gram[:, 0, 0].real * gram[:, 1, 1].real - np.abs(gram[:, 0, 1]) ** 2, 1e-300)
    return np.stack([gram[:, 1, 1] * rhs[:, 0] - gram[:, 0, 1] * rhs[:, 1],
                     gram[:, 0, 0] * rhs[:, 1] - gram[:, 1, 0] * rhs[:, 0]], axis=1) / det[:, None]
