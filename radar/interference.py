"""Mutual FMCW interference at signal level, and its mitigation in the receiver.

The model follows Brooker, "Mutual interference of millimeter-wave radar
systems", IEEE Trans. EMC 49(1), 2007, and Goppelt, Bloecher and Menzel,
"Automotive radar - investigation of mutual interference mechanisms", Adv.
Radio Sci. 8, 2010. Another radar's transmit chirp reaches the victim's
receiver one way (Friis), so it is far stronger than any echo. After the
victim's mixer the interferer is a chirp in the IF band, its instantaneous
frequency the difference ``f_i(t) - f_v(t)`` of the two transmit frequencies,
which sweeps at the slope difference ``alpha = S_i - S_v``. The anti-alias
filter passes it only while ``|f_i - f_v| < B`` (B the filter's cut-off), so a
crossing leaves a short broadband burst in the samples: the noise floor rises
over the whole range spectrum. Only nearly equal slopes give a long, tone-like
burst, i.e. a ghost target.

One crossing at ``t_c``, with ``tau = t - t_c``, through an ideal low-pass of
cut-off B, is exactly (completing the square in the chirp's spectrum)

    y(tau) = A / sqrt(2) exp(j pi alpha tau^2)
             [ (C(u2) - C(u1)) - j sgn(alpha) (S(u2) - S(u1)) ],
    u1,2 = (-+B - alpha tau) sqrt(2 / |alpha|),

with C, S the Fresnel integrals. A slow crossing (``B^2 >> |alpha|``) passes
unchanged with amplitude A while it is in band; a fast one is a sinc pulse
of width about 1 / (2 B) and energy A^2 2 B / |alpha|.

Mitigation (``mitigate``) is the usual receiver step: flag samples whose
magnitude stands far above a robust (median) level of their row, on any
channel, widen the flags by a guard, then zero the flagged samples on every
channel (or taper into them with a short raised-cosine), which trades a little
SNR for a clean noise floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import fresnel

from radar.validation import require_choice, require_int, require_range


@dataclass(frozen=True)
class VictimRamp:
    """The victim's transmit frequency over one row of samples: ``f_start + slope (t - t_start)``.

    ``t_start`` is the row's first sample time (s, on the frame's clock);
    ``conjugated`` says that the receiver conjugates this row (as the FMCW radar
    does with its down interval).
    """

    f_start_hz: float
    slope_hz_per_s: float
    t_start_s: float
    conjugated: bool = False


def chirp_crossings(
    ramp: VictimRamp,
    duration_s: float,
    f_start_hz: float,
    slope_hz_per_s: float,
    chirp_s: float,
    period_s: float,
    t0_s: float,
) -> np.ndarray:
    """Times (s) at which an interferer's chirp train crosses the victim's frequency.

    The interferer sweeps ``f_start + slope (t - t0 - k period)`` during
    ``[t0 + k period, t0 + k period + chirp_s)`` for every integer k and is
    silent in between. Only crossings inside the victim row
    ``[t_start, t_start + duration)`` are returned, padded by the filter's
    ring-down being the caller's concern.
    """
    alpha = slope_hz_per_s - ramp.slope_hz_per_s
    if alpha == 0.0:
        return np.empty(0)
    t_lo, t_hi = ramp.t_start_s, ramp.t_start_s + duration_s
    k_lo = math.floor((t_lo - t0_s - chirp_s) / period_s)
    k_hi = math.ceil((t_hi - t0_s) / period_s)
    k = np.arange(k_lo, k_hi + 1, dtype=float)
    ramp_start = t0_s + k * period_s
    # f_start + S_i (t - ramp_start) = f_v0 + S_v (t - t_start)
    tc = (ramp.f_start_hz - ramp.slope_hz_per_s * ramp.t_start_s - f_start_hz
          + slope_hz_per_s * ramp_start) / alpha
    ok = (tc >= ramp_start) & (tc < ramp_start + chirp_s) & (tc >= t_lo) & (tc < t_hi)
    return tc[ok]


def crossing_burst(
    tau_s: np.ndarray, alpha_hz_per_s: float, cutoff_hz: float, amplitude: float
) -> np.ndarray:
    """Low-passed IF signal of one crossing at offsets ``tau_s`` from it (complex128)."""
    a = abs(alpha_hz_per_s)
    if a == 0.0:
        raise ValueError("crossing_burst needs a non-zero slope difference")
    scale = math.sqrt(2.0 / a)
    u1 = (-cutoff_hz - alpha_hz_per_s * tau_s) * scale
    u2 = (cutoff_hz - alpha_hz_per_s * tau_s) * scale
    s1, c1 = fresnel(u1)
    s2, c2 = fresnel(u2)
    sgn = 1.0 if alpha_hz_per_s > 0 else -1.0
    bracket = (c2 - c1) - 1j * sgn * (s2 - s1)
    return amplitude / math.sqrt(2.0) * np.exp(1j * math.pi * alpha_hz_per_s * tau_s**2) * bracket


def interference_row(
    ramp: VictimRamp,
    sample_rate_hz: float,
    n_samples: int,
    cutoff_hz: float,
    amplitude: float,
    f_start_hz: float,
    slope_hz_per_s: float,
    chirp_s: float,
    period_s: float,
    t0_s: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """One row of victim samples' interference from one interferer (complex128, ``n_samples``).

    Each crossing gets an independent uniform phase (the two oscillators are not
    locked). Crossings up to a few filter ring-down times before or after the
    row still leak into it and are included. The random draws are one per
    crossing, so the Generator's use depends only on the geometry.
    """
    t = ramp.t_start_s + np.arange(n_samples) / sample_rate_hz
    guard = 8.0 / cutoff_hz
    early = VictimRamp(ramp.f_start_hz - ramp.slope_hz_per_s * guard, ramp.slope_hz_per_s,
                       ramp.t_start_s - guard, ramp.conjugated)
    tc = chirp_crossings(early, n_samples / sample_rate_hz + 2.0 * guard, f_start_hz,
                         slope_hz_per_s, chirp_s, period_s, t0_s)
    if tc.size == 0:
        return np.zeros(n_samples, np.complex128)
    alpha = slope_hz_per_s - ramp.slope_hz_per_s
    phases = np.exp(2j * np.pi * rng.random(tc.size))
    bursts = crossing_burst(t[None, :] - tc[:, None], alpha, cutoff_hz, amplitude)
    out = phases @ bursts
    return np.conj(out) if ramp.conjugated else out


# ------------------------------------------------------------------ mitigation

MITIGATIONS = ("off", "zero", "taper")


@dataclass(frozen=True)
class MitigationConfig:
    """Receiver-side interference suppression before the range FFT.

    ``threshold`` is on |x|^2 over the row's median |x|^2 (for complex white
    noise alone a sample exceeds it with probability 2^-threshold, 1e-6 at 20);
    ``guard_samples`` widens each flagged run on both sides, since the filter's
    ring-down spreads a burst; ``taper_samples`` is the raised-cosine ramp into
    and out of a zeroed run (``method="taper"``).
    """

    method: str = "off"
    threshold: float = 20.0
    guard_samples: int = 1
    taper_samples: int = 3

    def __post_init__(self) -> None:
        o = "MitigationConfig"
        require_choice(o, "method", self.method, MITIGATIONS)
        require_range(o, "threshold", self.threshold, 2.0, 1e4)
        require_int(o, "guard_samples", self.guard_samples, 0, 32)
        require_int(o, "taper_samples", self.taper_samples, 1, 32)


def corrupted_samples(signal: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """Flags (..., N) of samples hit on any channel: ``signal`` is (..., channels, N)."""
    power = signal.real**2 + signal.imag**2
    level = np.median(power, axis=-1, keepdims=True)
    hit = np.any(power > config.threshold * np.maximum(level, np.finfo(np.float32).tiny), axis=-2)
    g = config.guard_samples
    if g:
        padded = np.pad(hit, [(0, 0)] * (hit.ndim - 1) + [(g, g)])
        n = hit.shape[-1]
        hit = np.logical_or.reduce([padded[..., i:i + n] for i in range(2 * g + 1)])
    return hit


def mitigate(signal: np.ndarray, config: MitigationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Suppress interference bursts in ``signal`` (..., channels, N), in its own dtype.

    Returns the cleaned signal (a new array; the input is untouched) and the
    fraction of samples suppressed per row (...,), which a caller may use to
    correct its noise floor.
    """
    if config.method == "off":
        return signal, np.zeros(signal.shape[:-2])
    hit = corrupted_samples(signal, config)
    keep = (~hit).astype(np.float32)
    if config.method == "taper":
        # Raised-cosine ramps: the weight is the minimum over a window of the
        # distance (in samples) to the nearest flagged sample.
        m = config.taper_samples
        ramp = (0.5 - 0.5 * np.cos(np.pi * np.arange(1, m + 1) / (m + 1))).astype(np.float32)
        n = keep.shape[-1]
        weight = keep.copy()
        for d in range(1, m + 1):
            near = np.zeros_like(hit)
            near[..., d:] |= hit[..., :-d]
            near[..., :n - d] |= hit[..., d:]
            weight = np.where(near & (weight > ramp[d - 1]), ramp[d - 1], weight)
        keep = weight
    cleaned = signal * keep[..., None, :].astype(signal.real.dtype)
    return cleaned, hit.mean(axis=-1)
