"""Dual-antenna two-frequency azimuth radar (Nissan, US 4,110,754), with MFCW ranging.

Two antennas on the bumper at y = -l (antenna 1, right) and y = +l (antenna 2,
left), each transmitting and receiving its own bursts, antenna 1's burst then
antenna 2's, one dwell per carrier. A burst holds two groups of equally spaced
carriers (step df, the multi-frequency CW idea of radar/mfcw.py):

- range group f1 + j df, j < M (M = ``n_range_frequencies``): range
  unambiguous to c / (2 df), and with M >= 3 the separation of same-speed
  targets per antenna (radar/same_speed.py);
- azimuth group f2 + j df, j < M - 1, with f2 = f1 + ``azimuth_step_hz``: the
  patent's large step. Knowing each target's range step from the range group,
  the M - 1 values determine each target's phase at f2.

Per antenna i the phase between the groups is dphi_i = 4 pi F R_i / c (mod 2
pi) with F the step between the group centres (f2 - f1 - df/2 for the FFT
detector; f2 - f1 for the counter, which reads the f1 and f2 channels). With
antenna 1 on the right, R1 - R2 = 2 l sin(theta), so (PATENT_NOTES §1)::

    theta = arcsin(c wrap(dphi_1 - dphi_2) / (8 pi l F)),  wrap into (-pi, pi]

signed, positive left (the patent's small-angle form without the arcsin).
Unambiguous while 8 pi l F sin(theta) / c < pi, i.e. sin(theta) < c / (8 l F).

Targets scintillate per cycle as in radar/mfcw.py (1 dB, 1 mm; the jitter is
common to both antennas, so the azimuth is unaffected).

Defaults: f1 = 76.1 GHz, f2 = 76.9 GHz (F = 0.8 GHz, inside 76-77 GHz),
df = 750 kHz (range unambiguous to 199.9 m), l = 0.15 m (antennas 0.30 m
apart), M = 3 (carriers 76.1 GHz + 0, 0.75, 1.5 MHz and 76.9 GHz + 0, 0.75 MHz
per antenna, ten slots per sample period): unambiguous angle arcsin(0.3125) =
18.2 deg, field of view +-15 deg (flat beam inside, nothing outside). Dwell
1.2 us (>= the 1.0 us round trip at 150 m), 512 samples: a sample every 12 us,
Doppler unambiguous to +-41.7 kHz (+-81 m/s), resolved to 163 Hz (0.32 m/s),
6.1 ms per cycle. A field of view, step or spacing beyond the unambiguous
angle, a range step too coarse for ``max_range_m`` or a dwell too long for
``max_speed_mps`` is a ValueError naming the field.

``phase_detector="counter"`` emulates the patent's phase detector (claim 6):
each Doppler signal (band-limited around its peak, the sample-and-hold plus
low-pass of the patent) is squared up; a clock of ``counter_clock_hz`` (the
patent's 1 MHz) counts a pulses from a rising zero crossing of one signal to
the next of the other and b pulses back to the first: dphi = 2 pi a / (a + b),
one reading per Doppler period, corrected for the slot offsets and the small
Doppler difference between the carriers and averaged over the record as the
patent's microcomputer would. A reading is quantised to 2 pi |fd| / f_clock.
The counter measures one tone per signal: peaks holding several same-speed
targets use the FFT-domain separation, and a peak without a complete Doppler
period inside the middle 80 % of the record (|range rate| below about 0.7 m/s
with the defaults) falls back to the FFT phase (extras ``counter_valid`` = 0).

Unresolved returns (radar/angle_spread.py): two cars parked at +-3 m at the
same range close at the same speed and share one Doppler bin; per cycle the
phase comparison then gives their power centroid, in the ego's lane, in about
a third of the cycles, and nothing in one cycle's four (antenna, carrier
group) values tells that from one car there. Over cycles it shows: the pair's
indicated angle keeps being thrown far out by the fades of their sum, one
car's stays on it. ``angle_spread_check`` (default on) follows each return
over cycles and reports its azimuth only while a sequential test on those
deviations says one object (``angle_*`` settings, ``cycle_interval_s`` the
cycle repetition interval used to predict a return's range); otherwise the
azimuth is NaN (range and range rate still reported) with extras
``angle_resolved`` 0 and ``angle_spread_m`` the recent offsets' robust spread.
A new return's angle comes 7-16 cycles after its first detection. The radar
then keeps state per sensor (batch slot); ``reset`` clears it. Off, every
cycle's phase-comparison angle is reported (the estimator itself).

Each antenna is processed on its own (detection, Doppler, amplitudes) and the
peaks are paired by Doppler: near the radar the two antennas see different
range rates (d(R1 - R2)/dt = 2 l cos(theta) dtheta/dt, 1 m/s for a target
at 3 m crossing at 60 m/s), so their Doppler peaks need not coincide. The
range rate reported is the mean of the two.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import convolve1d
from scipy.signal import windows

from radar.angle_spread import AngleSpreadMonitor, SpreadSettings
from radar.base import MeasurementNoise, RadarFrontEnd
from radar.constants import C_MPS
from radar.cw_config import CwRadarConfig
from radar.cw_doppler import (
    ChannelPlan,
    DopplerProcessor,
    ScattererBatch,
    cw_interference,
    cw_mitigation,
    suppress_interference,
    synthesize_frames,
)
from radar.detections import Detections
from radar.faults import RadarFaults
from radar.registry import register_radar
from radar.same_speed import amplitudes_given_poles, max_targets, separate
from radar.scene import Scene
from radar.validation import bounded, integer, one_of, positive, require_range, validate_fields

_OWNER = "DualAntennaConfig"


@dataclass(frozen=True, kw_only=True)
class DualAntennaConfig(CwRadarConfig):
    """Settings of the dual-antenna azimuth radar (validated; see the module docstring).

    The sampling, link-budget and detection fields are ``CwRadarConfig``'s.
    """

    carrier_hz: float = bounded(76.1e9, 1e9, 300e9)
    dwell_s: float = positive(1.2e-6)
    azimuth_step_hz: float = 0.8e9
    range_step_hz: float = bounded(750e3, 1e3, 1e8)
    n_range_frequencies: int = integer(3, 2, 6)
    antenna_half_spacing_m: float = bounded(0.15, 0.0, 2.0, lo_open=True)
    fov_deg: float = bounded(15.0, 0.0, 90.0, lo_open=True, hi_open=True)
    phase_detector: str = one_of("fft", ("fft", "counter"))
    counter_clock_hz: float = bounded(1e6, 1e3, 1e11)
    angle_spread_check: bool = one_of(True, (True, False))
    angle_window_cycles: int = integer(8, 2, 100)
    angle_reference_spread_m: float = bounded(0.5, 0.0, 10.0, lo_open=True)
    angle_deviation_edges_m: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0, 3.0)
    angle_deviation_llr: tuple[float, ...] = (-1.3, -0.85, -0.05, 0.35, 1.3, 2.0)
    angle_llr_start: float = 3.0
    angle_llr_report: float = bounded(-1.5, -100.0, 100.0)
    angle_llr_floor: float = -3.0
    angle_llr_max: float = 8.0
    cycle_interval_s: float = bounded(0.05, 0.0, 10.0, lo_open=True)
    angle_range_gate_m: float = positive(2.0)
    angle_rate_gate_mps: float = positive(1.5)

    def __post_init__(self) -> None:
        o = _OWNER
        validate_fields(self)
        # Bounds that depend on other fields.
        require_range(o, "azimuth_step_hz", self.azimuth_step_hz, 0.0, 0.1 * self.carrier_hz,
                      lo_open=True)
        edges = tuple(self.angle_deviation_edges_m)
        llrs = tuple(self.angle_deviation_llr)
        if (len(edges) < 1 or len(llrs) != len(edges) + 1
                or not all(math.isfinite(v) for v in edges + llrs)
                or any(b <= a for a, b in zip(edges, edges[1:], strict=False)) or edges[0] <= 0):
            raise ValueError(
                f"{o}.angle_deviation_edges_m = {edges!r} must be increasing positive finite "
                f"metres and angle_deviation_llr = {llrs!r} finite, one value more than edges"
            )
        require_range(o, "angle_llr_floor", self.angle_llr_floor, -100.0, self.angle_llr_report)
        require_range(o, "angle_llr_start", self.angle_llr_start, self.angle_llr_floor, 100.0)
        require_range(o, "angle_llr_max", self.angle_llr_max, self.angle_llr_start, 100.0)
        group_span = (self.n_range_frequencies - 1) * self.range_step_hz
        if self.azimuth_step_hz <= 2.0 * group_span:
            raise ValueError(
                f"{o}.azimuth_step_hz = {self.azimuth_step_hz:g} must exceed twice the range "
                f"group's span ({group_span:g} Hz) so that the azimuth step is the large one"
            )
        sin_u = self.unambiguous_sin_azimuth
        if math.sin(math.radians(self.fov_deg)) >= sin_u:
            raise ValueError(
                f"{o}.fov_deg = {self.fov_deg:g} reaches past the unambiguous azimuth "
                f"{self.unambiguous_azimuth_deg:.2f} deg = arcsin(c / (8 l (f2 - f1))) set by "
                f"azimuth_step_hz = {self.azimuth_step_hz:g} and antenna_half_spacing_m = "
                f"{self.antenna_half_spacing_m:g}"
            )
        if self.unambiguous_range_m < self.max_range_m:
            raise ValueError(
                f"{o}.range_step_hz = {self.range_step_hz:g} gives an unambiguous range "
                f"c/(2 df) = {self.unambiguous_range_m:.1f} m below max_range_m = "
                f"{self.max_range_m:g}; use df <= {C_MPS / (2 * self.max_range_m):.0f} Hz"
            )
        round_trip = 2.0 * self.max_range_m / C_MPS
        if self.dwell_s < round_trip:
            raise ValueError(
                f"{o}.dwell_s = {self.dwell_s:g} is shorter than the round trip to max_range_m "
                f"({round_trip:.3g} s)"
            )
        if self.max_unambiguous_speed_mps < self.max_speed_mps:
            raise ValueError(
                f"{o}.dwell_s = {self.dwell_s:g} over {self.n_channels} slots gives an "
                f"unambiguous speed of +-{self.max_unambiguous_speed_mps:.1f} m/s, below "
                f"max_speed_mps = {self.max_speed_mps:g}; shorten the dwell"
            )

    # -- derived quantities ---------------------------------------------
    @property
    def n_azimuth_frequencies(self) -> int:
        return self.n_range_frequencies - 1

    @property
    def n_per_antenna(self) -> int:
        return self.n_range_frequencies + self.n_azimuth_frequencies

    @property
    def n_channels(self) -> int:
        return 2 * self.n_per_antenna

    @property
    def antenna_carriers_hz(self) -> np.ndarray:
        """One antenna's burst: the range group then the azimuth group."""
        df = self.range_step_hz
        rng = self.carrier_hz + df * np.arange(self.n_range_frequencies)
        az = self.carrier_hz + self.azimuth_step_hz + df * np.arange(self.n_azimuth_frequencies)
        return np.concatenate([rng, az])

    @property
    def group_step_hz(self) -> float:
        """Step between the centres of the range and azimuth groups (FFT detector)."""
        return self.azimuth_step_hz - 0.5 * self.range_step_hz

    @property
    def unambiguous_sin_azimuth(self) -> float:
        return C_MPS / (8.0 * self.antenna_half_spacing_m * self.azimuth_step_hz)

    @property
    def unambiguous_azimuth_deg(self) -> float:
        return math.degrees(math.asin(min(1.0, self.unambiguous_sin_azimuth)))

    @property
    def unambiguous_range_m(self) -> float:
        return C_MPS / (2.0 * self.range_step_hz)

    @property
    def max_unambiguous_speed_mps(self) -> float:
        f_top = float(self.antenna_carriers_hz.max())
        return C_MPS / (4.0 * f_top * self.n_channels * self.dwell_s)

    @property
    def speed_resolution_mps(self) -> float:
        return C_MPS / (2.0 * self.carrier_hz * self.n_channels * self.n_samples * self.dwell_s)

    @property
    def cycle_time_s(self) -> float:
        return self.n_channels * self.n_samples * self.dwell_s


class DualAntennaRadar(RadarFrontEnd):
    """Range, range rate and signed azimuth from two antennas and two carrier groups."""

    signal_ndim = 2

    def __init__(self, config: DualAntennaConfig | None = None,
                 faults: RadarFaults | None = None) -> None:
        cfg = DualAntennaConfig() if config is None else config
        if not isinstance(cfg, DualAntennaConfig):
            raise ValueError(f"config must be a DualAntennaConfig, got {type(cfg).__name__}")
        self.config = cfg
        self._mitigation = cw_mitigation(cfg.interference_mitigation)
        self._init_faults(faults)
        n_per, m = cfg.n_per_antenna, cfg.n_range_frequencies
        l_half = cfg.antenna_half_spacing_m
        carriers = np.tile(cfg.antenna_carriers_hz, 2)
        antenna_y = np.repeat([-l_half, l_half], n_per)
        self.plan = ChannelPlan(carriers, antenna_y, cfg.dwell_s, cfg.n_samples)
        # Each antenna is processed on its own: near the radar the two antennas
        # see different Doppler (R1 - R2 = 2 l sin(theta) changes as theta does).
        self.antenna_channels = [np.arange(n_per), n_per + np.arange(n_per)]
        self.processors = [
            DopplerProcessor(self.plan.subset(ch), np.arange(m), cfg.false_alarm_probability)
            for ch in self.antenna_channels
        ]
        self._spread = AngleSpreadMonitor(SpreadSettings(
            cfg.angle_window_cycles, cfg.angle_reference_spread_m,
            tuple(cfg.angle_deviation_edges_m),
            tuple(cfg.angle_deviation_llr), cfg.angle_llr_start, cfg.angle_llr_floor,
            cfg.angle_llr_report, cfg.angle_llr_max, 3, cfg.cycle_interval_s,
            cfg.angle_range_gate_m, cfg.angle_rate_gate_mps, max_missed_cycles=2))
        self._noise = self.measurement_noise()  # the angle-spread test's range sigmas

    def _azimuth_sigma(self, snr_db: np.ndarray, azimuth_rad: np.ndarray) -> np.ndarray:
        """Noise sigma (rad) of the FFT detector's azimuth at a per-channel SNR: the group
        phases referred to their centres, var(dphi_i) = 1/(2 M snr) + 1/(2 (M-1) snr)."""
        cfg = self.config
        m = cfg.n_range_frequencies
        snr = 10.0 ** (np.asarray(snr_db, float) / 10.0)
        var_dphi = 1.0 / (2 * m * snr) + 1.0 / (2 * (m - 1) * snr)
        scale = 8.0 * math.pi * cfg.antenna_half_spacing_m * cfg.group_step_hz
        return C_MPS * np.sqrt(2.0 * var_dphi) / (scale * np.maximum(np.cos(azimuth_rad), 0.5))

    def reset(self) -> None:
        """Forget the returns followed for the angle-spread test (and the faults' memory)."""
        super().reset()
        self._spread.reset()

    @property
    def cycle_time_s(self) -> float:
        return self.config.cycle_time_s

    @property
    def half_field_of_view_rad(self) -> float:
        return math.radians(self.config.fov_deg)

    @property
    def sample_noise_power(self) -> float:
        """The samples are in units of the receiver noise rms (``radar.cw_doppler``)."""
        return 1.0

    def measurement_noise(self) -> MeasurementNoise:
        """Detections' errors: range from the carriers' phase step, azimuth by phase
        comparison of the two antennas.

        Measured with the defaults on a 1.8 m, 10 dBsm car (60-200 cycles per
        range): range RMS 0.03 m at 15 m, 0.14 m at 30 m, 0.5 m at 60 m, 1.2 m
        at 100 m; range rate RMS <= 0.02 m/s (floor set to 0.05 m/s for the
        constant-velocity model's mismatch); azimuth RMS 0.01 deg at 15 m to
        0.45 deg at 100 m on a point target. A car is many scatterers in one
        Doppler bin: their interference moves the phase-comparison azimuth
        (glint) by 1.3-1.7 m RMS laterally at every range, p95 3 m - far more
        than the angle noise, so the extent sigma is 1.5 m. The lateral bound
        stays 2.5 m (one car's detections must not feed a track from two parked
        cars a lane apart; 3.5 m gave more false activations between parked
        cars). Two antennas cannot resolve two cars in one Doppler bin: such a
        return's angle is withheld (NaN azimuth) by the angle-spread test
        (module docstring), so its track is range-only, bounded by the beam.
        """
        return MeasurementNoise(range_sigma_m=0.03, range_sigma_at_100m_m=1.2,
                                range_rate_sigma_mps=0.05, azimuth_sigma_deg=0.02,
                                azimuth_sigma_at_100m_deg=0.45, extent_sigma_m=1.5,
                                max_lateral_innovation_m=2.5,
                                half_field_of_view_deg=self.config.fov_deg)

    def expected_snr_db(self, range_m, rcs_dbsm) -> np.ndarray:
        """Per-channel coherent SNR (dB) the radar equation predicts for a point target."""
        per_sample = self.config.link.snr_per_sample_db(
            range_m, 10.0 ** (np.asarray(rcs_dbsm, float) / 10.0), self.config.carrier_hz
        )
        return per_sample + 10.0 * math.log10(self.config.n_samples)

    def _synthesize_batch(self, scenes: Sequence[Scene], rng: np.random.Generator) -> np.ndarray:
        cfg = self.config
        scat = ScattererBatch.from_scenes(scenes, math.radians(cfg.fov_deg))
        scat = scat.scintillate(rng, cfg.rcs_fluctuation_db, cfg.scatterer_jitter_m)
        return synthesize_frames(scat, self.plan, cfg.link, rng)

    def _pair_antennas(self, p1, p2) -> tuple[np.ndarray, np.ndarray]:
        """Indices of mutually nearest antenna-1 / antenna-2 peaks (same frame, Doppler gate).

        The gate allows the near-field Doppler split d(R1 - R2)/dt = 2 l
        cos(theta) dtheta/dt, at most 2 l max_speed / R, plus three bins.
        """
        cfg = self.config
        if len(p1) == 0 or len(p2) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        plan = self.processors[0].plan
        span = 4.0 * plan.max_doppler_hz
        k1 = p1.frame * span + p1.doppler_hz
        k2 = p2.frame * span + p2.doppler_hz
        n12, d12 = _nearest(k1, k2)
        n21, _ = _nearest(k2, k1)
        step = np.angle(p1.values[:, 0] * np.conj(p1.values[:, 1]))
        r_est = np.maximum(C_MPS * np.mod(step, 2 * np.pi) / (4 * np.pi * cfg.range_step_hz), 1.0)
        split_mps = 2.0 * cfg.antenna_half_spacing_m * cfg.max_speed_mps / r_est
        gate = 3.0 * plan.doppler_bin_hz + 2.0 * split_mps * cfg.carrier_hz / C_MPS
        mutual = n21[n12] == np.arange(k1.size)
        ok = mutual & (d12 <= np.minimum(gate, 0.5 * span))
        return np.nonzero(ok)[0], n12[ok]

    def _interference(self, n_frames: int, rng: np.random.Generator) -> np.ndarray:
        """Other cars' FMCW chirps crossing the carriers (``radar.cw_doppler.cw_interference``).

        With the defaults (carriers at 76.1 and 76.9 GHz) a typical interferer
        sweeping 76.2-76.8 GHz crosses none of them.
        """
        cfg = self.config
        return cw_interference(self.plan, self.faults.interferers, cfg.link,
                               math.radians(cfg.fov_deg), n_frames, rng)

    def _process_batch(self, signals: np.ndarray, return_intermediate: bool):
        cfg = self.config
        if signals.shape[1:] != (cfg.n_channels, cfg.n_samples):
            raise ValueError(
                f"signal frames must have shape ({cfg.n_channels}, {cfg.n_samples}) "
                f"(channels, samples), got {signals.shape[1:]}"
            )
        signals = suppress_interference(signals, self._mitigation)
        n_batch = signals.shape[0]
        m = cfg.n_range_frequencies
        (p1, stat1), (p2, stat2) = (
            proc.process(signals[:, ch])
            for proc, ch in zip(self.processors, self.antenna_channels, strict=True)
        )
        i1, i2 = self._pair_antennas(p1, p2)
        frame = p1.frame[i1]
        doppler = np.stack([p1.doppler_hz[i1], p2.doppler_hz[i2]], axis=1)  # (P, 2)
        vals = np.stack([p1.values[i1], p2.values[i2]], axis=1)  # (P, 2, n_per)
        var = 0.5 * (p1.value_var[i1] + p2.value_var[i2])
        range_vals, az_vals = vals[:, :, :m], vals[:, :, m:]
        sep = separate(range_vals, var, max_targets(m), cfg.model_order_false_alarm,
                       cfg.min_component_snr_db)
        k_max = sep.psi.shape[1]
        n_peaks = frame.size
        dphi = np.full((n_peaks, 2, k_max), np.nan)
        for k, fit in sep.fits.items():
            sel = sep.n_targets == k
            if np.any(sel):
                dphi[sel, :, :k] = _group_phase_step(fit.psi[sel], fit.amp[sel], az_vals[sel], m)
        psi = sep.psi
        step = np.full(n_peaks, cfg.group_step_hz)
        counter_valid = np.zeros(n_peaks)
        quant = np.full(n_peaks, np.nan)
        if cfg.phase_detector == "counter":
            single = np.nonzero(sep.n_targets == 1)[0]
            out = counter_readings(signals, frame[single], doppler[single], self.plan,
                                   self.processors[0].reference_hz, cfg)
            ok = out["valid"]
            idx = single[ok]
            psi[idx, 0] = out["range_step"][ok]
            dphi[idx, :, 0] = out["azimuth_step"][ok]
            step[idx] = cfg.azimuth_step_hz
            counter_valid[idx] = 1.0
            quant[single] = out["quantization_rad"]
        diff = np.angle(np.exp(1j * (dphi[:, 0] - dphi[:, 1])))  # wrap into (-pi, pi]
        sin_az = C_MPS * diff / (8.0 * np.pi * cfg.antenna_half_spacing_m * step[:, None])
        azimuth = np.arcsin(np.clip(sin_az, -1.0, 1.0))
        rng_m = C_MPS * psi / (4.0 * np.pi * cfg.range_step_hz)
        mean_doppler = doppler.mean(axis=1)
        rate = -mean_doppler * C_MPS / (2.0 * self.processors[0].reference_hz)
        power = np.mean(np.abs(sep.amp) ** 2, axis=1)  # (P, k)
        snr = 10.0 * np.log10(np.maximum(power, 1e-30) / var[:, None])
        use = np.arange(k_max)[None, :] < sep.n_targets[:, None]
        p_idx, k_idx = np.nonzero(use & (rng_m <= cfg.max_range_m))
        det_frame = frame[p_idx]
        extras = dict(
            doppler_hz=mean_doppler[p_idx],
            n_in_peak=sep.n_targets[p_idx].astype(float),
            low_confidence=sep.low_confidence[p_idx].astype(float),
        )
        if cfg.phase_detector == "counter":
            extras["counter_valid"] = counter_valid[p_idx]
            extras["phase_quantization_rad"] = quant[p_idx]
        cols = (rng_m[p_idx, k_idx], rate[p_idx], azimuth[p_idx, k_idx], snr[p_idx, k_idx])
        dets = []
        inter = []
        noise = self._noise if cfg.angle_spread_check else None
        for b in range(n_batch):
            sel = det_frame == b
            r_b, v_b, az_b, snr_b = (c[sel] for c in cols)
            ext_b = {k: v[sel] for k, v in extras.items()}
            if noise is not None:
                sigma_r = np.hypot(noise.range_sigma_m,
                                   noise.range_sigma_at_100m_m * (r_b / 100.0) ** 2)
                resolved, spread = self._spread.update(
                    b, r_b, v_b, az_b, r_b * self._azimuth_sigma(snr_b, az_b), sigma_r)
                ext_b["angle_spread_m"] = spread
                ext_b["angle_resolved"] = resolved.astype(float)
                az_b = np.where(resolved, az_b, np.nan)
            dets.append(Detections(r_b, v_b, az_b, snr_b, ext_b))
            if return_intermediate:
                psel = frame == b
                inter.append(dict(
                    spectrum=np.stack([stat1[b], stat2[b]]),
                    threshold=self.processors[0].threshold,
                    doppler_hz=doppler[psel],
                    values=vals[psel],
                    value_var=var[psel],
                    n_in_peak=sep.n_targets[psel],
                    phase_step=dphi[psel],
                ))
        return (dets, inter) if return_intermediate else dets


def _group_phase_step(psi, amp, az_vals, m) -> np.ndarray:
    """Per antenna and tone, the phase from the range group's centre to the azimuth group's.

    psi, amp: (P, 2, k) per-antenna tones of the range group (amp at j = 0);
    az_vals: (P, 2, m - 1) the azimuth group's values. Returns (P, 2, k).
    """
    az_amp, _ = amplitudes_given_poles(az_vals, psi)  # tones share the step df
    centre_r = amp * np.exp(-1j * psi * (m - 1) / 2.0)
    centre_a = az_amp * np.exp(-1j * psi * (m - 2) / 2.0)
    return np.mod(np.angle(centre_r * np.conj(centre_a)), 2.0 * np.pi)


def counter_readings(
    signals: np.ndarray,
    frame: np.ndarray,
    doppler_hz: np.ndarray,
    plan: ChannelPlan,
    reference_hz: float,
    cfg: DualAntennaConfig,
) -> dict[str, np.ndarray]:
    """The clock-count phase detector on each peak's Doppler signals.

    ``doppler_hz`` (P, 2) is each antenna's Doppler at ``reference_hz``.
    Returns per peak: range_step (rad, antenna mean of the f1 / f1+df
    reading), azimuth_step (P, 2) (the f1 / f2 reading per antenna),
    quantization_rad (one count, 2 pi |fd| / f_clock) and valid (a full
    Doppler period was seen on every pair).
    """
    n_peaks = frame.size
    n_per, m = cfg.n_per_antenna, cfg.n_range_frequencies
    fd_max = np.abs(np.asarray(doppler_hz, float).reshape(n_peaks, 2)).max(axis=1, initial=0.0)
    out = dict(
        range_step=np.full(n_peaks, np.nan),
        azimuth_step=np.full((n_peaks, 2), np.nan),
        quantization_rad=2.0 * np.pi * fd_max / cfg.counter_clock_hz,
        valid=np.zeros(n_peaks, dtype=bool),
    )
    if n_peaks == 0:
        return out
    n = plan.n_samples
    scale = plan.carrier_hz / reference_hz
    kernel = windows.hann(max(8, n // 8) + 1)[1:-1]
    kernel /= kernel.sum()
    for p in range(n_peaks):
        x = signals[frame[p]].astype(np.complex128)
        readings = {}
        ok = True
        for ant in range(2):
            base = ant * n_per
            pairs = {"range": (base, base + 1), "azimuth": (base, base + m)}
            for name, (ca, cb) in pairs.items():
                value = _count_pair(x, ca, cb, doppler_hz[p, ant], scale, plan, kernel,
                                    cfg.counter_clock_hz)
                ok &= bool(np.isfinite(value))
                readings[(name, ant)] = value
        if not ok:
            continue
        out["range_step"][p] = np.mod(
            np.angle(np.exp(1j * readings[("range", 0)]) + np.exp(1j * readings[("range", 1)])),
            2.0 * np.pi,
        )
        out["azimuth_step"][p] = [readings[("azimuth", 0)], readings[("azimuth", 1)]]
        out["valid"][p] = True
    return out


def _count_pair(x, ca, cb, fd, scale, plan, kernel, clock_hz) -> float:
    """phase(ca) - phase(cb) at t = 0 from clock counts between zero crossings (rad)."""
    t = plan.sample_times_s
    ts = plan.sample_period_s
    n = t.size
    record = n * ts
    omega = {c: 2.0 * np.pi * fd * scale[c] for c in (ca, cb)}
    upsample = int(np.clip(np.ceil(64.0 * abs(fd) * ts), 1, 64))
    t_fine = np.arange(n * upsample) * (ts / upsample) + t[0]
    crossings = {}
    for c in (ca, cb):
        # Sample-and-hold plus low-pass: the envelope around this tone, smoothed.
        env = convolve1d(x[c] * np.exp(-1j * omega[c] * t), kernel, mode="nearest")
        env_f = np.interp(t_fine, t, env.real) + 1j * np.interp(t_fine, t, env.imag)
        wave = np.real(env_f * np.exp(1j * omega[c] * t_fine))
        rising = np.nonzero((wave[:-1] < 0) & (wave[1:] >= 0))[0]
        frac = -wave[rising] / (wave[rising + 1] - wave[rising])
        tc = t_fine[rising] + frac * (ts / upsample)
        keep = np.abs(tc) <= 0.4 * record  # away from the filter's edge transients
        crossings[c] = tc[keep]
    ta, tb = crossings[ca], crossings[cb]
    if ta.size < 2 or tb.size < 1:
        return float("nan")
    t_abs0 = t[0]
    ticks = lambda s: np.floor((s - t_abs0) * clock_hz)  # noqa: E731  clock from record start
    nxt_b = np.searchsorted(tb, ta[:-1], side="right")
    good = nxt_b < tb.size
    good &= np.where(good, tb[np.minimum(nxt_b, tb.size - 1)] < ta[1:], False)
    if not np.any(good):
        return float("nan")
    a_start, a_end = ta[:-1][good], ta[1:][good]
    b_cross = tb[nxt_b[good]]
    a = ticks(b_cross) - ticks(a_start)
    b = ticks(a_end) - ticks(b_cross)
    total = a + b
    valid = total > 0
    if not np.any(valid):
        return float("nan")
    reading = 2.0 * np.pi * a[valid] / total[valid]
    sign = 1.0 if fd >= 0 else -1.0
    # Two carriers' Doppler differ slightly: the reading drifts; refer it to t = 0.
    drift = (abs(omega[ca]) - abs(omega[cb])) * b_cross[valid]
    value = sign * (reading - drift)
    # Undo the slot offsets (the same compensation as the FFT path).
    tau = plan.slot_offsets_s
    value -= omega[ca] * tau[ca] - omega[cb] * tau[cb]
    return float(np.angle(np.mean(np.exp(1j * value))))


def _nearest(keys: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of and distance to the nearest of ``targets`` for each key."""
    order = np.argsort(targets)
    sorted_t = targets[order]
    pos = np.searchsorted(sorted_t, keys)
    lo = np.clip(pos - 1, 0, sorted_t.size - 1)
    hi = np.clip(pos, 0, sorted_t.size - 1)
    d_lo, d_hi = np.abs(keys - sorted_t[lo]), np.abs(keys - sorted_t[hi])
    pick = np.where(d_lo <= d_hi, lo, hi)
    return order[pick], np.minimum(d_lo, d_hi)


register_radar("dual2f",
               lambda faults=None, **kw: DualAntennaRadar(DualAntennaConfig(**kw), faults=faults))
