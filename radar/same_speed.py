"""Separating targets that share one Doppler peak, from N equally spaced frequencies.

At a Doppler peak the N compensated channel values follow (PATENT_NOTES §2)::

    S_i = sum_k A_k z_k**i,   z_k = exp(-j psi_k),   psi_k = 4 pi df R_k / c

(this module's sign: the received phase is -4 pi f R / c, so the phase falls
with frequency). Each target costs three real unknowns (a complex amplitude
and a range), and N complex values are 2N real numbers, so N frequencies
determine at most floor(2N/3) targets: 1 for N = 2, 2 for N = 3 (the patent's
closed form), 2 for N = 4, 3 for N = 5, 4 for N = 6. The patent's "N - 1
targets from N frequencies" holds for N <= 3 only; ``max_targets(N)`` is the
count used here.

Solvers, all vectorised over peaks:
- one target: the maximum-likelihood unit-circle tone (periodogram maximum
  over the N values, Newton steps from the pulse-pair estimate); for N = 2
  this is psi = arg(S1 conj(S2)).
- two targets, N = 3: the closed form psi = -(atan2(gamma, beta) +-
  arccos(-alpha / (2 sqrt(beta^2 + gamma^2)))) of the notes, with
  A = (S1 zb - S2) / (zb - za), B = (S2 - S1 za) / (zb - za).
- k targets, N >= 4: forward-backward matrix pencil (undamped tones share
  their poles between the data and its conjugate reverse), poles projected on
  the unit circle, amplitudes by least squares.

Model order: the smallest k whose fit residual is consistent with the noise
(2 residual / var ~ chi-square with 2N - 3k degrees of freedom) and whose
solution is not degenerate (distinct ranges, every amplitude above the
component SNR floor, a non-negative discriminant). A degenerate or
inconsistent case falls back to the best lower order and is flagged
low-confidence.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from functools import lru_cache
from itertools import permutations

import numpy as np
from numba import njit
from scipy.stats import chi2

#: Two poles closer than this (rad) are one target (degenerate, notes §2).
MIN_POLE_SEPARATION_RAD = 1e-3


def max_targets(n_frequencies: int) -> int:
    """Most same-speed targets that n equally spaced frequencies determine."""
    return max(1, (2 * n_frequencies) // 3)


@dataclass(frozen=True)
class ToneFit:
    """A k-tone fit per peak: psi (P, k) in [0, 2 pi), amp (P, k) at i = 0."""

    psi: np.ndarray
    amp: np.ndarray
    residual: np.ndarray  # (P,) sum |S - model|^2
    ok: np.ndarray  # (P,) bool: a valid, non-degenerate solution
    clipped: np.ndarray  # (P,) bool: the discriminant was negative and clipped

    @property
    def order(self) -> int:
        return int(self.psi.shape[1])


def vandermonde(psi: np.ndarray, m: int) -> np.ndarray:
    """Z[..., i, k] = exp(-j psi_k i) for i < m."""
    i = np.arange(m)
    return np.exp(-1j * psi[..., None, :] * i[:, None])


def amplitudes_given_poles(s: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares amplitudes (..., k) and residual (...,) for known ranges."""
    lead, m, k = s.shape[:-1], s.shape[-1], psi.shape[-1]
    amp, res = _amplitudes_kernel(
        np.ascontiguousarray(s.reshape(-1, m), dtype=np.complex128),
        np.ascontiguousarray(psi.reshape(-1, k), dtype=np.float64))
    return amp.reshape(*lead, k), res.reshape(lead)


@njit(cache=True)
def _amplitudes_kernel(s: np.ndarray, psi: np.ndarray) -> tuple:
    """Per row: amp = pinv(Z) s with Z[i, k] = exp(-j psi_k i) (``vandermonde``), and
    the residual sum |s - Z amp|^2."""
    n_p, m = s.shape
    k = psi.shape[1]
    amp = np.empty((n_p, k), np.complex128)
    res = np.empty(n_p)
    z = np.empty((m, k), np.complex128)
    for p in range(n_p):
        for i in range(m):
            for q in range(k):
                z[i, q] = cmath.exp(complex(0.0, -psi[p, q] * i))
        zi = np.linalg.pinv(z)
        for q in range(k):
            acc = 0j
            for i in range(m):
                acc += zi[q, i] * s[p, i]
            amp[p, q] = acc
        r = 0.0
        for i in range(m):
            d = s[p, i]
            for q in range(k):
                d -= z[i, q] * amp[p, q]
            r += d.real * d.real + d.imag * d.imag
        res[p] = r
    return amp, res


def fit_single(s: np.ndarray, steps: int = 3) -> ToneFit:
    """One unit-circle tone; ``s`` is (P, m) or (P, snapshots, m) sharing psi."""
    multi = s.ndim == 3
    ss = np.ascontiguousarray(s if multi else s[:, None, :], dtype=np.complex128)
    psi, amp, res = _fit_single_kernel(ss, steps)
    ok = np.ones(psi.size, dtype=bool)
    amp_out = amp if multi else amp[:, 0]
    return ToneFit(psi[:, None], amp_out[..., None], res, ok, np.zeros(psi.size, bool))


@njit(cache=True)
def _fit_single_kernel(ss: np.ndarray, steps: int) -> tuple:
    """(psi (P,), amp (P, snap), residual (P,)) of one unit-circle tone per peak.

    psi starts at the pulse-pair angle arg(sum S_i conj(S_{i+1})) and takes
    ``steps`` Newton steps (clipped to +-0.5 rad) on the periodogram
    sum_snap |sum_i S_i exp(j psi i)|^2 when m > 2; the amplitude is the
    mean of S_i exp(j psi i).
    """
    n_p, n_snap, m = ss.shape
    psi = np.empty(n_p)
    amp = np.empty((n_p, n_snap), np.complex128)
    res = np.empty(n_p)
    two_pi = 2.0 * math.pi
    for p in range(n_p):
        lag = 0j
        for q in range(n_snap):
            for i in range(m - 1):
                lag += ss[p, q, i] * ss[p, q, i + 1].conjugate()
        ps = math.atan2(lag.imag, lag.real) % two_pi
        if m > 2:
            for _ in range(steps):
                d1 = 0.0
                d2 = 0.0
                for q in range(n_snap):
                    y0 = 0j
                    y1 = 0j
                    y2 = 0j
                    for i in range(m):
                        u = ss[p, q, i] * complex(math.cos(ps * i), math.sin(ps * i))
                        y0 += u
                        y1 += u * complex(0.0, i)
                        y2 -= u * (i * i)
                    d1 += 2.0 * (y0.conjugate() * y1).real
                    d2 += 2.0 * (abs(y1) ** 2 + (y0.conjugate() * y2).real)
                step = -d1 / d2 if d2 < 0.0 else 0.0
                ps = (ps + min(max(step, -0.5), 0.5)) % two_pi
        psi[p] = ps
        r = 0.0
        for q in range(n_snap):
            a = 0j
            for i in range(m):
                a += ss[p, q, i] * complex(math.cos(ps * i), math.sin(ps * i))
            a /= m
            amp[p, q] = a
            for i in range(m):
                d = ss[p, q, i] - a * complex(math.cos(ps * i), -math.sin(ps * i))
                r += d.real * d.real + d.imag * d.imag
        res[p] = r
    return psi, amp, res


def fit_pair_closed_form(s: np.ndarray, noise_var: np.ndarray) -> ToneFit:
    """Two same-speed targets from three frequencies (notes §2, atan2 form)."""
    s1, s2, s3 = s[:, 0], s[:, 1], s[:, 2]
    alpha = np.abs(s3) ** 2 - np.abs(s1) ** 2
    d = s1 * np.conj(s2) - s2 * np.conj(s3)
    beta, gamma_ = np.real(d), -np.imag(d)
    rho = np.hypot(beta, gamma_)
    # rho ~ 0 means one target or two at equal range (mod c / 2 df): degenerate.
    scale = np.sqrt(noise_var * (np.abs(s1) ** 2 + np.abs(s2) ** 2 + np.abs(s3) ** 2))
    degenerate = rho <= scale
    ratio = -alpha / (2.0 * np.where(rho > 0, rho, 1.0))
    clipped = np.abs(ratio) > 1.0
    spread = np.arccos(np.clip(ratio, -1.0, 1.0))
    centre = np.arctan2(gamma_, beta)
    # The notes' z = exp(+j psi'); here z = exp(-j psi), so psi = -psi'.
    psi = np.mod(-np.stack([centre + spread, centre - spread], axis=1), 2.0 * np.pi)
    za, zb = np.exp(-1j * psi[:, 0]), np.exp(-1j * psi[:, 1])
    den = zb - za
    safe = np.where(np.abs(den) > 1e-12, den, 1.0)
    a = (s1 * zb - s2) / safe
    b = (s2 - s1 * za) / safe
    amp = np.stack([a, b], axis=1)
    model = amp[:, None, :] * vandermonde(psi, 3)
    res = np.sum(np.abs(s - model.sum(axis=-1)) ** 2, axis=-1)
    ok = ~degenerate & ~clipped & (_min_separation(psi) > MIN_POLE_SEPARATION_RAD)
    ok &= np.all(np.isfinite(amp), axis=1)
    return ToneFit(psi, amp, res, ok, clipped)


def fit_matrix_pencil(s: np.ndarray, k: int) -> ToneFit:
    """k undamped tones by the forward-backward matrix pencil (needs m >= 1.5 k)."""
    n_peaks, m = s.shape
    lo, hi = k, m - (k + 1) // 2
    if hi < lo:
        raise ValueError(f"{k} tones need at least {int(np.ceil(1.5 * k))} frequencies, got {m}")
    pencil = int(np.clip(round(m / 2), lo, hi))
    rows = m - pencil
    back = np.conj(s[:, ::-1])
    idx = np.arange(rows)[:, None] + np.arange(pencil + 1)[None, :]
    hank = np.concatenate([s[:, idx], back[:, idx]], axis=1)  # (P, 2 rows, L+1)
    _, _, vh = np.linalg.svd(hank)
    w = np.swapaxes(vh[:, :k, :], 1, 2)  # (P, L+1, k): spans the columns z^c
    shift = np.linalg.pinv(w[:, :-1, :]) @ w[:, 1:, :]
    poles = np.linalg.eigvals(shift)
    psi = np.mod(-np.angle(poles), 2.0 * np.pi)
    amp, res = amplitudes_given_poles(s, psi)
    ok = np.all(np.isfinite(poles), axis=1) & (_min_separation(psi) > MIN_POLE_SEPARATION_RAD)
    return ToneFit(psi, amp, res, ok, np.zeros(n_peaks, bool))


def fit_order(s: np.ndarray, k: int, noise_var: np.ndarray) -> ToneFit:
    """The k-tone fit: single tone, closed form (m = 3, k = 2) or matrix pencil."""
    if k == 1:
        return fit_single(s)
    if k == 2 and s.shape[-1] == 3:
        return fit_pair_closed_form(s, noise_var)
    return fit_matrix_pencil(s, k)


def residual_dof(m: int, k: int, snapshots: int = 1) -> int:
    """Real degrees of freedom left after a k-tone fit of m values per snapshot."""
    return snapshots * (2 * m - 3 * k)


@dataclass(frozen=True)
class Separation:
    """Chosen model order per peak and its tones (padded to the largest order)."""

    n_targets: np.ndarray  # (P,) int
    psi: np.ndarray  # (P, k_max), NaN where unused
    amp: np.ndarray  # (P, k_max) complex (or (P, snapshots, k_max)), 0 where unused
    low_confidence: np.ndarray  # (P,) bool
    fits: dict  # order -> ToneFit with psi, amp shaped (P, snapshots, k)


def choose_order(
    residuals: dict[int, np.ndarray],
    oks: dict[int, np.ndarray],
    dofs: dict[int, int],
    noise_var: np.ndarray,
    order_pfa: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Smallest order whose residual matches the noise; (order, low_confidence)."""
    n = noise_var.size
    chosen = np.zeros(n, dtype=int)
    for k in sorted(residuals):
        dof = dofs[k]
        stat = 2.0 * residuals[k] / noise_var
        passes = stat <= _chi2_isf(order_pfa, dof) if dof > 0 else np.ones(n, bool)
        take = (chosen == 0) & oks[k] & passes
        chosen[take] = k
    low = chosen == 0
    # Nothing consistent: the highest valid order, flagged.
    for k in sorted(residuals):
        chosen[low & oks[k]] = k
    return chosen, low


def component_ok(amp: np.ndarray, noise_var: np.ndarray, min_snr_db: float) -> np.ndarray:
    """Every tone's power above the component floor (amp (P, k) or (P, snap, k))."""
    power = np.abs(amp) ** 2
    if power.ndim == 3:
        power = power.mean(axis=1)
    return np.all(power / noise_var[:, None] >= 10.0 ** (min_snr_db / 10.0), axis=1)


def separate(
    s: np.ndarray,
    noise_var: np.ndarray,
    k_max: int,
    order_pfa: float,
    min_component_snr_db: float,
) -> Separation:
    """Model order and tones at each peak; ``s`` (P, m) or (P, snapshots, m).

    With snapshots (the dual radar's two antennas) each snapshot is fitted on
    its own, the order is decided on the summed residual, the snapshots' tones
    are matched by range and ``psi`` is their circular mean.
    """
    multi = s.ndim == 3
    ss = s if multi else s[:, None, :]
    n_peaks, n_snap, m = ss.shape
    k_max = min(k_max, max_targets(m))
    flat = ss.reshape(n_peaks * n_snap, m)
    var_flat = np.repeat(noise_var, n_snap)
    fits: dict[int, ToneFit] = {}
    residuals, oks, dofs = {}, {}, {}
    for k in range(1, k_max + 1):
        fit = fit_order(flat, k, var_flat)
        psi = fit.psi.reshape(n_peaks, n_snap, k)
        amp = fit.amp.reshape(n_peaks, n_snap, k)
        res = fit.residual.reshape(n_peaks, n_snap).sum(axis=1)
        ok = fit.ok.reshape(n_peaks, n_snap).all(axis=1)
        if n_snap > 1 and k > 1:
            psi, amp = _match_snapshots(psi, amp)
            ok &= _max_snapshot_spread(psi) < 0.5 * _min_separation(psi[:, 0])
        if k > 1:
            ok &= component_ok(amp, noise_var, min_component_snr_db)
        clipped = fit.clipped.reshape(n_peaks, n_snap).any(axis=1)
        fits[k] = ToneFit(psi, amp, res, ok, clipped)
        residuals[k], oks[k], dofs[k] = res, ok, residual_dof(m, k, n_snap)
    order, low = choose_order(residuals, oks, dofs, noise_var, order_pfa)
    psi_out = np.full((n_peaks, k_max), np.nan)
    amp_out = np.zeros((n_peaks, n_snap, k_max), dtype=complex)
    for k, fit in fits.items():
        sel = order == k
        if not np.any(sel):
            continue
        psi_out[sel, :k] = _circular_mean(fit.psi[sel])
        amp_out[sel, :, :k] = fit.amp[sel]
        low = low | (sel & fit.clipped)
    if not multi:
        amp_out = amp_out[:, 0]
    return Separation(order, psi_out, amp_out, low, fits)


def _min_separation(psi: np.ndarray) -> np.ndarray:
    """Smallest circular distance between the tones of each peak (inf for one tone)."""
    k = psi.shape[-1]
    if k < 2:
        return np.full(psi.shape[:-1], np.inf)
    diff = np.abs(psi[..., :, None] - psi[..., None, :])
    diff = np.minimum(diff, 2.0 * np.pi - diff)
    diff = diff + np.where(np.eye(k, dtype=bool), np.inf, 0.0)
    return diff.min(axis=(-1, -2))


def _circ_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.abs(np.mod(a - b + np.pi, 2.0 * np.pi) - np.pi)
    return d


def _match_snapshots(psi: np.ndarray, amp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reorder the tones of snapshots 1.. to those of snapshot 0 (by range)."""
    n_peaks, n_snap, k = psi.shape
    psi, amp = psi.copy(), amp.copy()
    perms = np.array(list(permutations(range(k))))  # k <= 4 here
    for s in range(1, n_snap):
        cost = np.stack(
            [_circ_dist(psi[:, s, p], psi[:, 0, :]).sum(axis=1) for p in perms], axis=1
        )
        best = perms[np.argmin(cost, axis=1)]  # (P, k)
        psi[:, s] = np.take_along_axis(psi[:, s], best, axis=1)
        amp[:, s] = np.take_along_axis(amp[:, s], best, axis=1)
    return psi, amp


def _max_snapshot_spread(psi: np.ndarray) -> np.ndarray:
    """Largest disagreement in range between matched snapshot tones (rad)."""
    return _circ_dist(psi, psi[:, :1, :]).max(axis=(1, 2))


def _circular_mean(psi: np.ndarray) -> np.ndarray:
    """Mean over the snapshot axis of (P, snap, k) angles, in [0, 2 pi)."""
    return np.mod(np.angle(np.exp(1j * psi).mean(axis=1)), 2.0 * np.pi)


@lru_cache(maxsize=64)
def _chi2_isf(p: float, dof: int) -> float:
    return float(chi2.isf(p, dof))


def tone_crb(psi: np.ndarray, amp: np.ndarray, m: int, noise_var: float) -> np.ndarray:
    """Cramer-Rao bound (std, rad) on each psi_k of one peak's k tones.

    Model S_i = sum_k A_k exp(-j psi_k i) + complex white noise of variance
    ``noise_var`` per value; unknowns (Re A_k, Im A_k, psi_k). For one tone
    this is sqrt(6 / (snr m (m^2 - 1))) with snr = |A|^2 / noise_var, i.e.
    sqrt(var phi_1 + var phi_2) = sqrt(1 / snr) for m = 2.
    """
    psi = np.atleast_1d(np.asarray(psi, float))
    amp = np.atleast_1d(np.asarray(amp, complex))
    i = np.arange(m)
    cols = []
    for p, a in zip(psi, amp, strict=True):
        e = np.exp(-1j * p * i)
        cols += [e, 1j * e, a * (-1j * i) * e]
    d = np.stack(cols, axis=1)
    fisher = 2.0 / noise_var * np.real(np.conj(d).T @ d)
    cov = np.linalg.inv(fisher)
    return np.sqrt(np.diag(cov)[2::3])
