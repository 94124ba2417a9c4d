"""FMCW-DBF raw-signal synthesis: receiver noise plus every scatterer's echo, compiled.

``synthesize_frames(radar, scenes, rng)`` is ``FmcwDbfRadar._synthesize_batch``:
the scenes' scatterers (``radar.scene.batch_scatterers``: extended cars with
depth, occlusion, heights), the ones inside the field of view and the maximum
range, then per frame the complex white receiver noise (``radar.noise``) and
the echoes summed over scatterers in one nopython loop, complex64 throughout
(the noise of a batch with one generator per scene is one compiled call too,
``radar.noise.fill_frames``).

Echo model (unchanged from the matrix form it replaces): a scatterer at slant
range R closing at -dR/dt gives, in the up and the down interval, a tone of
beat fr -+ fd (``FmcwDbfConfig.range_to_beat_hz``, ``speed_to_doppler_hz``),
amplitude sqrt(budget sigma) / R^2 times the one-way elevation power gain (the
two-way amplitude pattern) and zero beyond the anti-alias cut, start phase
2 f_start R(t_iv) / c cycles (plus a random phase per cycle for an extended
target's fluctuating scatterers) and channel phase sin(az) x_k. The tone is
the product of a coarse factor (every 16th sample, carrying amplitude and start
phase) and a fine one (the first 16 samples), which takes 24 rather than 128
complex exponentials per interval.

Randomness: ``rng`` is one Generator for the whole batch (one noise draw for
the batch, then the phases), or a sequence of Generators, one per scene, each
drawing its own frame's noise and phases; the latter makes a frame depend on
its own generator only, so a batch of environments gives each exactly what it
would get alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from radar.constants import C_MPS
from radar.noise import draw_seed, fill_frames, noise_unchecked
from radar.scene import Scene, batch_scatterers

if TYPE_CHECKING:
    from radar.fmcw import FmcwDbfRadar

#: Samples in the fine factor of a tone (all samples are coarse if N is no multiple).
FINE_SAMPLES = 16


def synthesize_frames(radar: FmcwDbfRadar, scenes: Sequence[Scene],
                      rng: np.random.Generator | Sequence[np.random.Generator]) -> np.ndarray:
    """Raw complex64 signals (batch, 2 intervals, channels, samples) of ``scenes``."""
    cfg = radar.config
    b, k, n = len(scenes), cfg.n_channels, cfg.n_samples
    sc = batch_scatterers(scenes, cfg.mount_height_m)
    frame, rng_m, rate, az, rcs, elev, fluct, n_fluct = _visible(
        *sc, *radar._visible_limits, b)
    phase = np.zeros(frame.size)
    if isinstance(rng, np.random.Generator):
        signal = noise_unchecked(rng, (b, 2, k, n), radar.noise_power)
        phase[fluct] = rng.random(int(np.count_nonzero(fluct)))
    else:
        if len(rng) != b:
            raise ValueError(f"synthesize_frames needs one generator per scene ({b}), "
                             f"got {len(rng)}")
        # Per frame, its generator draws the noise seed, then its scatterers' phases.
        seeds = np.empty(b, np.uint64)
        draws = []
        for f, g in enumerate(rng):
            seeds[f] = draw_seed(g)
            if n_fluct[f]:
                draws.append(g.random(int(n_fluct[f])))
        signal = np.empty((b, 2, k, n), np.complex64)
        fill_frames(seeds, signal, radar.noise_power)
        if draws:
            phase[fluct] = np.concatenate(draws)
    if frame.size == 0:
        return signal
    _add_echoes(signal, frame, rng_m, rate, az, rcs, elev, phase, radar._elem,
                *radar._echo_constants)
    return signal


def visible_limits(radar: FmcwDbfRadar) -> tuple[float, float]:
    """``_visible``'s field-of-view half angle (rad) and maximum range (m) of ``radar``."""
    cfg = radar.config
    return math.radians(cfg.fov_half_angle_deg), float(cfg.max_range_m)


def echo_constants(radar: FmcwDbfRadar) -> tuple:
    """The scalar arguments of ``_add_echoes`` after the element positions (budget ..
    fine), computed once per radar (``FmcwDbfRadar.__init__``)."""
    cfg = radar.config
    return (float(radar._budget), math.radians(cfg.elevation_beamwidth_deg) / 2.0,
            10.0 ** (-cfg.elevation_sidelobe_db / 10.0), float(cfg.range_to_beat_hz(1.0)),
            float(cfg.speed_to_doppler_hz(1.0)), float(cfg.anti_alias_cutoff_hz),
            float(cfg.sample_rate_hz), float(cfg.interval_s), float(cfg.f0_hz),
            float(cfg.sweep_width_hz),
            FINE_SAMPLES if cfg.n_samples % FINE_SAMPLES == 0 else 1)


@njit(cache=True)
def _visible(frame, rng_m, rate, az, rcs, elev, fluct, max_az_rad, max_range_m, n_frames):
    """The scatterers inside the field of view and the maximum range with some RCS (in
    frame order), and each frame's count of fluctuating ones (its phase draws)."""
    keep = np.flatnonzero((np.abs(az) <= max_az_rad) & (rng_m <= max_range_m) & (rcs > 0.0))
    n_fluct = np.zeros(n_frames, np.int64)
    for j in keep:
        if fluct[j]:
            n_fluct[frame[j]] += 1
    return (frame[keep], rng_m[keep], rate[keep], az[keep], rcs[keep], elev[keep],
            fluct[keep], n_fluct)


def elevation_gain(elevation_rad: np.ndarray, beamwidth_deg: float,
                   sidelobe_db: float) -> np.ndarray:
    """One-way power gain of the elevation beam: Gaussian (-3 dB at half the beamwidth)
    down to a sidelobe floor ``sidelobe_db`` below the peak (``elevation_power_gain``,
    elementwise)."""
    el = np.asarray(elevation_rad, dtype=float)
    out = _gains(el.reshape(-1), math.radians(beamwidth_deg) / 2.0, 10.0 ** (-sidelobe_db / 10.0))
    return out.reshape(el.shape)


@njit(cache=True)
def _gains(elevation_rad: np.ndarray, half_rad: float, floor: float) -> np.ndarray:
    out = np.empty(elevation_rad.size)
    for i in range(elevation_rad.size):
        out[i] = elevation_power_gain(elevation_rad[i], half_rad, floor)
    return out


@njit(cache=True)
def elevation_power_gain(elevation_rad: float, half_rad: float, floor: float) -> float:
    """``elevation_gain`` of one angle (compiled): the one-way power gain of the Gaussian
    beam of half-width ``half_rad`` (-3 dB there), not below the linear ``floor``. The one
    home of the elevation pattern: the synthesis weighs returns with it, and the
    tracker's height evidence (``radar.elevation_evidence``) fits levels against it."""
    return max(math.exp(-math.log(2.0) * (elevation_rad / half_rad) ** 2), floor)


@njit(cache=True)
def _cis(cycles: float) -> complex:
    """exp(j 2 pi cycles) in complex64, the phase reduced to one cycle first."""
    ph = np.float32((cycles - np.rint(cycles)) * 2.0 * math.pi)
    return np.complex64(complex(math.cos(ph), math.sin(ph)))


@njit(cache=True)
def _add_echoes(signal, frame, rng_m, rate, az, rcs, elev, phase, elem, budget, half_elev,
                elev_floor, beat_per_m, doppler_per_mps, cutoff_hz, fs, interval_s, f0, sweep,
                fine):
    """Add every scatterer's echo to its frame of ``signal`` (B, 2, K, N) in place.

    Per frame and interval the echoes sum as one product, channel phasors (K, S)
    times tones (S, N), frames being contiguous runs of ``frame``.
    """
    k_ch, n = signal.shape[2], signal.shape[3]
    n_coarse = n // fine
    coarse = np.empty(n_coarse, np.complex64)
    fine_f = np.empty(fine, np.complex64)
    lo = 0
    while lo < frame.size:
        f = frame[lo]
        hi = lo
        while hi < frame.size and frame[hi] == f:
            hi += 1
        m_s = hi - lo
        steer = np.empty((k_ch, m_s), np.complex64)
        tones = np.zeros((2, m_s, n), np.complex64)  # an echo beyond the cut stays zero
        for j in range(m_s):
            s = lo + j
            r = rng_m[s]
            # Two-way elevation pattern (amplitude = one-way power gain), then the radar equation.
            gain = elevation_power_gain(elev[s], half_elev, elev_floor)
            amp = math.sqrt(budget * rcs[s]) / (r * r) * gain
            fr = beat_per_m * r
            fd = doppler_per_mps * (-rate[s])
            u = math.sin(az[s])
            for kk in range(k_ch):
                steer[kk, j] = _cis(u * elem[kk])
            for iv in range(2):
                beat = fr - fd if iv == 0 else fr + fd
                if abs(beat) > cutoff_hz:  # the anti-alias filter
                    continue
                # Start phase 2 f_start R / c at the interval's start (start frequencies
                # f0 -+ df/2; the frame instant is the junction of the intervals), in cycles.
                t_iv = -interval_s if iv == 0 else 0.0
                f_start = f0 - 0.5 * sweep if iv == 0 else f0 + 0.5 * sweep
                c0 = 2.0 * f_start * (r + rate[s] * t_iv) / C_MPS + phase[s]
                c0 = c0 - math.floor(c0)
                nu = beat / fs
                a32 = np.float32(amp)
                for q in range(n_coarse):
                    coarse[q] = _cis(nu * (q * fine) + c0) * a32
                for q in range(fine):
                    fine_f[q] = _cis(nu * q)
                for q in range(n_coarse):
                    cq = coarse[q]
                    for m in range(fine):
                        tones[iv, j, q * fine + m] = cq * fine_f[m]
        for iv in range(2):
            prod = np.dot(steer, tones[iv])
            for kk in range(k_ch):  # a loop: an array expression here compiles 4 s longer
                for m in range(n):
                    signal[f, iv, kk, m] += prod[kk, m]
        lo = hi
