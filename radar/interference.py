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

Mitigation (``mitigate``) is the usual receiver step: flag the corrupted
samples, on any channel, widen the flags by a guard, then repair them on every
channel. Three repairs:

- ``"zero"`` (or ``"taper"``, a short raised-cosine into each gap): the flagged
  samples are set to 0 (Fischer et al. 2015). Cheap, and the floor comes back,
  but a zeroed gap is a multiplicative window: an interferer with a 50 us
  period leaves a gap every 10 samples, and every strong echo is spread into
  replicas 1/10 of the band away (ghosts at +-33 m on the default radar) and
  sidelobes.
- ``"interpolate"``: the flagged samples are filled from their clean
  neighbours by least-squares autoregressive (AR) interpolation (Janssen,
  Veldhuis and Vries, "Adaptive interpolation of discrete-time signals that
  can be modeled as autoregressive processes", IEEE Trans. ASSP 34(2), 1986):
  an AR model of order p is fitted to the clean stretches of the row, all
  channels pooled (they hold the same beat frequencies) and forward and
  backward predictions both used (the modified covariance method); the
  missing samples are then the ones that minimise the model's prediction
  error over the whole row, a linear least-squares problem per row, which
  predicts each gap from both sides. This is the signal reconstruction that
  automotive studies rank above zeroing (Bechter, Rameez and Waldschmidt,
  "Analytical and experimental investigations on mitigation of interference in
  a DBF MIMO radar", IEEE Trans. MTT 65(5), 2017; Toth et al., "Performance
  comparison of mutual automotive radar interference mitigation algorithms",
  IEEE RadarConf 2019, who use Burg's AR estimate; the covariance estimate
  here needs no contiguous stretch longer than p + 1). Echoes are sums of a
  few tones, which an AR model predicts well, so a strong echo passes through
  a gap without replicas; receiver noise is not predictable, and a gap of
  noise alone is filled with about 0, as zeroing would. When the clean
  stretches are too short for a model, the row falls back to zeroing.
  With ``max_tones`` > 0 (the FMCW radar) the strong echoes are modelled
  first: up to that many tones, each a beat frequency common to the channels
  with its own complex amplitude per channel, are fitted to the clean samples
  only (a greedy nonlinear least-squares fit in the manner of RELAX, Li and
  Stoica, "Efficient mixed-spectrum estimation with applications to target
  feature extraction", IEEE Trans. SP 44(2), 1996: the frequency at the peak
  of the clean samples' periodogram summed over the channels, refined by
  Newton steps, then all the row's amplitudes jointly), each kept only while
  it stands above the residual's noise at ``TONE_PFA``; the gaps get the
  tones' values, plus the AR fill of the residual. Why: an AR model fitted to
  noisy samples is damped (noise pulls its poles inside the unit circle),
  so where an echo's per-sample SNR is near 0 dB (a 10 dBsm car at 50-80 m,
  or a nearer one that fluctuates low) it fills each gap with a fraction of
  the echo, and a gap every 10 samples then leaves the zeroing's replicas
  (+-fs / 10) at a lower level and costs the echo 2-4 dB of its peak; the
  least-squares tone is unbiased at any SNR once its frequency is right.
  With some 60 % of a row gapped in a regular pattern, a tone's replica at
  +-fs / 10 is nearly as consistent with the clean samples as the tone (2.3 dB
  below it for a single ideal tone, 6 of every 10 samples gapped), and where a
  weaker echo's replica falls on a stronger echo's bin the greedy fit took the
  other replica (a ghost 16.7 m nearer in the FMVSS 127 abreast scene); each
  tone is therefore chosen between the periodogram's peak and the frequencies
  it may be a replica of by how well each predicts clean samples held out of
  the fit (``tone_model``).

Detection: the amplitude test (``|x|^2`` above ``threshold`` times the row's
median ``|x|^2`` on a channel) is blind under a strong echo, whose power sets
the median; ``"interpolate"`` adds the same test on the third difference of
the samples, which suppresses the strongest echoes, the near ones (low beat
frequencies), and not the bursts, which are broadband, per channel and summed
over the channels (``_differences_hit``). A row with nothing
flagged is returned unchanged, bit for bit, so a receiver without
interference pays for the test only.

Detection, cancellation and fill are iterated (``detection_passes``), in the
manner of Hogbom's CLEAN ("Aperture synthesis with a non-regular distribution
of interferometer baselines", Astron. Astrophys. Suppl. 15, 1974): find what
stands out, remove its model, and search the residual again. The medians the
tests compare against are robust only while bursts cover under half a row,
and an interferer chirping every 50 us crosses the victim every 10 samples,
its pulses' tails (-19 dB three samples out) over the whole row: the medians
then sit on the tails, the weaker bursts pass unflagged, and the AR model is
fitted to samples still holding them (12 dB above the noise). A biased model
fills each gap with a damped echo, i.e. a periodic multiplicative error on
every strong echo, whose spectrum is the echo's replicas at +-fs / 10 (+-12.8
beat bins, +-20 kHz): in the up interval at fb - 20 kHz and in the down one at
fb + 20 kHz, they pair at the echo's range and angle with range rates +-39 m/s
off the real one (ghost pairs at 15-22 dB SNR beside a 10 dBsm car at 20 m).
Once the found bursts and their tails are cancelled the medians fall to the
noise and echoes, the missed bursts stand out, and their rows are repaired
again, until no new sample is flagged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numba import njit
from scipy.special import fresnel, gammainccinv
from scipy.stats import chi2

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

MITIGATIONS = ("off", "zero", "taper", "interpolate")


@dataclass(frozen=True)
class MitigationConfig:
    """Receiver-side interference suppression before the range FFT.

    ``threshold`` is on |x|^2 over the row's median |x|^2 (for complex white
    noise alone a sample exceeds it with probability 2^-threshold, 1e-6 at 20);
    ``guard_samples`` widens each flagged run on both sides, since the filter's
    ring-down spreads a burst; ``taper_samples`` is the raised-cosine ramp into
    and out of a zeroed run (``method="taper"``); ``ar_order`` is the largest
    AR model order of ``method="interpolate"`` (a row's order is lowered until
    its clean stretches give at least ``ar_order`` clean windows of
    ``ar_order + 1`` samples); ``pulse_bandwidth`` is the receiver's anti-alias
    cut-off over half the sample rate (2 B / fs; None: no burst cancellation),
    which sets the shape of a fast crossing's burst, ``sinc(2 B t)``;
    ``detection_passes`` is the most detect-cancel-fill passes a row gets with
    burst cancellation (each pass searches the previous pass's cancelled
    residual for bursts the raised medians hid; a row stops once a pass
    flags nothing new; 1: a single detection); ``max_tones`` is the most
    strong echoes (tones) ``"interpolate"`` models on a row's clean samples
    before the AR fill of the rest (0: AR fill only).
    """

    method: str = "off"
    threshold: float = 20.0
    guard_samples: int = 1
    taper_samples: int = 3
    ar_order: int = 2
    pulse_bandwidth: float | None = None
    detection_passes: int = 4
    max_tones: int = 0

    def __post_init__(self) -> None:
        o = "MitigationConfig"
        require_choice(o, "method", self.method, MITIGATIONS)
        require_range(o, "threshold", self.threshold, 2.0, 1e4)
        require_int(o, "guard_samples", self.guard_samples, 0, 32)
        require_int(o, "taper_samples", self.taper_samples, 1, 32)
        require_int(o, "ar_order", self.ar_order, 1, 32)
        require_int(o, "detection_passes", self.detection_passes, 1, 16)
        require_int(o, "max_tones", self.max_tones, 0, 16)
        if self.pulse_bandwidth is not None:
            require_range(o, "pulse_bandwidth", self.pulse_bandwidth, 0.0, 1.0, lo_open=True)


def _above_median(power: np.ndarray, threshold: float) -> np.ndarray:
    """(..., channels, M) power -> flags where it exceeds ``threshold`` x its row's median."""
    level = np.median(power, axis=-1, keepdims=True)
    return power > threshold * np.maximum(level, np.finfo(np.float32).tiny)


#: False-alarm probability per sample of the detector's channel-summed test.
SUMMED_PFA = 1e-6
#: Order of the difference in the burst detector.
DETECTOR_DIFFERENCE_ORDER = 3


@lru_cache(maxsize=64)
def summed_threshold(n_channels: int) -> float:
    """The channel-summed test's threshold over its median: chi-square with 2 K degrees
    of freedom at ``SUMMED_PFA`` over its median (3.8 for 8 channels, 20 for one)."""
    return float(chi2.isf(SUMMED_PFA, 2 * n_channels) / chi2.median(2 * n_channels))


def _differences_hit(signal: np.ndarray, threshold: float, order: int) -> np.ndarray:
    """Flags (..., N): where the row's ``order``-th difference stands above its median.

    A k-th difference passes a tone of normalised frequency nu with the power gain
    (2 sin(pi nu))^(2 k): a near echo, the strongest (at 12 m its beat is 7 kHz,
    nu = 0.035), is suppressed by 39 dB at k = 3, while a burst, spread over the
    whole band up to the cut-off, is not. Besides the per-channel test, the power
    summed over the channels is tested against its own median at the threshold
    that gives ``SUMMED_PFA`` for noise (chi-square with 2 K degrees of freedom:
    3.8 x the median for 8 channels, against 20 x for one): a burst reaches every
    channel, so this finds the bursts under a strong near echo whose tails set
    the per-channel median (a 15 dBsm car at 8-20 m with an interferer 30 m
    ahead: found in 77 % of cycles, 13 % without it). A flagged difference flags
    the two middle samples of its stencil.

    This is the reference form of the test (any order); ``corrupted_samples``
    runs the same test compiled (``_burst_flags``) for the order it uses.
    """
    d = np.diff(signal, n=order, axis=-1)
    power = d.real**2 + d.imag**2
    dhit = np.any(_above_median(power, threshold), axis=-2)
    if signal.shape[-2] > 1:
        summed = np.sum(power, axis=-2, keepdims=True)
        dhit |= _above_median(summed, summed_threshold(signal.shape[-2]))[..., 0, :]
    hit = np.zeros(signal.shape[:-2] + signal.shape[-1:], bool)
    lo = (order - 1) // 2
    m = dhit.shape[-1]
    hit[..., lo:lo + m] |= dhit
    hit[..., lo + 1:lo + 1 + m] |= dhit
    return hit


@njit(cache=True)
def _row_above_median(power: np.ndarray, threshold, tiny, half, out: np.ndarray) -> None:
    """``out[i] |= power[i] > threshold * max(median(power), tiny)`` (``_above_median`` of
    one row, the same arithmetic; ``half`` is 0.5 in the power's precision), the
    median taken only when it can matter.

    Cheap exact pre-test: when more than half the samples satisfy threshold x p >=
    max(p), the median (the middle sample, or the mean of the middle two) is one of
    them or lies between two of them, so threshold x median >= max(p) and nothing
    is flagged. For noise alone the maximum of 128 exponential powers is about
    5.4 x their mean, so 76 % of the samples pass at threshold 20 and the median is
    never needed; only a row with a real outlier is sorted.
    """
    m = power.size
    top = power[0]
    for i in range(1, m):
        if power[i] > top:
            top = power[i]
    count = 0
    for i in range(m):
        if threshold * power[i] >= top:
            count += 1
    if count >= m // 2 + 1:
        return
    srt = np.sort(power)
    if m % 2:
        med = srt[m // 2]
    else:
        med = (srt[m // 2 - 1] + srt[m // 2]) * half  # numpy's mean of the middle two
    limit = threshold * max(med, tiny)
    for i in range(m):
        if power[i] > limit:
            out[i] = True


@njit(cache=True)
def _burst_flags(x: np.ndarray, threshold, summed_threshold, tiny, half,
                 differences: bool) -> np.ndarray:
    """Flags (R, N) of ``x`` (R rows, K channels, N samples): the amplitude test per
    channel and, if ``differences``, the third-difference tests (per channel and
    summed over the channels; ``_differences_hit``, order 3). ``threshold``,
    ``summed_threshold``, ``tiny`` and ``half`` (0.5) come in the power's own precision."""
    n_rows, k_ch, n = x.shape
    hit = np.zeros((n_rows, n), np.bool_)
    m = n - 3
    power = np.empty(n, x.real.dtype)
    dpower = np.empty(max(m, 0), x.real.dtype)
    summed = np.empty(max(m, 0), x.real.dtype)
    dhit = np.zeros(max(m, 0), np.bool_)
    for r in range(n_rows):
        dhit[:] = False
        for kk in range(k_ch):
            row = x[r, kk]
            for i in range(n):
                v = row[i]
                power[i] = v.real * v.real + v.imag * v.imag
            _row_above_median(power, threshold, tiny, half, hit[r])
            if differences and m > 0:
                for i in range(m):
                    # np.diff three times: the same operations in the same order.
                    a0, a1, a2, a3 = row[i], row[i + 1], row[i + 2], row[i + 3]
                    b0, b1, b2 = a1 - a0, a2 - a1, a3 - a2
                    d = (b2 - b1) - (b1 - b0)
                    p = d.real * d.real + d.imag * d.imag
                    dpower[i] = p
                    summed[i] = p if kk == 0 else summed[i] + p
                _row_above_median(dpower, threshold, tiny, half, dhit)
        if differences and m > 0:
            if k_ch > 1:
                _row_above_median(summed, summed_threshold, tiny, half, dhit)
            for i in range(m):  # a flagged difference flags the middle two of its stencil
                if dhit[i]:
                    hit[r, i + 1] = True
                    hit[r, i + 2] = True
    return hit


def corrupted_samples(signal: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """Flags (..., N) of samples hit on any channel: ``signal`` is (..., channels, N).

    The amplitude test, and for ``method="interpolate"`` also the same test on a
    difference of the samples (``_differences_hit``); then the guard. Compiled
    for complex64 and complex128 signals (``_burst_flags``, the flags of the
    numpy form exactly), in numpy otherwise.
    """
    return with_guard(_unguarded_flags(signal, config), config.guard_samples)


@lru_cache(maxsize=64)
def _detector_scalars(dtype: np.dtype, n_channels: int, threshold: float,
                      method: str) -> tuple:
    """``_burst_flags``' scalar arguments in the power's precision, once per detector."""
    real = np.dtype(dtype).type(0).real.dtype.type
    return (real(threshold), real(summed_threshold(n_channels)),
            real(np.finfo(np.float32).tiny), real(0.5), method == "interpolate")


def _unguarded_flags(signal: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """``corrupted_samples`` before the guard."""
    if signal.dtype in (np.complex64, np.complex128) and signal.shape[-1] > 0:
        k, n = signal.shape[-2:]
        rows = np.ascontiguousarray(signal).reshape(-1, k, n)
        hit = _burst_flags(rows, *_detector_scalars(signal.dtype, k, config.threshold,
                                                     config.method))
        return hit.reshape(signal.shape[:-2] + (n,))
    return burst_flags_numpy(signal, config)


def burst_flags_numpy(signal: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """The detector's flags before the guard, in numpy: every row's median taken (the
    form ``_burst_flags`` reproduces exactly)."""
    power = signal.real**2 + signal.imag**2
    hit = np.any(_above_median(power, config.threshold), axis=-2)
    if config.method == "interpolate":
        hit |= _differences_hit(signal, config.threshold, DETECTOR_DIFFERENCE_ORDER)
    return hit


def with_guard(hit: np.ndarray, guard: int) -> np.ndarray:
    """``hit`` (..., N) widened by ``guard`` samples on each side."""
    if not guard or not hit.any():
        return hit
    padded = np.pad(hit, [(0, 0)] * (hit.ndim - 1) + [(guard, guard)])
    n = hit.shape[-1]
    return np.logical_or.reduce([padded[..., i:i + n] for i in range(2 * guard + 1)])


def mitigate(signal: np.ndarray, config: MitigationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Suppress interference bursts in ``signal`` (..., channels, N), in its own dtype.

    Returns the cleaned signal and the fraction of samples repaired per row
    (...,), which a caller may use to correct its noise floor. The input is
    never modified; when nothing is flagged (and for ``method="off"``) the
    input itself is returned.
    """
    if config.method == "off":
        return signal, np.zeros(signal.shape[:-2])
    # The guard only widens flags, so a row without any is clean with it too.
    hit = _unguarded_flags(signal, config)
    if not hit.any():
        return signal, np.zeros(signal.shape[:-2])
    hit = with_guard(hit, config.guard_samples)  # corrupted_samples(signal, config)
    if config.method == "interpolate":
        if config.pulse_bandwidth is None:
            return reconstruct(signal, hit, config), hit.mean(axis=-1)
        return _cancel_and_fill(signal, hit, config)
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


def _cancel_and_fill(signal: np.ndarray, hit: np.ndarray,
                     config: MitigationConfig) -> tuple[np.ndarray, np.ndarray]:
    """``mitigate``'s "interpolate" with burst cancellation: detect, cancel, fill, repeated.

    Only the rows with a flag are repaired (the others stay bit for bit): they
    are taken out, repaired and put back, so a batch pays for its hit rows only.
    Per pass, two cancellations: the echoes under the bursts bias the first fit
    of the bursts' amplitudes (they project onto the pulse), so the second fit
    is made on the samples less the echoes the first one's fill put there.
    Then the cancelled rows are searched again (the module's docstring: the
    medians a burst hides under); a row whose flags grew is repaired again from
    its original samples with the grown flags, the others are done.
    """
    k, n = signal.shape[-2:]
    flat_hit = hit.reshape(-1, n)
    rows = np.flatnonzero(flat_hit.any(axis=-1))
    sub = signal.reshape(-1, k, n)[rows]
    bare = replace(config, guard_samples=0)
    core = corrupted_samples(sub, bare)
    sub_hit = flat_hit[rows].copy()
    cancelled = np.empty_like(sub)
    todo = np.arange(rows.size)
    for p in range(config.detection_passes):
        x, c, h = sub[todo], core[todo], sub_hit[todo]
        first = x.copy()
        cancel_bursts(first, c, config.pulse_bandwidth, fit=h)
        echoes = reconstruct(first, h, config)
        cancel_bursts(x, c, config.pulse_bandwidth, echoes, fit=h)
        cancelled[todo] = x
        if p == config.detection_passes - 1:
            break
        grown = c | corrupted_samples(x, bare)
        more = np.any(grown != c, axis=-1)
        if not more.any():
            break
        todo = todo[more]
        core[todo] = grown[more]
        sub_hit[todo] = with_guard(grown[more], config.guard_samples)
    out = signal.copy()
    out.reshape(-1, k, n)[rows] = reconstruct(cancelled, sub_hit, config)
    final = flat_hit.copy()
    final[rows] = sub_hit
    return out, final.reshape(hit.shape).mean(axis=-1)


def cancel_bursts(signal: np.ndarray, core: np.ndarray, pulse_bandwidth: float,
                  echoes: np.ndarray | None = None, fit: np.ndarray | None = None) -> None:
    """Subtract each detected burst's modelled pulse, tails included, from ``signal`` in place.

    A fast crossing through the receiver's ideal low-pass is a band-limited
    impulse, ``g sinc(2 B (t - t_c))`` (the chirp's quadratic phase across the
    band, pi B^2 / |alpha|, is negligible), whose sinc tails reach far beyond
    the samples the detector flags (-19 dB at 3 samples, -25 dB at 5 on the
    default radar) and would stay in the clean stretches. Per row, each run of
    ``core`` flags is one burst: its crossing time t_c is the best match of the
    pulse within a sample of the run's strongest sample (summed over channels),
    and the complex amplitudes g of all the row's bursts are one joint
    least-squares fit, per channel; times and amplitudes are refined in turn
    three times, each time against the row less the other bursts' model.
    This is the reconstruct-and-cancel approach of Bechter and Waldschmidt,
    "Automotive radar interference mitigation by reconstruction and
    cancellation of interference component", IEEE ICMIM 2015, with the pulse
    model of ``crossing_burst``. A fit that does not remove most of the flagged
    samples' energy (a slow, tone-like crossing the sinc does not describe) is
    not applied. ``signal`` is (..., channels, N), ``core`` (..., N);
    ``echoes`` (like ``signal``), if given, is an estimate of the echoes on the
    flagged samples, removed before the fit so that they do not bias it;
    ``fit`` (like ``core``, default ``core``) the samples the amplitudes are fitted on.
    """
    n = signal.shape[-1]
    flat = signal.reshape(-1, *signal.shape[-2:])
    flags = core.reshape(-1, n)
    fit_flags = flags if fit is None else fit.reshape(-1, n)
    known = None if echoes is None else echoes.reshape(flat.shape)
    for r in np.flatnonzero(flags.any(axis=-1)):
        x = flat[r].astype(np.complex128)
        if known is not None:
            x = x - known[r]
        model, apply = _burst_model(x, flags[r], fit_flags[r], float(pulse_bandwidth), _SHIFTS)
        if apply:
            flat[r] -= model.astype(signal.dtype)


@njit(cache=True)
def _run_peaks(flags: np.ndarray, power: np.ndarray) -> np.ndarray:
    """The strongest sample of each run of ``flags`` (one burst per run)."""
    n = flags.size
    peaks = []
    i = 0
    while i < n:
        if not flags[i]:
            i += 1
            continue
        best = i
        j = i
        while j < n and flags[j]:
            if power[j] > power[best]:
                best = j
            j += 1
        peaks.append(best)
        i = j
    out = np.empty(len(peaks), np.int64)
    for q in range(len(peaks)):
        out[q] = peaks[q]
    return out


@njit(cache=True)
def _burst_pulses(peaks: np.ndarray, n: int, pulse_bandwidth: float, shifts: np.ndarray):
    """Each burst's window of +-3 samples about its peak (clipped to the row: repeated
    edge samples are masked out of the match), its trial crossing times ``tau`` and the
    pulses sinc(B (t - tau)) on the window, with their energies."""
    nb, ns, nw = peaks.size, shifts.size, 7
    wins = np.empty((nb, nw), np.int64)
    inside = np.empty((nb, nw))
    for q in range(nb):
        for w in range(nw):
            t = peaks[q] + w - 3
            inside[q, w] = 1.0 if 0 <= t < n else 0.0
            wins[q, w] = min(max(t, 0), n - 1)
    tau = np.empty((nb, ns))
    pulses = np.empty((nb, ns, nw))
    energy = np.zeros((nb, ns))
    for q in range(nb):
        for s in range(ns):
            tau[q, s] = peaks[q] + shifts[s]
            for w in range(nw):
                v = np.sinc(pulse_bandwidth * (wins[q, w] - tau[q, s])) * inside[q, w]
                pulses[q, s, w] = v
                energy[q, s] += v * v
    return wins, tau, pulses, energy


@njit(cache=True)
def _best_time(match: np.ndarray, tau: np.ndarray, step_size: float) -> float:
    """The best trial time of one burst, refined by a parabola through the match's peak."""
    ns = match.size
    best_s = 0
    for s in range(1, ns):
        if match[s] > match[best_s]:
            best_s = s
    i = min(max(best_s, 1), ns - 2)
    a, b, c = match[i - 1], match[i], match[i + 1]
    den = a - 2.0 * b + c
    step = 0.5 * (a - c) / den if den < 0.0 else 0.0
    return tau[i] + min(max(step, -0.5), 0.5) * step_size


@njit(cache=True)
def _burst_times(x, wins, tau, pulses, energy, basis, g, step_size):
    """Each burst's crossing time, matched against the row less the other bursts' current
    model (their tails overlap)."""
    k_ch = x.shape[0]
    nb, ns, nw = pulses.shape
    model = np.ascontiguousarray(basis.astype(np.complex128)) @ g  # (n, channels)
    centres = np.empty(nb)
    y = np.empty((nw, k_ch), np.complex128)
    match = np.empty(ns)
    for q in range(nb):
        for w in range(nw):
            t = wins[q, w]
            for c in range(k_ch):
                y[w, c] = x[c, t] - (model[t, c] - basis[t, q] * g[q, c])
        for s in range(ns):
            tot = 0.0
            for c in range(k_ch):
                acc = 0j
                for w in range(nw):
                    acc += pulses[q, s, w] * y[w, c]
                tot += acc.real * acc.real + acc.imag * acc.imag
            match[s] = tot / energy[q, s]
        centres[q] = _best_time(match, tau[q], step_size)
    return centres


@njit(cache=True)
def _burst_model(x: np.ndarray, flags: np.ndarray, fit_flags: np.ndarray,
                 pulse_bandwidth: float, shifts: np.ndarray):
    """One row's burst model (``cancel_bursts``): (model (K, N) complex128, whether it
    removes at least half the fitted samples' energy). ``x`` (K, N) complex128."""
    k_ch, n = x.shape
    power = np.zeros(n)
    for c in range(k_ch):
        for i in range(n):
            v = x[c, i]
            power[i] += v.real * v.real + v.imag * v.imag
    peaks = _run_peaks(flags, power)
    nb = peaks.size
    wins, tau, pulses, energy = _burst_pulses(peaks, n, pulse_bandwidth, shifts)
    ff = np.flatnonzero(fit_flags)
    g = np.zeros((nb, k_ch), np.complex128)
    basis = np.zeros((n, nb))
    xt_ff = np.ascontiguousarray(x[:, ff].T)  # (fitted samples, channels)
    for _ in range(3):
        # Each burst's time, then all amplitudes jointly.
        centres = _burst_times(x, wins, tau, pulses, energy, basis, g, shifts[1] - shifts[0])
        for t in range(n):
            for q in range(nb):
                basis[t, q] = np.sinc(pulse_bandwidth * (t - centres[q]))
        bf = np.ascontiguousarray(basis[ff])
        gram = bf.T @ bf
        tr = np.trace(gram)
        for q in range(nb):
            gram[q, q] += 1e-9 * tr + 1e-30
        g = np.ascontiguousarray(np.linalg.solve(
            gram.astype(np.complex128), np.ascontiguousarray(bf.T).astype(np.complex128) @ xt_ff))
    model = np.ascontiguousarray((basis.astype(np.complex128) @ g).T)
    before = 0.0
    after = 0.0
    for c in range(k_ch):
        for t in ff:
            v = x[c, t]
            d = v - model[c, t]
            before += v.real * v.real + v.imag * v.imag
            after += d.real * d.real + d.imag * d.imag
    return model, after < 0.5 * before


_SHIFTS = np.linspace(-1.0, 1.0, 41)


#: False-alarm probability per row of each modelled tone (``tone_model``).
TONE_PFA = 1e-3
#: Zero padding of the periodogram that seeds each tone's frequency.
TONE_OVERSAMPLING = 8


def reconstruct(signal: np.ndarray, hit: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """The flagged samples of each row filled (a copy): the row's strong tones modelled on
    its clean samples (``tone_model``, up to ``config.max_tones``), the residual filled by
    AR interpolation (``ar_interpolate``). ``signal`` (..., channels, N), ``hit`` (..., N).
    """
    if config.max_tones == 0:
        return ar_interpolate(signal, hit, config.ar_order)
    out = signal.copy()
    flat = out.reshape(-1, *signal.shape[-2:])
    flags = hit.reshape(-1, signal.shape[-1])
    for r in np.flatnonzero(flags.any(axis=-1)):
        x, miss = flat[r].astype(np.complex128), flags[r]
        tones = tone_model(x, miss, config.max_tones)
        rest = _fill_row(x - tones, miss, config.ar_order)
        flat[r][:, miss] = (tones[:, miss] + rest[:, miss]).astype(signal.dtype)
    return out


@lru_cache(maxsize=64)
def _tone_threshold(n_channels: int, n_samples: int) -> float:
    """A tone's channel-summed power over the noise, at ``TONE_PFA`` per row: the
    noise's is Gamma(K, 1), tried at about N independent frequencies."""
    return float(gammainccinv(n_channels, TONE_PFA / n_samples))


#: A mask line (a spectral line of the row's clean-sample indicator away from 0) that can
#: put a tone's replica within this power ratio of the tone makes the replica a candidate
#: (a gap of 6 samples in every 10: the line at +-fs / 10 is 0.59, -2.3 dB).
REPLICA_LINE_RATIO = 0.25
#: The most mask lines, i.e. replica candidates, tried per tone.
REPLICA_CANDIDATES = 4


def tone_model(x: np.ndarray, miss: np.ndarray, max_tones: int) -> np.ndarray:
    """The strong tones of one row (channels, N), fitted to its clean samples (``~miss``).

    Greedy, each tone against the residual of the ones before (RELAX's first
    sweep, Li and Stoica 1996): its frequency, shared by the channels, is the
    peak of the clean residual's periodogram summed over the channels
    (``TONE_OVERSAMPLING`` x zero-padded), refined by three Newton steps on
    that sum, or one of that peak's mask replicas (``_pick_tone``, below); it
    is kept if its power stands above ``_tone_threshold`` x the residual's
    noise (the median of the clean residual's power / ln 2, which an
    unmodelled echo only raises), and then all the kept tones' complex
    amplitudes, one per tone and channel, are one least-squares fit to the
    clean samples. Returns the model on every sample (complex128, like ``x``).

    The replica ambiguity: the clean samples are the row times the mask w_t
    (1 where clean), so their periodogram is every tone convolved with the
    mask's spectrum. A regular gap pattern (an interferer crossing every P
    samples) has lines at multiples of 1 / P besides the one at 0, and each
    puts a replica of every tone beside it, 2.3 dB below it for a gap of 6
    samples in every 10 (``REPLICA_LINE_RATIO``); with several echoes, one's
    replica landing on another's bin, the periodogram's peak can be a replica,
    and a replica put into the gaps moves the echo 1 / P away (a ghost). So
    each peak is weighed against the frequencies it would be a replica of (the
    peak less each strong mask line) by a held-out prediction test
    (``_held_out_errors``): the candidates, each with the tones kept so far,
    are fitted to the first half of every clean stretch and scored on how well
    they predict the second half, and the other way round. A replica is the
    tone times the mask line's e^(j 2 pi t / P), which on samples at the same
    places in the gap period looks like the tone, but its phase runs 2 pi / P
    per sample off the tone's within a clean stretch, so it cannot predict
    across one; the true tone does (the reason the AR fill, which predicts
    sample to sample, keeps an echo at its bin).
    """
    k, n = x.shape
    keep = ~miss
    n_clean = int(np.count_nonzero(keep))
    model = np.zeros((k, n), np.complex128)
    if n_clean < 4 * max_tones or n_clean < 8:
        return model
    t = np.arange(n, dtype=float)
    w = keep.astype(float)
    xc = x[:, keep]
    threshold = _tone_threshold(k, n)
    grid = TONE_OVERSAMPLING * n
    lines = _mask_lines(w, grid)
    folds = _stretch_halves(keep)
    basis = np.empty((n, 0), np.complex128)
    resid = x * w
    for _ in range(max_tones):
        power = np.sum(np.abs(np.fft.fft(resid, grid, axis=-1)) ** 2, axis=0)
        nu = _pick_tone(x, resid, power, basis, lines, folds, t, w)
        s0 = resid @ (np.exp(-2j * np.pi * nu * t) * w)
        noise = np.median(np.abs(resid[:, keep]) ** 2) / math.log(2.0)
        if np.sum(np.abs(s0) ** 2) / n_clean <= threshold * noise:
            break
        basis = np.column_stack([basis, np.exp(2j * np.pi * nu * t)])
        amp = np.linalg.lstsq(basis[keep], xc.T, rcond=None)[0]  # (tones, channels)
        model = (basis @ amp).T
        resid = (x - model) * w
    return model


def _refined_frequency(resid: np.ndarray, nu: float, t: np.ndarray, w: np.ndarray,
                       grid: int) -> float:
    """``nu`` (a grid frequency) refined by three Newton steps on the periodogram
    f(nu) = sum_c |sum_t w_t r_ct e^(-j 2 pi nu t)|^2, each within half a grid step."""
    for _ in range(3):
        e = np.exp(-2j * np.pi * nu * t) * w
        s0, s1, s2 = resid @ e, resid @ (e * (-2j * np.pi * t)), resid @ (
            e * -(2 * np.pi * t) ** 2)
        d1 = 2.0 * np.real(np.vdot(s0, s1))
        d2 = 2.0 * np.real(np.vdot(s1, s1) + np.vdot(s0, s2))
        if d2 >= 0.0:
            break
        nu += float(np.clip(-d1 / d2, -0.5 / grid, 0.5 / grid))
    return nu


def _pick_tone(x: np.ndarray, resid: np.ndarray, power: np.ndarray, basis: np.ndarray,
               lines: np.ndarray, folds: tuple[np.ndarray, np.ndarray] | None,
               t: np.ndarray, w: np.ndarray) -> float:
    """The next tone's frequency: the residual periodogram's peak, or a frequency it may be
    a mask replica of (the periodogram's largest value within half a bin of the peak less
    a mask line), whichever predicts held-out clean samples best together with the tones
    already kept (``tone_model``); then refined (``_refined_frequency``)."""
    grid = power.size
    peak = int(np.argmax(power))
    if folds is not None and lines.size:
        half = TONE_OVERSAMPLING // 2
        near = (np.round(peak - lines * grid).astype(np.int64)[:, None]
                + np.arange(-half, half + 1)) % grid
        cands = np.concatenate(([peak], near[np.arange(near.shape[0]),
                                             np.argmax(power[near], axis=1)]))
        peak = int(cands[np.argmin(_held_out_errors(x, basis, cands / grid, folds, t))])
    return _refined_frequency(resid, peak / grid, t, w, grid)


def _mask_lines(w: np.ndarray, grid: int) -> np.ndarray:
    """The shifts (cycles per sample, in (0, 1)) of the mask's strongest spectral lines
    outside its main lobe: local maxima of |W(f)|^2 at least ``REPLICA_LINE_RATIO`` x
    |W(0)|^2, the ``REPLICA_CANDIDATES`` strongest. A tone's replica by a line at f sits
    at the tone's frequency + f."""
    spec = np.abs(np.fft.rfft(w, grid)) ** 2  # the mask is real: |W(-f)| = |W(f)|
    lobe = int(math.ceil(1.5 * grid / w.size))  # past the main lobe's first nulls (+-1 / N)
    idx = np.arange(lobe, spec.size - 1)
    peak = (spec[idx] >= spec[idx - 1]) & (spec[idx] >= spec[idx + 1]) & (
        spec[idx] >= REPLICA_LINE_RATIO * spec[0])
    found = idx[peak]
    found = found[np.argsort(-spec[found], kind="stable")][:(REPLICA_CANDIDATES + 1) // 2]
    return np.concatenate([found, grid - found]) / grid


def _stretch_halves(keep: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The clean samples split into the first and the second half of each clean stretch
    (a stretch of one sample counts as a first half); None when either half has too
    few samples to fit the most tones."""
    idx = np.arange(keep.size)
    start = keep & ~np.concatenate(([False], keep[:-1]))
    stretch = np.cumsum(start) - 1
    first_at = idx[start]
    pos = idx - first_at[np.maximum(stretch, 0)]
    length = np.bincount(stretch[keep], minlength=first_at.size)
    first = keep & (2 * pos < length[np.maximum(stretch, 0)])
    second = keep & ~first
    if min(np.count_nonzero(first), np.count_nonzero(second)) < 16:
        return None
    return first, second


def _held_out_errors(x: np.ndarray, basis: np.ndarray, nus: np.ndarray,
                     folds: tuple[np.ndarray, np.ndarray], t: np.ndarray) -> np.ndarray:
    """Per trial frequency in ``nus``: the two-fold held-out error of the kept tones
    (``basis``, N x tones) plus one at it, i.e. the amplitudes fitted (least squares, all
    channels) to one half of the clean stretches and the other half's residual energy,
    summed over both ways (compiled: ``_held_out_kernel``)."""
    trial = np.exp(2j * np.pi * t[:, None] * nus[None, :])  # (N, trials)
    first, second = (np.flatnonzero(f) for f in folds)
    return _held_out_kernel(np.ascontiguousarray(x), np.ascontiguousarray(basis), trial,
                            first, second)


@njit(cache=True)
def _held_out_kernel(x: np.ndarray, basis: np.ndarray, trial: np.ndarray,
                     first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``_held_out_errors``: x (K, N), basis (N, p), trial (N, trials), complex128; the
    folds' sample indices. Normal equations with a 1e-9 ridge (as ``_burst_model``)."""
    k = x.shape[0]
    p = basis.shape[1]
    m = p + 1
    err = np.zeros(trial.shape[1])
    b = np.empty((x.shape[1], m), np.complex128)
    b[:, :p] = basis
    for c in range(trial.shape[1]):
        b[:, p] = trial[:, c]
        for fold in range(2):
            fit = first if fold == 0 else second
            test = second if fold == 0 else first
            gram = np.zeros((m, m), np.complex128)
            rhs = np.zeros((m, k), np.complex128)
            for t in fit:
                for u in range(m):
                    bu = np.conj(b[t, u])
                    for v in range(m):
                        gram[u, v] += bu * b[t, v]
                    for q in range(k):
                        rhs[u, q] += bu * x[q, t]
            ridge = 0.0
            for u in range(m):
                ridge += gram[u, u].real
            for u in range(m):
                gram[u, u] += 1e-9 * ridge + 1e-30
            amp = np.linalg.solve(gram, rhs)  # (p + 1, K)
            tot = 0.0
            for t in test:
                for q in range(k):
                    v = x[q, t]
                    for u in range(m):
                        v -= b[t, u] * amp[u, q]
                    tot += v.real * v.real + v.imag * v.imag
            err[c] += tot
    return err


def ar_interpolate(signal: np.ndarray, hit: np.ndarray, max_order: int) -> np.ndarray:
    """Fill the flagged samples of each row by least-squares AR interpolation (Janssen 1986).

    ``signal`` is (..., channels, N), ``hit`` (..., N) the flags shared by the
    channels. Only rows with a flag are touched; a copy is returned.
    """
    out = signal.copy()
    flat = out.reshape(-1, *signal.shape[-2:])
    flags = hit.reshape(-1, signal.shape[-1])
    for r in np.flatnonzero(flags.any(axis=-1)):
        flat[r] = _fill_row(flat[r].astype(np.complex128), flags[r], max_order).astype(
            signal.dtype)
    return out


@njit(cache=True)
def _ar_order(miss: np.ndarray, max_order: int):
    """The AR order a row's clean stretches support (0: none) and the ends t of its
    clean windows x[t - p .. t]: the largest p <= max_order with at least p windows."""
    n = miss.size
    run = np.zeros(n + 1, np.int64)
    for i in range(n):  # run[i + 1]: clean samples ending at i
        run[i + 1] = 0 if miss[i] else run[i] + 1
    for p in range(min(max_order, n // 4), 0, -1):
        ends = np.flatnonzero(run[1:] >= p + 1)
        if ends.size >= p:  # 2 k p equations or more for p unknowns
            return p, ends
    return 0, np.zeros(0, np.int64)


@njit(cache=True)
def _ar_coefficients(x: np.ndarray, ends: np.ndarray, p: int) -> np.ndarray:
    """The modified covariance AR fit: forward x[t] = sum_i c_i x[t - i] and backward
    conj(x[t - p]) = sum_i c_i conj(x[t - p + i]) over the clean windows, all channels."""
    k = x.shape[0]
    nw = ends.size
    a = np.empty((2 * k * nw, p), np.complex128)
    b = np.empty(2 * k * nw, np.complex128)
    for c in range(k):
        for w in range(nw):
            t = ends[w]
            r = c * nw + w
            for i in range(p):
                a[r, i] = x[c, t - 1 - i]
                a[k * nw + r, i] = np.conj(x[c, t - p + 1 + i])
            b[r] = x[c, t]
            b[k * nw + r] = np.conj(x[c, t - p])
    ah = np.ascontiguousarray(np.conj(a).T)
    gram = ah @ a
    ridge = 1e-9 * np.trace(gram).real / p + 2.2250738585072014e-308  # + float tiny
    for i in range(p):
        gram[i, i] += ridge
    return np.linalg.solve(gram, ah @ b)


@njit(cache=True)
def _error_normal(coef: np.ndarray, n: int) -> np.ndarray:
    """R = E^H E of the prediction errors, forward e[t] = sum_i a_i x[t - i] (a_0 = 1,
    a_i = -c_i) and backward e'[t] = sum_i conj(a_i) x[t - p + i], t = p .. N - 1 (every
    sample, the row's ends included, then enters some error with weight 1); the error
    energy is x^H R x. R is banded; built band by band."""
    p = coef.size
    filt = np.empty(p + 1, np.complex128)
    filt[0] = 1.0
    filt[1:] = -coef
    normal = np.zeros((n, n), np.complex128)
    for i in range(p + 1):
        for m in range(p + 1):
            w = np.conj(filt[i]) * filt[m]
            for t in range(p, n):
                normal[t - i, t - m] += w  # forward: E[t, t - i] = a_i
            for t in range(p, n):
                normal[t - p + i, t - p + m] += np.conj(w)  # backward: E'[t, t - p + i]
    return normal


@njit(cache=True)
def _fill_row(x: np.ndarray, miss: np.ndarray, max_order: int) -> np.ndarray:
    """One row (channels, N): the AR fit on its clean stretches, then the least-squares
    fill (the missing samples that minimise the prediction error energy x^H R x)."""
    k, n = x.shape
    p, ends = _ar_order(miss, max_order)
    mi = np.flatnonzero(miss)
    if p == 0:
        for i in mi:
            x[:, i] = 0.0
        return x
    normal = _error_normal(_ar_coefficients(x, ends, p), n)
    ci = np.flatnonzero(~miss)
    nm = mi.size
    lhs = np.empty((nm, nm), np.complex128)
    cross = np.empty((nm, ci.size), np.complex128)
    for u in range(nm):
        for v in range(nm):
            lhs[u, v] = normal[mi[u], mi[v]]
        for v in range(ci.size):
            cross[u, v] = normal[mi[u], ci[v]]
    ridge = 1e-6 * np.trace(lhs).real / nm
    for u in range(nm):
        lhs[u, u] += ridge
    rhs = -(cross @ np.ascontiguousarray(x[:, ci].T))  # (missing, channels)
    sol = np.linalg.solve(lhs, rhs)
    for u in range(nm):
        for c in range(k):
            x[c, mi[u]] = sol[u, c]
    return x
