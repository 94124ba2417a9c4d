"""Time-multiplexed CW front end shared by the multi-frequency radars (mfcw, dual2f).

A *channel* is one (antenna, carrier) combination. The transmitter steps
through the channels in a fixed order, one dwell ``dt`` each; one pass through
all active slots is one *sample period* ``Ts = n_slots * dt``. Channel j's
n-th sample is taken at ``t = t_n + tau_j`` with the centred grids::

    t_n   = (n - (N - 1) / 2) * Ts            (n = 0 .. N-1)
    tau_j = (s_j - (n_slots - 1) / 2) * dt    (s_j the channel's slot in the period)

so ``t = 0`` is the centre of the cycle; the scene describes the geometry at
that instant. A scatterer at range R(t) = R0 + Rdot * t from the channel's
antenna returns ``a * exp(-j 4 pi f_j R(t) / c)``: a Doppler tone at
``fd_j = -2 f_j Rdot / c`` (positive when closing). Samples are in units of the
receiver noise rms, so the complex white noise has unit variance per sample and
``a**2`` is the per-sample SNR from the radar equation (amplitude ~ sqrt(sigma)
/ R^2).

Processing, vectorised over the batch: a low-sidelobe window and a zero-padded
FFT per channel; the non-coherent sum over the detection channels, normalised
to the noise floor, against a threshold set by the false-alarm probability;
local maxima; Gaussian interpolation then Newton steps on the windowed
periodogram (the maximum of a single tone's periodogram is exactly its
frequency), then Newton steps on each peak's rectangular periodogram with the
frame's other peaks subtracted (maximum likelihood, at the Cramer-Rao bound);
then a joint least-squares fit of all peaks of a frame
(rectangular basis, the maximum-likelihood amplitudes given the frequencies,
which also removes the leakage between peaks) and the compensation of the
Doppler rotation ``2 pi fd_j tau_j`` that time multiplexing puts between
channels. The result per peak is one complex value per channel referred to the
common time origin: the input of the multi-frequency range solvers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.fft
from numba import njit
from scipy.signal import windows
from scipy.stats import gamma

from radar.constants import C_MPS
from radar.faults import Interferer
from radar.interference import MitigationConfig, mitigate
from radar.noise import complex_noise

#: Thermal noise density kT0 at 290 K.
KT0_DBM_PER_HZ = -173.98
#: Four-term Blackman-Harris: -92 dB sidelobes, so a 90 dB-SNR target at 2 m
#: raises no sidelobe peaks; its noise bandwidth is 2.0 bins.
WINDOW = "blackmanharris"
#: Peaks weaker than the frame's strongest by more than this are window
#: sidelobes, not targets (the window's sidelobe level less a margin).
SIDELOBE_GUARD_DB = 85.0
ZERO_PAD = 2
NEWTON_STEPS = 2  # per stage: windowed, then maximum likelihood
#: Relative carrier spread below which channels share a least-squares basis:
#: at +-83 kHz Doppler and a 3 ms record the residual phase ramp reaches about
#: 0.01 cycle at the record ends (zero-mean over the centred record).
BASIS_SCALE_TOL = 1e-4


@dataclass(frozen=True)
class LinkBudget:
    """Monostatic radar equation and receiver noise floor, in dB units.

    Per-sample SNR = Pt G^2 lambda^2 sigma / ((4 pi)^3 R^4 L) / (k T0 B F).
    """

    tx_power_dbm: float
    antenna_gain_dbi: float
    noise_figure_db: float
    system_loss_db: float
    noise_bandwidth_hz: float

    @property
    def noise_floor_dbm(self) -> float:
        """Receiver noise power per complex sample."""
        return KT0_DBM_PER_HZ + 10.0 * math.log10(self.noise_bandwidth_hz) + self.noise_figure_db

    def snr_per_sample_db(self, range_m, rcs_m2, carrier_hz) -> np.ndarray:
        """Per-sample SNR (dB) of a point scatterer (arrays broadcast)."""
        r = np.asarray(range_m, dtype=float)
        lam = C_MPS / np.asarray(carrier_hz, dtype=float)
        rcs_db = 10.0 * np.log10(np.maximum(np.asarray(rcs_m2, dtype=float), 1e-30))
        received_dbm = (
            self.tx_power_dbm
            + 2.0 * self.antenna_gain_dbi
            + 20.0 * np.log10(lam)
            + rcs_db
            - 30.0 * math.log10(4.0 * math.pi)
            - 40.0 * np.log10(r)
            - self.system_loss_db
        )
        return received_dbm - self.noise_floor_dbm


@dataclass(frozen=True)
class ChannelPlan:
    """Carrier, antenna position and slot of each channel of one cycle.

    By default channel j uses slot j of a period of ``n_channels`` slots;
    ``slot_index`` and ``slots_per_period`` describe a subset of a longer
    period (one antenna of the dual radar).
    """

    carrier_hz: np.ndarray  # (n_ch,)
    antenna_y_m: np.ndarray  # (n_ch,) antenna lateral position (x = 0)
    dwell_s: float
    n_samples: int
    slot_index: np.ndarray | None = None
    slots_per_period: int | None = None

    @property
    def n_channels(self) -> int:
        return int(self.carrier_hz.size)

    @property
    def period_slots(self) -> int:
        return self.n_channels if self.slots_per_period is None else int(self.slots_per_period)

    @property
    def sample_period_s(self) -> float:
        return self.period_slots * self.dwell_s

    @property
    def record_s(self) -> float:
        """Duration of the cycle: slots x samples x dwell."""
        return self.n_samples * self.sample_period_s

    @cached_property
    def sample_times_s(self) -> np.ndarray:
        n = self.n_samples
        return (np.arange(n) - (n - 1) / 2.0) * self.sample_period_s

    @cached_property
    def slot_offsets_s(self) -> np.ndarray:
        j = np.arange(self.n_channels) if self.slot_index is None else self.slot_index
        return (j - (self.period_slots - 1) / 2.0) * self.dwell_s

    def subset(self, channels: np.ndarray) -> ChannelPlan:
        """The plan of some channels, keeping their slots in the full period."""
        ch = np.asarray(channels, dtype=int)
        slots = (np.arange(self.n_channels) if self.slot_index is None else self.slot_index)[ch]
        return ChannelPlan(self.carrier_hz[ch], self.antenna_y_m[ch], self.dwell_s,
                           self.n_samples, slots, self.period_slots)

    @property
    def doppler_bin_hz(self) -> float:
        return 1.0 / self.record_s

    @property
    def max_doppler_hz(self) -> float:
        """Unambiguous Doppler: complex samples cover (-1/(2 Ts), 1/(2 Ts))."""
        return 0.5 / self.sample_period_s


@dataclass(frozen=True)
class ScattererBatch:
    """Point scatterers of a batch padded to (batch, S); padding has rcs 0.

    ``range_offset_m`` shifts each scattering centre along the line of sight
    for this cycle only (see ``scintillate``).
    """

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    rcs_m2: np.ndarray
    range_offset_m: np.ndarray | None = None

    @classmethod
    def from_scenes(cls, scenes, fov_rad: float) -> ScattererBatch:
        """Gather each scene's scatterers; those outside the beam are dropped.

        The beam is flat inside +-``fov_rad`` of boresight and zero outside.
        There is no range gate: every scatterer in the beam is synthesised
        (range aliasing is the radar's physics, not ours to hide).
        """
        per = []
        for s in scenes:
            sc = s.scatterers()
            keep = np.abs(sc.azimuth_rad) <= fov_rad
            per.append((sc.x[keep], sc.y[keep], sc.vx[keep], sc.vy[keep], sc.rcs_m2[keep]))
        width = max([p[0].size for p in per] + [1])
        arrays = [np.zeros((len(per), width)) for _ in range(5)]
        arrays[0][:] = 1.0  # padding sits at 1 m with zero RCS
        for b, p in enumerate(per):
            k = p[0].size
            for a, v in zip(arrays, p, strict=True):
                a[b, :k] = v
        return cls(*arrays)

    def select(self, idx: np.ndarray) -> ScattererBatch:
        off = None if self.range_offset_m is None else self.range_offset_m[idx]
        return ScattererBatch(self.x[idx], self.y[idx], self.vx[idx], self.vy[idx],
                              self.rcs_m2[idx], off)

    def scintillate(
        self, rng: np.random.Generator, fluctuation_db: float, jitter_m: float
    ) -> ScattererBatch:
        """This cycle's draw of target scintillation, independent per scatterer and cycle.

        A vehicle's scattering centres wander with aspect and body motion: the
        RCS varies (log-normal, ``fluctuation_db`` standard deviation) and each
        centre moves along the line of sight (Gaussian, ``jitter_m``; 1 mm is
        3 rad of carrier phase at 76 GHz but 3e-5 rad of the 750 kHz range
        step). It is what makes two same-speed targets beat from cycle to cycle
        (the patent's "multipath or the like"); a single target keeps its range.
        """
        shape = self.x.shape
        rcs = self.rcs_m2
        if fluctuation_db > 0:
            rcs = rcs * 10.0 ** (rng.normal(0.0, fluctuation_db, shape) / 10.0)
        off = rng.normal(0.0, jitter_m, shape) if jitter_m > 0 else np.zeros(shape)
        return ScattererBatch(self.x, self.y, self.vx, self.vy, rcs, off)


def synthesize_frames(
    scat: ScattererBatch,
    plan: ChannelPlan,
    link: LinkBudget,
    rng: np.random.Generator,
    n_rows: int | None = None,
) -> np.ndarray:
    """Raw samples (batch, n_rows, N) complex64; rows past the plan's channels stay 0.

    Unused rows are channels that were not transmitted this cycle (the
    adaptive MFCW radar's two-frequency cycles in a three-frequency frame).
    The carrier phase -4 pi f R0 / c is reduced mod 2 pi in float64 and the
    Doppler ramp is summed in float64 (``_sum_tones``, compiled); the noise is
    ``radar.noise.complex_noise``.
    """
    n_batch, n_scat = scat.x.shape
    n_ch = plan.n_channels
    rows = n_ch if n_rows is None else n_rows
    n = plan.n_samples
    f = plan.carrier_hz[None, None, :]  # (1, 1, C)
    k = 4.0 * np.pi * f / C_MPS
    tau = plan.slot_offsets_s[None, None, :]
    dx = scat.x[:, :, None]
    dy = scat.y[:, :, None] - plan.antenna_y_m[None, None, :]
    r = np.hypot(dx, dy)  # (b, S, C)
    rdot = (dx * scat.vx[:, :, None] + dy * scat.vy[:, :, None]) / r
    rcs = scat.rcs_m2[:, :, None]
    amp = np.where(rcs > 0, 10.0 ** (link.snr_per_sample_db(r, rcs, f) / 20.0), 0.0)
    if scat.range_offset_m is not None:
        r = r + scat.range_offset_m[:, :, None]
    omega = -k * rdot  # (b, S, C) rad/s
    phasor = amp * np.exp(1j * np.mod(-k * r + omega * tau, 2.0 * np.pi))
    out = np.zeros((n_batch, rows, n), dtype=np.complex64)
    t = plan.sample_times_s
    _sum_tones(phasor, omega, float(t[0]), plan.sample_period_s, out)
    out[:, :n_ch] += complex_noise(rng, (n_batch, n_ch, n))
    return out


@njit(cache=True)
def _sum_tones(phasor: np.ndarray, omega: np.ndarray, t0: float, ts: float,
               out: np.ndarray) -> None:
    """out[b, c, n] += sum_s phasor[b, s, c] exp(j omega[b, s, c] (t0 + n ts)).

    Each tone is a rotation by exp(j omega ts) per sample (float64, re-anchored
    every 64 samples), summed in float64 in scatterer order and stored as
    complex64; the scatterers' rotations run side by side (independent chains).
    """
    n_batch, n_scat, n_ch = phasor.shape
    n = out.shape[2]
    zr = np.empty(n_scat)
    zi = np.empty(n_scat)
    sr = np.empty(n_scat)
    si = np.empty(n_scat)
    idx = np.empty(n_scat, np.int64)
    for b in range(n_batch):
        for c in range(n_ch):
            k = 0
            for s in range(n_scat):
                if phasor[b, s, c] != 0.0:
                    idx[k] = s
                    w = omega[b, s, c]
                    sr[k] = math.cos(w * ts)
                    si[k] = math.sin(w * ts)
                    k += 1
            for lo in range(0, n, 64):
                for q in range(k):
                    s = idx[q]
                    w = omega[b, s, c]
                    ph = w * (t0 + lo * ts)
                    z = phasor[b, s, c] * complex(math.cos(ph), math.sin(ph))
                    zr[q] = z.real
                    zi[q] = z.imag
                for i in range(lo, min(lo + 64, n)):
                    ar = 0.0
                    ai = 0.0
                    for q in range(k):
                        a, bb = zr[q], zi[q]
                        ar += a
                        ai += bb
                        zr[q] = a * sr[q] - bb * si[q]
                        zi[q] = a * si[q] + bb * sr[q]
                    out[b, c, i] += complex(ar, ai)


@dataclass(frozen=True)
class DopplerPeaks:
    """Doppler peaks of a batch, flat over (frame, peak).

    ``values[p, j]`` is the least-squares complex amplitude of peak p in channel
    j at t = 0 after the time-multiplexing compensation (noise units);
    ``value_var[p]`` its noise variance (complex, per channel).
    """

    frame: np.ndarray  # (P,) int
    doppler_hz: np.ndarray  # (P,) at the reference carrier
    values: np.ndarray  # (P, n_ch) complex128
    value_var: np.ndarray  # (P,)
    detection_stat: np.ndarray  # (P,) summed power over the noise floor

    def __len__(self) -> int:
        return int(self.frame.size)


class DopplerProcessor:
    """Detection, frequency refinement and per-channel amplitudes at each Doppler peak."""

    def __init__(
        self, plan: ChannelPlan, detect_channels: np.ndarray, false_alarm_probability: float
    ):
        self.plan = plan
        self.detect_channels = np.asarray(detect_channels, dtype=int)
        # The detection channels are the first rows: a slice, not a gather.
        self._leading_detect = bool(np.array_equal(self.detect_channels,
                                                   np.arange(self.detect_channels.size)))
        self.reference_hz = float(np.mean(plan.carrier_hz[self.detect_channels]))
        self.scale = plan.carrier_hz / self.reference_hz  # fd_j = scale_j * fd
        # Channels whose Doppler scales agree to BASIS_SCALE_TOL share one
        # least-squares basis (at the group's mean scale): the residual phase
        # ramp is zero-mean over the centred record, so it biases no phase.
        self.basis_groups: list[tuple[np.ndarray, float]] = []
        left = list(np.argsort(self.scale))
        while left:
            first = left[0]
            group = [j for j in left if self.scale[j] - self.scale[first] <= BASIS_SCALE_TOL]
            left = [j for j in left if j not in group]
            chans = np.array(sorted(group))
            self.basis_groups.append((chans, float(np.mean(self.scale[chans]))))
        self._group_of_channel = np.zeros(plan.n_channels, np.int64)
        for g, (chans, _) in enumerate(self.basis_groups):
            self._group_of_channel[chans] = g
        self._group_scale = np.array([sc for _, sc in self.basis_groups])
        n = plan.n_samples
        self.window = windows.get_window(WINDOW, n, fftbins=True).astype(np.float32)
        self.n_fft = scipy.fft.next_fast_len(ZERO_PAD * n)
        self.bin_noise = float(np.sum(self.window.astype(float) ** 2))
        # Sum of n_det unit exponentials (chi-square, 2 n_det dof) exceeds t with prob pfa.
        self.threshold = float(gamma.isf(false_alarm_probability, self.detect_channels.size))
        self.t = plan.sample_times_s
        self.tau = plan.slot_offsets_s

    # -- detection -------------------------------------------------------
    def spectrum(self, x: np.ndarray) -> np.ndarray:
        """Summed windowed power over the detection channels / noise floor: (B, n_fft)."""
        det = self.detect_channels
        xd = (x[:, :det.size] if self._leading_detect else x[:, det]) * self.window
        spec = scipy.fft.fft(xd, n=self.n_fft, axis=-1)
        power = (spec.real**2 + spec.imag**2).sum(axis=1)
        return power / np.float32(self.bin_noise)

    def _initial_doppler(self, k: np.ndarray, s0: np.ndarray, sl: np.ndarray,
                         sr: np.ndarray) -> np.ndarray:
        """Initial Doppler (Hz) of the local maxima at bins ``k``: Gaussian interpolation
        of the statistic at the bin (``s0``) and its left and right neighbours."""
        p0 = np.log(np.maximum(s0, 1e-30))
        pl = np.log(np.maximum(sl, 1e-30))
        pr = np.log(np.maximum(sr, 1e-30))
        denom = pl - 2.0 * p0 + pr
        delta = np.where(denom < 0, 0.5 * (pl - pr) / np.where(denom < 0, denom, -1.0), 0.0)
        delta = np.clip(delta, -0.5, 0.5)
        kk = (k + delta + self.n_fft / 2) % self.n_fft - self.n_fft / 2
        return kk / (self.n_fft * self.plan.sample_period_s)

    def process(self, x: np.ndarray) -> tuple[DopplerPeaks, np.ndarray]:
        """All peaks of a batch of frames (B, n_ch, N) and the detection statistic.

        Detection: the local maxima above the threshold and within
        ``SIDELOBE_GUARD_DB`` of the frame's strongest (``_local_maxima``), their
        Doppler interpolated. Then one compiled call (``_refine_peaks``): Newton
        steps to the maximum of the windowed periodogram summed over the
        detection channels, the merge of peaks that converged together, the
        joint amplitudes, the maximum-likelihood Newton steps on each peak with
        the frame's other peaks subtracted, and the final joint amplitudes.
        """
        stat = self.spectrum(x)
        frame, k, s0, sl, sr = _local_maxima(stat, np.float32(self.threshold), _GUARD32)
        f0 = self._initial_doppler(k, s0, sl, sr)
        ts = self.plan.sample_period_s
        frame, f, values, var, det = _refine_peaks(
            x, frame, f0, s0.astype(np.float64), self.detect_channels, self.window,
            float(self.t[0]), ts, 0.5 / (self.n_fft * ts), 0.25 / (self.plan.n_samples * ts),
            self.scale, self.tau, self._group_of_channel, self._group_scale,
            self.plan.doppler_bin_hz * 0.5, NEWTON_STEPS)
        return DopplerPeaks(frame, f, values, var, det), stat


#: The sidelobe guard as a power ratio, in the statistic's precision.
_GUARD32 = np.float32(10.0 ** (-SIDELOBE_GUARD_DB / 10.0))


@njit(cache=True)
def _local_maxima(stat: np.ndarray, threshold: np.float32, guard: np.float32) -> tuple:
    """(frame, bin, statistic there, at the left and at the right neighbour) of each
    local maximum (circular, ties to the right count) above ``threshold`` and at least
    ``guard`` times the frame's strongest bin, in frame then bin order."""
    n_b, n_f = stat.shape
    count = 0
    for stage in range(2):
        if stage == 1:
            frame = np.empty(count, np.int64)
            k_out = np.empty(count, np.int64)
            s0 = np.empty(count, np.float32)
            sl = np.empty(count, np.float32)
            sr = np.empty(count, np.float32)
            count = 0
        for b in range(n_b):
            strongest = stat[b, 0]
            for k in range(1, n_f):
                strongest = max(strongest, stat[b, k])
            floor = strongest * guard
            for k in range(n_f):
                v, left, right = stat[b, k], stat[b, k - 1], stat[b, (k + 1) % n_f]
                if v > threshold and v > left and v >= right and v >= floor:
                    if stage == 1:
                        frame[count], k_out[count] = b, k
                        s0[count], sl[count], sr[count] = v, left, right
                    count += 1
    return frame, k_out, s0, sl, sr


@njit(cache=True)
def _refine_peaks(
    x: np.ndarray, frame: np.ndarray, f0: np.ndarray, power: np.ndarray, det: np.ndarray,
    window: np.ndarray, t0: float, ts: float, step_windowed: float, step_ml: float,
    scale: np.ndarray, tau: np.ndarray, group_of_channel: np.ndarray,
    group_scale: np.ndarray, tol_hz: float, steps: int,
) -> tuple:
    """From the detected maxima to the peaks (``DopplerProcessor.process``): (frame,
    Doppler Hz, values (P, n_ch), noise variance (P,), detection statistic (P,)).

    The windowed Newton steps (``_newton_peaks``, at most ``step_windowed`` each);
    peaks within ``tol_hz`` of a stronger one of their frame dropped (``_dedupe``);
    joint amplitudes (``_joint_amplitudes``); maximum-likelihood Newton steps on
    the rectangular periodogram of each peak with its frame's other fitted tones
    removed (``_other_peaks_removed``; the windowed estimate costs about 2x the
    Cramer-Rao bound in speed, this reaches it); the final joint amplitudes.
    """
    n_p, n_det, n = frame.size, det.size, x.shape[2]
    f = f0
    if n_p:
        xp = np.empty((n_p, n_det, n), np.complex64)
        for p in range(n_p):
            for c in range(n_det):
                xp[p, c, :] = x[frame[p], det[c], :]
        f = _newton_peaks(xp, window, f0, t0, ts, step_windowed, steps)
    keep = _dedupe(frame, f, power, tol_hz)
    frame, f, power = frame[keep], f[keep], power[keep]
    values, var = _joint_amplitudes(x, frame, f, scale, tau, group_of_channel, group_scale,
                                    t0, ts)
    if frame.size == 0:
        return frame, f, values, var, power
    n_p = frame.size
    coeff = np.empty((n_p, n_det), np.complex128)
    w = np.empty((n_p, n_det))
    for p in range(n_p):
        for c in range(n_det):
            j = det[c]
            ph = 2.0 * math.pi * f[p] * scale[j] * tau[j]
            coeff[p, c] = values[p, j] * complex(math.cos(ph), math.sin(ph))  # undo compensation
            w[p, c] = 2.0 * math.pi * f[p] * scale[j]  # rad/s
    resid = _other_peaks_removed(x, frame, det, coeff, w, t0, ts)
    f = _newton_peaks(resid, np.ones(n, np.float32), f, t0, ts, step_ml, steps)
    values, var = _joint_amplitudes(x, frame, f, scale, tau, group_of_channel, group_scale,
                                    t0, ts)
    return frame, f, values, var, power


@njit(cache=True)
def _newton_peaks(xp: np.ndarray, window: np.ndarray, f0: np.ndarray, t0: float, ts: float,
                  max_step: float, steps: int) -> np.ndarray:
    """Newton steps on sum_ch |Y0(f)|^2, Y0 = sum_n w_n x_n exp(-j 2 pi f t_n), per peak.

    d/df sum |Y0|^2 = 2 Re(conj(Y0) Y1), d2/df2 = 2 (|Y1|^2 + Re(conj(Y0) Y2)) with
    Y1 = sum u (-j 2 pi t), Y2 = sum u (-(2 pi t)^2), u = w x exp(-j 2 pi f t); a
    step is taken only where the curvature is negative, clipped to +-``max_step``.
    The exponential is a per-sample rotation, re-anchored every 64 samples, shared
    by the channels.
    """
    n_p, n_ch, n = xp.shape
    f = f0.copy()
    xr = np.empty((n_ch, n))
    xi = np.empty((n_ch, n))
    er = np.empty(n)
    ei = np.empty(n)
    a = np.empty(n)
    for i in range(n):
        a[i] = 2.0 * math.pi * (t0 + i * ts)
    for p in range(n_p):
        for c in range(n_ch):
            for i in range(n):
                xr[c, i] = window[i] * xp[p, c, i].real
                xi[c, i] = window[i] * xp[p, c, i].imag
        for _ in range(steps):
            w = -2.0 * math.pi * f[p]
            cr, ci = math.cos(w * ts), math.sin(w * ts)
            for lo in range(0, n, 64):
                zr, zi = math.cos(w * (t0 + lo * ts)), math.sin(w * (t0 + lo * ts))
                for i in range(lo, min(lo + 64, n)):
                    er[i], ei[i] = zr, zi
                    zr, zi = zr * cr - zi * ci, zr * ci + zi * cr
            d1 = 0.0
            d2 = 0.0
            for c in range(n_ch):
                s0r = s0i = s1r = s1i = s2r = s2i = 0.0
                for i in range(n):
                    ur = xr[c, i] * er[i] - xi[c, i] * ei[i]
                    ui = xr[c, i] * ei[i] + xi[c, i] * er[i]
                    s0r += ur
                    s0i += ui
                    s1r += ui * a[i]  # u * (-j a)
                    s1i -= ur * a[i]
                    s2r -= ur * a[i] * a[i]
                    s2i -= ui * a[i] * a[i]
                d1 += 2.0 * (s0r * s1r + s0i * s1i)
                d2 += 2.0 * (s1r * s1r + s1i * s1i + s0r * s2r + s0i * s2i)
            if d2 < 0.0:
                f[p] += min(max(-d1 / d2, -max_step), max_step)
    return f


@njit(cache=True)
def _other_peaks_removed(x: np.ndarray, frame: np.ndarray, det: np.ndarray, coeff: np.ndarray,
                         w: np.ndarray, t0: float, ts: float) -> np.ndarray:
    """Each peak's detection-channel signals with its frame's other fitted tones removed:
    (P, n_det, N); peak q's tone in channel c is coeff[q, c] exp(j w[q, c] t)."""
    n_p = frame.size
    n_det = det.size
    n = x.shape[2]
    out = np.empty((n_p, n_det, n), np.complex64)
    acc = np.empty(n, np.complex128)
    lo = 0
    while lo < n_p:
        hi = lo
        while hi < n_p and frame[hi] == frame[lo]:
            hi += 1
        # Each fitted tone once (a rotation re-anchored every 64 samples), then each
        # peak's signal less the others' tones, subtracted in peak order.
        tone = np.empty((hi - lo, n_det, n), np.complex128)
        for q in range(lo, hi):
            for c in range(n_det):
                rot = complex(math.cos(w[q, c] * ts), math.sin(w[q, c] * ts))
                for blk in range(0, n, 64):
                    ph = w[q, c] * (t0 + blk * ts)
                    z = coeff[q, c] * complex(math.cos(ph), math.sin(ph))
                    for i in range(blk, min(blk + 64, n)):
                        tone[q - lo, c, i] = z
                        z *= rot
        for p in range(lo, hi):
            for c in range(n_det):
                for i in range(n):
                    acc[i] = x[frame[p], det[c], i]
                for q in range(lo, hi):
                    if q != p:
                        for i in range(n):
                            acc[i] -= tone[q - lo, c, i]
                for i in range(n):
                    out[p, c, i] = acc[i]
        lo = hi
    return out


@njit(cache=True)
def _tone_projections(xs: np.ndarray, chans: np.ndarray, w: np.ndarray, t0: float,
                      ts: float) -> np.ndarray:
    """rhs[f, k, c] = sum_n exp(-j w[f, k] t_n) xs[f, chans[c], n]: (F, K, C) complex128.

    The rotation exp(-j w t_n), re-anchored every 64 samples, is shared by the channels.
    """
    n_f, n_k = w.shape
    n = xs.shape[2]
    n_c = chans.size
    rhs = np.zeros((n_f, n_k, n_c), np.complex128)
    zs = np.empty(n, np.complex128)
    for fr in range(n_f):
        for k in range(n_k):
            rot = complex(math.cos(w[fr, k] * ts), -math.sin(w[fr, k] * ts))
            z = 1.0 + 0j
            for i in range(n):
                if i % 64 == 0:
                    ph = w[fr, k] * (t0 + i * ts)
                    z = complex(math.cos(ph), -math.sin(ph))
                zs[i] = z
                z *= rot
            for c in range(n_c):
                acc = 0j
                for i in range(n):
                    acc += zs[i] * complex(xs[fr, chans[c], i])
                rhs[fr, k, c] = acc
    return rhs


@njit(cache=True)
def _joint_amplitudes(
    x: np.ndarray, frame: np.ndarray, doppler_hz: np.ndarray, scale: np.ndarray,
    tau: np.ndarray, group_of_channel: np.ndarray, group_scale: np.ndarray, t0: float,
    ts: float,
) -> tuple:
    """Joint least-squares amplitudes of each frame's peaks, per basis group, compensated.

    For the K peaks of a frame and the channels of one basis group (Doppler
    scale s): the Gram matrix of the tones exp(j 2 pi f_k s t) over the record
    is the Dirichlet kernel of their frequency differences, the right-hand side
    their projections on the data; the solution, rotated back by the time
    multiplexing's Doppler phase 2 pi f_k s_j tau_j, is the amplitude at t = 0.
    Returns (values (P, n_ch) complex128, noise variance (P,)).
    """
    n_p = frame.size
    n_ch = scale.size
    n = x.shape[2]
    values = np.zeros((n_p, n_ch), np.complex128)
    var = np.zeros(n_p)
    lo = 0
    while lo < n_p:
        hi = lo
        while hi < n_p and frame[hi] == frame[lo]:
            hi += 1
        k_n = hi - lo
        xs = x[frame[lo]:frame[lo] + 1]
        for g in range(group_scale.size):
            chans = np.flatnonzero(group_of_channel == g)
            fj = np.empty((1, k_n))
            for k in range(k_n):
                fj[0, k] = doppler_hz[lo + k] * group_scale[g]
            rhs = _tone_projections(xs, chans, 2.0 * math.pi * fj, t0, ts)[0]
            gram = np.empty((k_n, k_n))
            for k in range(k_n):
                for m in range(k_n):
                    if k == m:
                        gram[k, m] = n
                    else:
                        half = math.pi * (fj[0, m] - fj[0, k]) * ts
                        sh = math.sin(half)
                        gram[k, m] = n if abs(sh) < 1e-12 else math.sin(n * half) / sh
            inv = np.linalg.inv(gram)
            for k in range(k_n):
                for c in range(chans.size):
                    acc = 0j
                    for m in range(k_n):
                        acc += inv[k, m] * rhs[m, c]
                    j = chans[c]
                    ph = -2.0 * math.pi * doppler_hz[lo + k] * scale[j] * tau[j]
                    values[lo + k, j] = acc * complex(math.cos(ph), math.sin(ph))
                var[lo + k] += inv[k, k] * (chans.size / n_ch)
        lo = hi
    return values, var


@njit(cache=True)
def _dedupe(frame: np.ndarray, f: np.ndarray, power: np.ndarray, tol_hz: float) -> np.ndarray:
    """Keep-mask dropping a peak that converged to within ``tol_hz`` of a stronger one."""
    keep = np.ones(frame.size, dtype=np.bool_)
    if frame.size < 2:
        return keep
    # By frame, then Doppler, ties in index order (insertion sort: a few peaks a frame).
    order = np.arange(frame.size)
    for i in range(1, frame.size):
        j, v = i, order[i]
        while j > 0 and (frame[order[j - 1]] > frame[v] or (
                frame[order[j - 1]] == frame[v] and f[order[j - 1]] > f[v])):
            order[j] = order[j - 1]
            j -= 1
        order[j] = v
    for i in range(order.size - 1):  # rare: only near-coincident maxima
        a, b = order[i], order[i + 1]
        if frame[a] == frame[b] and abs(f[b] - f[a]) < tol_hz:
            keep[a if power[a] < power[b] else b] = False
    return keep


def cw_interference(
    plan: ChannelPlan,
    interferers: Sequence[Interferer],
    link: LinkBudget,
    fov_rad: float,
    n_frames: int,
    rng: np.random.Generator,
    n_rows: int | None = None,
) -> np.ndarray:
    """Other cars' FMCW chirps in a time-multiplexed CW receiver: (frames, rows, N) complex128.

    An interferer's chirp (``radar.Interferer``) that sweeps through a carrier
    crosses it once per ramp, at ``t_c = ramp start + (f_j - f_start) / S``;
    the receiver listens on carrier j only in channel j's dwells, so a crossing
    lands in a sample only if it falls in one of that channel's dwells. The
    dwell's integrate-and-dump sample of the IF chirp ``A exp(j pi S t^2)``
    (the crossing, some 1 / sqrt(S) = 0.26 us long at 1.5e13 Hz/s, well inside
    a 1-2 us dwell) is ``A / (dt sqrt(S))`` with the Fresnel phase pi / 4:
    against the sample noise, of power kT0 F / dt, an impulse of power
    ``P / (kT0 F S dt)``, 47 dB for a typical sensor 30 m ahead. So the model
    is the FMCW one (``radar.interference``, after Brooker 2007) for a victim
    of slope 0 and an integrate-and-dump filter. ``P`` is one-way Friis
    (``Interferer.received_power_w``) through the antenna gain and half the
    system loss; antenna y offsets add the one-way phase ``2 pi f y sin(az) / c``.
    An interferer outside ``fov_rad`` (the beam) is not received; carriers
    outside its sweep are never crossed. Each crossing has its own uniform
    phase; each interferer's timing is drawn afresh per frame, and the number of
    random draws depends only on the settings.
    """
    rows = plan.n_channels if n_rows is None else n_rows
    n = plan.n_samples
    out = np.zeros((n_frames, rows, n), np.complex128)
    ts, dt = plan.sample_period_s, plan.dwell_s
    t_lo = float(plan.sample_times_s[0]) - ts
    t_hi = float(plan.sample_times_s[-1]) + ts
    tau = plan.slot_offsets_s
    noise_w = 10.0 ** ((KT0_DBM_PER_HZ + link.noise_figure_db - 30.0) / 10.0)  # W/Hz
    for itf in interferers:
        k_lo = math.floor((t_lo - itf.chirp_s) / itf.period_s) - 1
        k_hi = math.ceil(t_hi / itf.period_s) + 1
        ramps = np.arange(k_lo, k_hi + 1) * itf.period_s  # (K,) before the random offset
        t0 = rng.random(n_frames) * itf.period_s
        phases = np.exp(2j * np.pi * rng.random((n_frames, plan.n_channels, ramps.size)))
        if abs(itf.azimuth_deg) > math.degrees(fov_rad):
            continue
        az = math.radians(itf.azimuth_deg)
        for j in range(plan.n_channels):
            f = float(plan.carrier_hz[j])
            delay = (f - itf.f_start_hz) / itf.slope_hz_per_s
            if not 0.0 <= delay < itf.chirp_s:
                continue  # the sweep does not cover this carrier
            p = itf.received_power_w(C_MPS / f, link.antenna_gain_dbi, link.system_loss_db / 2.0)
            amp = math.sqrt(p / (noise_w * itf.slope_hz_per_s * dt))
            steer = np.exp(1j * (math.pi / 4.0 + 2.0 * math.pi * f * float(plan.antenna_y_m[j])
                                 * math.sin(az) / C_MPS))
            tc = t0[:, None] + ramps[None, :] + delay  # (frames, K)
            # The sample whose dwell holds the crossing: t_n + tau_j - dt/2 <= t_c < ... + dt/2.
            pos = (tc - tau[j]) / ts + (n - 1) / 2.0
            idx = np.round(pos).astype(int)
            inside = (np.abs(pos - idx) * ts <= dt / 2.0) & (idx >= 0) & (idx < n)
            fr, kk = np.nonzero(inside)
            np.add.at(out, (fr, j, idx[fr, kk]), amp * steer * phases[fr, j, kk])
    return out


def cw_mitigation(method: str) -> MitigationConfig:
    """The interference suppression of a CW receiver (``radar.interference.mitigate``).

    A crossing is one impulse in one channel's sample (``cw_interference``),
    so there is no pulse to cancel and no guard; each channel (carrier and
    antenna) is a row of its own, with its own flags, filled by AR
    interpolation (order 4) from the long clean stretches around it.
    """
    return MitigationConfig(method=method, guard_samples=0, ar_order=4)


def suppress_interference(signals: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """``signals`` (batch, channels, N) with each channel's interference bursts repaired."""
    if config.method == "off":
        return signals
    cleaned, _ = mitigate(signals[:, :, None, :], config)
    return cleaned[:, :, 0, :]
