"""Unresolved-scatterer test of a phase-comparison radar: a return's angle spread over cycles.

A two-antenna phase-comparison radar measures one angle per Doppler peak: the
slope of the phase front across its baseline. When one peak holds scatterers
at several angles (two parked cars at +-3 m and the same range, closing at
the same speed, fall in one Doppler bin), that slope is the glint formula of
a multi-point target (Sherman, *Monopulse Principles and Techniques*, on
unresolved targets; Lindsay, IEEE Trans. AES, 1968, on glint): for two
scatterers of powers P_a, P_b at lateral offsets +-d it reads
``d (P_a - P_b) / |a + b|^2``, the power centroid when the two are of equal
strength, and anywhere between and far beyond them as their relative phase
turns. No single cycle tells that centroid from one car at the centre:
two equal scatterers in phase return the same four (antenna, carrier group)
values as one point between them, and the per-cycle checks a single-point
model offers (equal amplitudes at both antennas and both carrier groups,
the monopulse quadrature test) fail on one car as often as on a pair, since
a car's own scatterers decorrelate between antennas 0.3 m apart at 76 GHz.
Their relative phase, though, changes from cycle to cycle (millimetre body
motion is radians of carrier phase), so over cycles the indicated angle of
an unresolved pair keeps being thrown far out, while that of one car stays
on it.

Measured on the dual-antenna radar (radar/dual2f.py defaults, 1.8 m 10 dBsm
stationary cars, approaches at 40-80 km/h from 4 s, 630 cycles per case):
the deviation of a cycle's indicated lateral offset R sin(theta) from the
median of the up to 7 cycles before it is below 0.5 m in 40-46 % of the
cycles of one car (in the lane, 0.6 m aside or parked 3.15 m aside) and
above 3 m in 4-6 %; for two cars parked at +-3.15 or +-3.65 m it is below
0.5 m in 9-14 % and above 3 m in 36-39 %. The pair's glint is concentrated at
the centroid with heavy tails (each fade of their sum throws the angle far
out); one car's is compact.

The test (``AngleSpreadMonitor``) is Wald's sequential probability ratio
test of "one object" against "unresolved scatterers" on those deviations.
Each detection is followed from cycle to cycle by range and range rate (the
nearest within the gates, its range predicted over the cycle interval from
its rate; the range gate widened by three of the detection's range sigmas).
Each new offset, once ``min_history`` offsets precede it, is judged by its
deviation in units of one object's spread: times ``reference_spread_m`` /
sqrt(``reference_spread_m``^2 + 2 noise^2), with noise its lateral sigma from
the SNR-limited angle noise (far away, where that noise dominates, a car's
offsets scatter by it, not by glint). The deviation's bin
(``deviation_edges_m``, ``deviation_llr``: the measured histograms above,
pair over one car: -1.3, -0.85, -0.05, +0.35, +1.3, +2.0 for < 0.5, 0.5-1,
1-1.5, 1.5-2, 2-3, > 3 m) adds its log likelihood ratio to the return's sum,
which starts at ``llr_start`` (a new return is presumed unresolved) and is
held inside [``llr_floor``, ``llr_max``]. The angle is reported while the sum
is at most ``llr_report``; otherwise the azimuth is NaN: the radar states
that it did not resolve the angle, and a tracker updates in range and range
rate only (a range-only track, bounded by the beam; a full track keeps its
lateral estimate). The high cap makes a return once found unresolved need a
long run of compact cycles to be believed again, so a pair whose glint
happens to stay near its centroid for a few cycles does not slip through as
one confident in-lane return; the floor lets one car's occasional glint
outlier withhold only that cycle's angle and the next few. The price: a new
return's angle comes some 7-16 cycles after its first detection (0.35-0.8 s
at 20 Hz), and one car loses its angle in about a fifth of its cycles (its
track keeps its lateral estimate); a car 120-150 m away has its angle in
about half of them.

The monitor keeps state per sensor (batch slot, as the adaptive MFCW radar
does); ``reset`` forgets it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

#: Scales the median absolute deviation to a Gaussian standard deviation.
MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class SpreadSettings:
    """The test's parameters (validated by the radar's config)."""

    window: int
    reference_spread_m: float
    deviation_edges_m: tuple[float, ...]
    deviation_llr: tuple[float, ...]
    llr_start: float
    llr_floor: float
    llr_report: float
    llr_max: float
    min_history: int
    cycle_interval_s: float
    range_gate_m: float
    rate_gate_mps: float
    max_missed_cycles: int


@dataclass
class _SlotHistory:
    """The returns one sensor followed: last range, rate, lateral offsets, latch, misses."""

    range_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rate_mps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lateral_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))
    llr: np.ndarray = field(default_factory=lambda: np.zeros(0))
    missed: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


@njit(cache=True)
def _median(values: np.ndarray) -> float:
    """Median of the finite entries of ``values`` (NaN when none)."""
    finite = values[np.isfinite(values)]
    return np.median(finite) if finite.size else math.nan


@njit(cache=True)
def _associate(prev_r: np.ndarray, prev_v: np.ndarray, r: np.ndarray, v: np.ndarray,
               gate_r: np.ndarray, gate_v: float) -> np.ndarray:
    """For each new return, the index of the followed one it continues (-1: new).

    Greedy on the normalised distance |dr| / gate_r + |dv| / gate_v (smallest
    first, ties to the lower index), one to one, both inside their gates
    (``gate_r`` per new return).
    """
    n, h = r.size, prev_r.size
    match = np.full(n, -1, np.int64)
    cost = np.full((n, h), np.inf)
    for j in range(n):
        for k in range(h):
            dr = abs(r[j] - prev_r[k])
            dv = abs(v[j] - prev_v[k])
            if dr <= gate_r[j] and dv <= gate_v:
                cost[j, k] = dr / gate_r[j] + dv / gate_v
    for _ in range(min(n, h)):
        best, bj, bk = np.inf, -1, -1
        for j in range(n):
            for k in range(h):
                if cost[j, k] < best:
                    best, bj, bk = cost[j, k], j, k
        if bj < 0:
            break
        match[bj] = bk
        cost[bj, :] = np.inf
        cost[:, bk] = np.inf
    return match


@njit(cache=True)
def _cycle(prev_r, prev_v, prev_lat, prev_llr, prev_missed, r, v, az, noise, gate_r, ref_m,
           edges, llrs,
           llr_start, llr_floor, llr_report, llr_max, min_history, interval, gate_v, max_missed):
    """One cycle of one slot: (resolved, spread, and the slot's new history arrays).

    Association (range predicted over ``interval`` per cycle since last seen),
    each new lateral offset's deviation from the median of those before it
    (scaled by ref / sqrt(ref^2 + 2 noise^2), ``noise`` its lateral noise sigma),
    its bin's log likelihood ratio added to the return's sum (held in
    [llr_floor, llr_max]); resolved while the sum is at most ``llr_report``.
    The spread is the MAD-based sigma of the window (NaN below two offsets).
    """
    n, w = r.size, prev_lat.shape[1]
    ahead = prev_r + prev_v * interval * (1.0 + prev_missed)
    match = _associate(ahead, prev_v, r, v, gate_r, gate_v)
    lat = np.full((n, w), np.nan)
    llr = np.full(n, llr_start)
    resolved = np.zeros(n, np.bool_)
    spread = np.full(n, np.nan)
    taken = np.zeros(prev_r.size, np.bool_)
    for j in range(n):
        m = match[j]
        if m >= 0:
            taken[m] = True
            lat[j, :-1] = prev_lat[m, 1:]
            llr[j] = prev_llr[m]
        y = r[j] * math.sin(az[j])
        lat[j, -1] = y
        before = 0
        for k in range(w - 1):
            before += np.isfinite(lat[j, k])
        if before >= min_history and math.isfinite(y):
            # In units of one object's spread: the angle noise widens it at low SNR.
            sn = noise[j] if math.isfinite(noise[j]) else 0.0
            dev = abs(y - _median(lat[j, :-1])) * ref_m / math.sqrt(ref_m * ref_m
                                                                    + 2.0 * sn * sn)
            b = 0
            while b < edges.size and edges[b] < dev:
                b += 1
            llr[j] = min(max(llr[j] + llrs[b], llr_floor), llr_max)
            resolved[j] = llr[j] <= llr_report
        if before + math.isfinite(y) >= 2:
            med = _median(lat[j])
            spread[j] = MAD_TO_SIGMA * _median(np.abs(lat[j] - med))
    keep = np.zeros(prev_r.size, np.bool_)
    for k in range(prev_r.size):
        keep[k] = not taken[k] and prev_missed[k] < max_missed
    n_new = n + np.count_nonzero(keep)
    new_r, new_v = np.empty(n_new), np.empty(n_new)
    new_lat, new_llr = np.empty((n_new, w)), np.empty(n_new)
    new_missed = np.zeros(n_new, np.int64)
    new_r[:n], new_v[:n], new_lat[:n], new_llr[:n] = r, v, lat, llr
    i = n
    for k in range(prev_r.size):
        if keep[k]:
            new_r[i], new_v[i], new_lat[i], new_llr[i] = prev_r[k], prev_v[k], prev_lat[k], \
                prev_llr[k]
            new_missed[i] = prev_missed[k] + 1
            i += 1
    return resolved, spread, new_r, new_v, new_lat, new_llr, new_missed


class AngleSpreadMonitor:
    """Per sensor slot, which returns have an angle resolved enough to report."""

    def __init__(self, settings: SpreadSettings) -> None:
        self.settings = settings
        self._edges = np.asarray(settings.deviation_edges_m, np.float64)
        self._llrs = np.asarray(settings.deviation_llr, np.float64)
        self._slots: list[_SlotHistory] = []

    def reset(self) -> None:
        self._slots = []

    def update(self, slot: int, range_m: np.ndarray, rate_mps: np.ndarray,
               azimuth_rad: np.ndarray, lateral_noise_m: np.ndarray, range_noise_m: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """One cycle of slot ``slot``: (resolved flags, lateral spread in m) per detection.

        ``lateral_noise_m`` is each detection's lateral noise sigma (R times its
        azimuth's, from its SNR): a deviation is judged in units of
        sqrt(reference_spread_m^2 + 2 noise^2), one object's spread.
        ``range_noise_m`` widens the range gate: range_gate_m + 3 sigma.

        The detections' lateral offsets join the histories they continue;
        returns not seen this cycle are kept for ``max_missed_cycles`` cycles.
        """
        cfg = self.settings
        while len(self._slots) <= slot:
            self._slots.append(_SlotHistory(lateral_m=np.zeros((0, cfg.window))))
        h = self._slots[slot]
        f64 = np.float64
        resolved, spread, h.range_m, h.rate_mps, h.lateral_m, h.llr, h.missed = _cycle(
            h.range_m, h.rate_mps, h.lateral_m, h.llr, h.missed,
            np.ascontiguousarray(range_m, f64), np.ascontiguousarray(rate_mps, f64),
            np.ascontiguousarray(azimuth_rad, f64), np.ascontiguousarray(lateral_noise_m, f64),
            cfg.range_gate_m + 3.0 * np.asarray(range_noise_m, f64), cfg.reference_spread_m,
            self._edges, self._llrs, cfg.llr_start, cfg.llr_floor, cfg.llr_report, cfg.llr_max,
            cfg.min_history, cfg.cycle_interval_s, cfg.rate_gate_mps, cfg.max_missed_cycles)
        return resolved, spread
