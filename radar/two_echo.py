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
per-snapshot angle grid, then four zooms of 7 x 7 candidates around the
best pair, each a third of the previous step. The search is one compiled
kernel (numba, nopython) looping over snapshots and pairs: each column's
a / |a| and c / |a| are formed once, and a pair costs one K-term product
(b_i^H b_j = conj(c_i) c_j g_ij / (g_ii g_jj)). A fit may hold several
snapshots that share the two angles, each with its own amplitudes (one echo
pair seen in both intervals of a frame): J is summed over them, and a pair's
Gram term is formed once for all.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

#: Zoom stages of the two-echo search after the grid, and their candidates per angle.
ZOOMS = 4
ZOOM_POINTS = 7
#: Each zoom stage spans +-step with ZOOM_POINTS candidates, then shrinks step by this.
ZOOM_SHRINK = 3.0


class PairFit(NamedTuple):
    """Best single echo on the grid and best echo pair (refined), per snapshot."""

    single_power: np.ndarray  # (Q,) power the best single grid echo explains
    single_u: np.ndarray  # (Q,)
    has_pair: np.ndarray  # (Q,) bool: some grid pair is at least the minimum separation apart
    pair_power: np.ndarray  # (Q,) power the best pair explains (-inf without a pair)
    pair_u: np.ndarray  # (Q, 2) the pair, u1 < u2


def fit_pairs(elem: np.ndarray, proj: np.ndarray, y: np.ndarray, grid_u: np.ndarray,
              n_grid: np.ndarray, min_sep_rad: float) -> PairFit:
    """Best single and two-echo fits of snapshots y (Q, K) on padded grids grid_u (Q, U).

    ``n_grid`` (Q,) is each snapshot's number of valid grid points (the rest
    is padding); ``proj`` (Q, K, K) the nuisance projections. Pairs closer
    than ``min_sep_rad`` (in angle) are not considered. Ties go to the first
    grid pair in row-major (u1, u2) order, as a sequential search would.
    Each snapshot is fitted on its own, so its result does not depend on the
    rest of the batch. ``y`` may also be (Q, M, K): M snapshots per fit that
    share the two angles (each with its own amplitudes), e.g. one echo pair
    seen in both intervals of a frame (``n_snap`` of them valid, default all).
    """
    nq = n_grid.size
    out = PairFit(np.empty(nq), np.empty(nq), np.empty(nq, bool), np.empty(nq),
                  np.empty((nq, 2)))
    if nq:
        y = np.asarray(y)
        ys = y[:, None, :] if y.ndim == 2 else y
        proj = np.ascontiguousarray(proj, np.complex128)
        plain = np.all(proj.reshape(nq, -1) == np.eye(elem.size).reshape(-1), axis=1)
        fit_kernel(np.ascontiguousarray(elem, np.float64), proj, plain,
                   np.ascontiguousarray(ys, np.complex128), np.full(nq, ys.shape[1], np.int64),
                   np.ascontiguousarray(grid_u, np.float64),
                   np.ascontiguousarray(n_grid, np.int64), float(min_sep_rad), *out,
                   np.empty(nq), np.empty(nq))
    return out


@njit(cache=True)
def _columns(elem, proj, plain, y, n_snap, u, s, an, cn) -> None:
    """Columns a = P a(u) for the angles u (U,): single-echo powers s (U, M) in each
    of the first ``n_snap`` snapshots y (M, K), the normalised columns a / |a| as
    real stacks (U, 2K) of real over imaginary parts, and cn = c / |a|
    (c = a^H y_m, (U, M)). ``plain``: P is the identity.

    Equally spaced positions get a(u) by the recurrence a_(k+1) = a_k
    exp(j 2 pi (m_(k+1) - m_k) u): two trigonometric calls per column."""
    k = elem.size
    raw = np.empty(k, np.complex128)
    col = np.empty(k, np.complex128)
    step = elem[1] - elem[0] if k > 1 else 0.0
    uniform = True
    for m in range(1, k):
        if abs(elem[m] - elem[m - 1] - step) > 1e-12 * max(abs(step), 1.0):
            uniform = False
    for i in range(u.size):
        if uniform:
            ph = 2.0 * np.pi * elem[0] * u[i]
            cur = complex(np.cos(ph), np.sin(ph))
            dph = 2.0 * np.pi * step * u[i]
            rot = complex(np.cos(dph), np.sin(dph))
            for m in range(k):
                raw[m] = cur
                cur *= rot
        else:
            for m in range(k):
                ph = 2.0 * np.pi * elem[m] * u[i]
                raw[m] = complex(np.cos(ph), np.sin(ph))
        g = 0.0
        for r in range(k):
            if plain:
                acc = raw[r]
            else:
                acc = 0j
                for m in range(k):
                    acc += proj[r, m] * raw[m]
            col[r] = acc
            g += acc.real * acc.real + acc.imag * acc.imag
        g = max(g, 1e-12)
        inv = 1.0 / np.sqrt(g)
        for t in range(n_snap):
            c = 0j
            for r in range(k):
                c += col[r].conjugate() * y[t, r]
            s[i, t] = (c.real * c.real + c.imag * c.imag) / g
            cn[i, t] = c * inv
        for r in range(k):
            an[i, r] = col[r].real * inv
            an[i, k + r] = col[r].imag * inv


@njit(cache=True)
def _best_pair(s, an, cn, n_snap, ang, i0, i1, j0, j1, min_sep_rad, upper):
    """The best pair (J, i, j, found) of column i in [i0, i1) and j in [j0, j1) with
    ang_j - ang_i >= min_sep_rad (and j > i if ``upper``), J summed over the first
    ``n_snap`` snapshots; ties to the first in row-major order. With the normalised
    Gram term G = a_i^H a_j / (|a_i| |a_j|), 2 Re(b_i^H b_j) = 2 Re(conj(cn_i) cn_j G):
    one K-term product per pair, shared by the snapshots."""
    k = an.shape[1] // 2
    best = -np.inf
    found = False
    bi = i0
    bj = j0
    for i in range(i0, i1):
        lo = max(j0, i + 1) if upper else j0
        si = 0.0
        for t in range(n_snap):
            si += s[i, t]
        for j in range(lo, j1):
            if ang[j] - ang[i] < min_sep_rad:
                continue
            g_re = 0.0
            g_im = 0.0
            for r in range(k):
                g_re += an[i, r] * an[j, r] + an[i, k + r] * an[j, k + r]
                g_im += an[i, r] * an[j, k + r] - an[i, k + r] * an[j, r]
            gram = complex(g_re, g_im)
            sj = 0.0
            cross = 0.0
            for t in range(n_snap):
                sj += s[j, t]
                cross += (cn[i, t].conjugate() * cn[j, t] * gram).real
            den = max(1.0 - (g_re * g_re + g_im * g_im), 1e-12)
            jj = (si + sj - 2.0 * cross) / den
            if not found or jj > best:
                best, bi, bj, found = jj, i, j, True
    return best, bi, bj, found


@njit(cache=True)
def fit_kernel(elem, proj, plain, y, n_snap, grid_u, n_grid, min_sep_rad, single_power, single_u,
               has_pair, pair_power, pair_u, own_pair_power, joint_single_power) -> None:
    """fit_pairs' search, fit by fit, into the result arrays (see fit_pairs; ``plain``
    marks the fits whose projection is the identity). ``y`` (Q, M, K) holds each
    fit's snapshots, the first ``n_snap[q]`` valid; the pair maximises the power
    explained summed over them. ``single_power`` / ``single_u`` are the first
    snapshot's own best single grid echo, ``own_pair_power`` the first snapshot's
    power explained by the chosen pair, ``joint_single_power`` the best single
    grid echo shared by all snapshots. For compiled callers."""
    nq, nu = grid_u.shape
    k = elem.size
    ms = y.shape[1]
    z = ZOOM_POINTS
    width = max(nu, 2 * z)
    s = np.empty((width, ms))
    an = np.empty((width, 2 * k))
    cn = np.empty((width, ms), np.complex128)
    ang = np.empty(width)
    cand = np.empty(2 * z)
    diffs = np.empty(max(nu - 1, 1))
    two_u = np.empty(2)
    for q in range(nq):
        n = n_grid[q]
        nm = n_snap[q]
        grid = grid_u[q, :max(n, 1)]
        _columns(elem, proj[q], plain[q], y[q], nm, grid, s, an, cn)
        q1 = 0
        sj_best = -np.inf
        for i in range(n):
            if s[i, 0] > s[q1, 0]:
                q1 = i
            tot = 0.0
            for t in range(nm):
                tot += s[i, t]
            sj_best = max(sj_best, tot)
        single_power[q] = s[q1, 0] if n > 0 else -np.inf
        single_u[q] = grid_u[q, q1]
        joint_single_power[q] = sj_best if n > 0 else -np.inf
        for i in range(n):
            ang[i] = np.arcsin(grid[i])
        best, bi, bj, found = _best_pair(s, an, cn, nm, ang, 0, n, 0, n, min_sep_rad,
                                         min_sep_rad <= 0.0)
        if not found:
            bi = bj = 0
        has_pair[q] = found
        u1 = grid_u[q, bi]
        u2 = grid_u[q, bj]
        if found:
            # Zoom: step from the median grid spacing, then a third of it per stage.
            m = max(n - 1, 1)
            for i in range(m):
                diffs[i] = grid[i + 1] - grid[i] if i + 1 < n else np.inf
            srt = np.sort(diffs[:m])
            step = 0.5 * (srt[(m - 1) // 2] + srt[m // 2])
            for _ in range(ZOOMS):
                for t in range(z):
                    d = step if t == z - 1 else t * (2.0 * step / (z - 1)) - step
                    cand[t] = u1 + d
                    cand[z + t] = u2 + d
                for t in range(2 * z):
                    ang[t] = np.arcsin(min(max(cand[t], -1.0), 1.0))
                _columns(elem, proj[q], plain[q], y[q], nm, cand, s, an, cn)
                zbest, zi, zj, zfound = _best_pair(s, an, cn, nm, ang, 0, z, z, 2 * z,
                                                   min_sep_rad, False)
                if not zfound:
                    break  # no admissible candidate: this and later stages change nothing
                if zbest > best:
                    best, u1, u2 = zbest, cand[zi], cand[zj]
                step = step / ZOOM_SHRINK
        pair_power[q] = best if found else -np.inf
        pair_u[q, 0] = u1
        pair_u[q, 1] = u2
        if found and nm > 1:
            two_u[0], two_u[1] = u1, u2
            _columns(elem, proj[q], plain[q], y[q], 1, two_u, s, an, cn)
            own, _, _, _ = _best_pair(s, an, cn, 1, ang, 0, 1, 1, 2, -np.inf, False)
            own_pair_power[q] = own
        else:
            own_pair_power[q] = pair_power[q]


@njit(cache=True)
def steer(elem, u, out) -> None:
    """a(u)_k = exp(j 2 pi m_k u) into ``out``."""
    for m in range(elem.size):
        ph = 2.0 * np.pi * elem[m] * u
        out[m] = complex(np.cos(ph), np.sin(ph))


@njit(cache=True)
def projected_steer(elem, u, proj, raw, out) -> None:
    """out = proj @ a(u) (``raw`` is scratch for a(u))."""
    steer(elem, u, raw)
    k = elem.size
    for r in range(k):
        acc = 0j
        for m in range(k):
            acc += proj[r, m] * raw[m]
        out[r] = acc


@njit(cache=True)
def amplitudes(elem, proj, y, u1, u2, two):
    """Least-squares complex amplitudes of echoes at u1 (and u2 if ``two``; else the
    second is 0) in snapshot y (K,) after the projection ``proj`` (K, K): the
    normal equations in closed form."""
    k = elem.size
    raw = np.empty(k, np.complex128)
    a1 = np.empty(k, np.complex128)
    a2 = np.empty(k, np.complex128)
    projected_steer(elem, u1, proj, raw, a1)
    g11 = 0.0
    r1 = 0j
    for r in range(k):
        g11 += (a1[r].conjugate() * a1[r]).real
        r1 += a1[r].conjugate() * y[r]
    if not two:
        return r1 / max(g11, 1e-300), 0j
    projected_steer(elem, u2, proj, raw, a2)
    g22 = 0.0
    g12 = 0j
    r2 = 0j
    for r in range(k):
        g22 += (a2[r].conjugate() * a2[r]).real
        g12 += a1[r].conjugate() * a2[r]
        r2 += a2[r].conjugate() * y[r]
    det = max(g11 * g22 - (g12.real * g12.real + g12.imag * g12.imag), 1e-300)
    return (g22 * r1 - g12 * r2) / det, (g11 * r2 - g12.conjugate() * r1) / det


def ls_amplitudes(elem: np.ndarray, proj: np.ndarray, y: np.ndarray, us: np.ndarray) -> np.ndarray:
    """Least-squares complex amplitudes (Q, E) of E = 1 or 2 echoes at us (Q, E) in
    snapshots y (Q, K) after the projections proj (Q, K, K)."""
    if us.shape[1] not in (1, 2):
        raise ValueError(f"us must hold 1 or 2 echoes per snapshot, got {us.shape[1]}")
    return _ls_batch(np.ascontiguousarray(elem, np.float64),
                     np.ascontiguousarray(proj, np.complex128),
                     np.ascontiguousarray(y, np.complex128),
                     np.ascontiguousarray(us, np.float64))


@njit(cache=True)
def _ls_batch(elem, proj, y, us):
    """ls_amplitudes row by row."""
    nq, ne = us.shape
    out = np.empty((nq, ne), np.complex128)
    for q in range(nq):
        c1, c2 = amplitudes(elem, proj[q], y[q], us[q, 0], us[q, ne - 1], ne == 2)
        out[q, 0] = c1
        if ne == 2:
            out[q, 1] = c2
    return out
