"""Multi-frequency CW radar (Hitachi, EP 1 253 441): range from phase, same-speed separation.

One antenna; N equally spaced carriers f1 + i df (i < N) transmitted in turn,
dwell ``dt`` each, ``n_samples`` complex samples per carrier and cycle (the
patent's N FFT points; a cycle lasts ``N_freq * n_samples * dt``, the patent's
"2 x N x dt" or "3 x N x dt"). See radar/cw_doppler.py for the timing and the
Doppler chain and radar/same_speed.py for the solvers (PATENT_NOTES §2).

Defaults and what they give (76-77 GHz long-range band):
- f1 = 76.5 GHz, df = 750 kHz: unambiguous range c / (2 df) = 199.9 m, above
  the 150 m ``max_range_m``; targets beyond 199.9 m alias into [0, 199.9) m,
  which is the two-frequency CW radar's physics (with the default link budget
  a 10 dBsm car beyond 200 m is at 12 dB or less, about the detection
  threshold; a large truck there can still come back as a near ghost).
- dt = 2 us (>= the 1 us round trip at 150 m, the patent's [0082]), 512
  samples: with 3 carriers one sample per carrier every 6 us, so the Doppler is
  unambiguous to +-83 kHz (+-163 m/s) and resolved to 326 Hz (0.64 m/s) in a
  3.07 ms cycle; 2 carriers: 2.05 ms.
- Link budget 10 dBm, 20 dBi, 12 dB noise figure in the 1/dt noise bandwidth
  (-105 dBm), 7 dB losses: a 10 dBsm car has a per-carrier detection SNR of
  about 36 dB at 50 m, 17 dB at 150 m and 64 dB at 10 m.
- Detection: summed power over the carriers against the threshold of a 1e-6
  false-alarm probability per Doppler bin and cycle (known noise floor).
- Targets scintillate from cycle to cycle (1 dB RCS, 1 mm scattering-centre
  jitter; radar/cw_doppler.py ``ScattererBatch.scintillate``); set both to 0
  for a steady target.

Detections: range from the phase step between carriers, range rate from the
Doppler, snr_db the per-carrier coherent SNR (the rectangular-window FFT peak
over the noise floor), azimuth NaN. Extras: ``doppler_hz``, ``n_in_peak``
(how many targets the peak held), ``low_confidence`` (the solver fell back).

``mode="adaptive"`` (the patent's FIG. 9): two carriers normally; when a
Doppler peak's amplitude (|S1|) and phase (the f1-f2 phase step, i.e. the
measured range) vary over the last ``variation_window_cycles`` cycles by
``variation_fraction`` (30 %) or more, each relative to its value (a single
target's range moves a few per cent per cycle; two beating targets swing it
by tens of per cent), combined by ``variation_rule``, the next cycle transmits
``n_frequencies`` carriers; it returns to two after ``release_cycles``
consecutive cycles in which no peak held a same-speed pair. The patent's text
reads "amplitude and phase"; the default is "or" because in simulation (a
same-speed pair 5-30 m apart, default scintillation) "or" switches within 1-3
cycles and "and" takes a median of about 5 (some pairs 20 or more), while a
single scintillating target spends about 15 % of cycles in three-carrier mode
with "or" and none with "and"; the cost of a false switch is one 3.1 ms cycle
instead of 2.0 ms. In a batch, slot b of every call is one sensor with its own
state (``observe`` is slot 0); a frame captured with two carriers has zero
rows for the carriers not transmitted. ``reset()`` clears all slots.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
from radar.same_speed import max_targets, separate
from radar.scene import Scene
from radar.validation import bounded, integer, one_of, positive, require_int, validate_fields

_OWNER = "MfcwConfig"


@dataclass(frozen=True, kw_only=True)
class MfcwConfig(CwRadarConfig):
    """Settings of the multi-frequency CW radar (validated; see the module docstring).

    The sampling, link-budget and detection fields are ``CwRadarConfig``'s.
    """

    n_frequencies: int = integer(3, 2, 8)
    frequency_step_hz: float = bounded(750e3, 1e3, 1e8)
    fov_deg: float = bounded(10.0, 0.0, 90.0, lo_open=True)
    max_targets_per_peak: int | None = None
    mode: str = one_of("fixed", ("fixed", "adaptive"))
    variation_fraction: float = bounded(0.3, 0.0, 1.0, lo_open=True)
    variation_rule: str = one_of("or", ("and", "or"))
    variation_window_cycles: int = integer(3, 2, 50)
    release_cycles: int = integer(2, 1, 1000)
    doppler_gate_mps: float = positive(1.5)

    def __post_init__(self) -> None:
        o = _OWNER
        validate_fields(self)
        limit = max_targets(self.n_frequencies)
        k = limit if self.max_targets_per_peak is None else self.max_targets_per_peak
        require_int(o, "max_targets_per_peak", k, 1, limit)
        if self.mode == "adaptive" and self.n_frequencies < 3:
            raise ValueError(
                f"{o}.n_frequencies must be >= 3 in adaptive mode (it is the count switched "
                f"to when a same-speed pair appears), got {self.n_frequencies!r}"
            )
        if self.unambiguous_range_m < self.max_range_m:
            raise ValueError(
                f"{o}.frequency_step_hz = {self.frequency_step_hz:g} gives an unambiguous range "
                f"c/(2 df) = {self.unambiguous_range_m:.1f} m below max_range_m = "
                f"{self.max_range_m:g}; use df <= {C_MPS / (2 * self.max_range_m):.0f} Hz"
            )
        round_trip = 2.0 * self.max_range_m / C_MPS
        if self.dwell_s < round_trip:
            raise ValueError(
                f"{o}.dwell_s = {self.dwell_s:g} is shorter than the round trip to max_range_m "
                f"({round_trip:.3g} s); the dwell must cover it (patent [0082])"
            )
        if self.max_unambiguous_speed_mps < self.max_speed_mps:
            raise ValueError(
                f"{o}.dwell_s = {self.dwell_s:g} with {self.n_frequencies} carriers gives an "
                f"unambiguous speed of +-{self.max_unambiguous_speed_mps:.1f} m/s, below "
                f"max_speed_mps = {self.max_speed_mps:g}; shorten the dwell"
            )

    @property
    def carriers_hz(self) -> np.ndarray:
        return self.carrier_hz + self.frequency_step_hz * np.arange(self.n_frequencies)

    @property
    def unambiguous_range_m(self) -> float:
        return C_MPS / (2.0 * self.frequency_step_hz)

    @property
    def max_unambiguous_speed_mps(self) -> float:
        """Speed at the edge of the Doppler band with all carriers in use."""
        f_top = self.carrier_hz + (self.n_frequencies - 1) * self.frequency_step_hz
        return C_MPS / (4.0 * f_top * self.n_frequencies * self.dwell_s)

    def speed_resolution_mps(self, n_active: int | None = None) -> float:
        m = self.n_frequencies if n_active is None else n_active
        return C_MPS / (2.0 * self.carrier_hz * m * self.n_samples * self.dwell_s)

    def cycle_time_s(self, n_active: int | None = None) -> float:
        m = self.n_frequencies if n_active is None else n_active
        return m * self.n_samples * self.dwell_s

    @property
    def max_targets_per_peak_used(self) -> int:
        """The cap on targets per Doppler peak: the setting, else floor(2N/3)."""
        if self.max_targets_per_peak is None:
            return max_targets(self.n_frequencies)
        return int(self.max_targets_per_peak)


@dataclass
class _Slot:
    """Adaptive-mode state of one sensor (batch slot)."""

    n_active: int = 2
    doppler_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    amplitude: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))  # (peaks, window)
    phase_step: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))
    pair_free_cycles: int = 0


class MfcwRadar(RadarFrontEnd):
    """N-frequency CW radar: range, range rate and snr per target; no azimuth."""

    signal_ndim = 2

    def __init__(self, config: MfcwConfig | None = None,
                 faults: RadarFaults | None = None) -> None:
        cfg = MfcwConfig() if config is None else config
        if not isinstance(cfg, MfcwConfig):
            raise ValueError(f"config must be an MfcwConfig, got {type(cfg).__name__}")
        self.config = cfg
        self._mitigation = cw_mitigation(cfg.interference_mitigation)
        self._init_faults(faults)
        self._processors: dict[int, DopplerProcessor] = {}
        self._slots: list[_Slot] = []

    # -- modes and timing ------------------------------------------------
    @property
    def adaptive(self) -> bool:
        return self.config.mode == "adaptive"

    def _initial_n(self) -> int:
        return 2 if self.adaptive else self.config.n_frequencies

    @property
    def current_n_frequencies(self) -> int:
        """Carriers the next cycle transmits (batch slot 0)."""
        return self._slots[0].n_active if self._slots else self._initial_n()

    def slot_n_frequencies(self, n_slots: int) -> np.ndarray:
        """Carriers the next cycle of each of the first ``n_slots`` slots transmits."""
        return np.array(
            [self._slots[b].n_active if b < len(self._slots) else self._initial_n()
             for b in range(n_slots)],
            dtype=int,
        )

    @property
    def cycle_time_s(self) -> float:
        """Air time of the next cycle (slot 0): n_active x n_samples x dwell."""
        return self.config.cycle_time_s(self.current_n_frequencies)

    @property
    def half_field_of_view_rad(self) -> float:
        return math.radians(self.config.fov_deg)

    def reset(self) -> None:
        super().reset()
        self._slots = []

    @property
    def sample_noise_power(self) -> float:
        """The samples are in units of the receiver noise rms (``radar.cw_doppler``)."""
        return 1.0

    def measurement_noise(self) -> MeasurementNoise:
        """Range-only detections: range from the carriers' phase step, rate from the Doppler.

        Measured with the defaults on a 1.8 m, 10 dBsm car (60 cycles per
        range): range RMS 0.04 m at 15 m, 0.2 m at 30 m, 0.9 m at 60 m, 1.7 m
        at 100 m (the car's scatterers interfere: worse than a point target's
        0.03 / 0.1 / 0.4 / 1.1 m); range rate RMS 0.01-0.04 m/s. The rate floor
        is set to 0.05 m/s, above the measured figure, for the constant-velocity
        model's mismatch when a target brakes.

        What a radar without angle can honestly support: it cannot tell its own
        lane from the next one, nor a car ahead from oncoming traffic in the
        next lane: the beam (``fov_deg``, a half angle: 10 deg) spans +-5.3 m
        at 30 m and +-17.6 m at 100 m, so the next lanes' cars are in it beyond
        about 10-20 m and nothing in a detection says which lane.
        Its tracks are range-only (``Tracks.has_azimuth`` False), and
        ``env.observation`` marks their angle invalid and states in the angle
        fields only the bound the beam sets (|y| <= R sin(beam)), so the rules'
        in-path tests hold only where the whole beam is inside the path. A brake
        decision on them is honest as a warning or as a brake close in (within
        6.9 m for a 1.2 m path half-width and this 10 deg beam) but not as a
        full brake from afar: an in-path test needs an angle this radar does not
        measure.
        """
        return MeasurementNoise(range_sigma_m=0.05, range_sigma_at_100m_m=1.7,
                                range_rate_sigma_mps=0.05, azimuth_sigma_deg=None,
                                extent_sigma_m=0.0, half_field_of_view_deg=self.config.fov_deg)

    def expected_snr_db(self, range_m, rcs_dbsm) -> np.ndarray:
        """Per-carrier coherent SNR (dB) the radar equation predicts for a point target."""
        link = self.config.link
        per_sample = link.snr_per_sample_db(
            range_m, 10.0 ** (np.asarray(rcs_dbsm, float) / 10.0), self.config.carrier_hz
        )
        return per_sample + 10.0 * math.log10(self.config.n_samples)

    def plan(self, n_active: int) -> ChannelPlan:
        cfg = self.config
        return ChannelPlan(cfg.carriers_hz[:n_active], np.zeros(n_active), cfg.dwell_s,
                           cfg.n_samples)

    def _processor(self, n_active: int) -> DopplerProcessor:
        if n_active not in self._processors:
            self._processors[n_active] = DopplerProcessor(
                self.plan(n_active), np.arange(n_active), self.config.false_alarm_probability
            )
        return self._processors[n_active]

    # -- synthesis -------------------------------------------------------
    def _synthesize_batch(self, scenes: Sequence[Scene], rng: np.random.Generator) -> np.ndarray:
        cfg = self.config
        scat = ScattererBatch.from_scenes(scenes, math.radians(cfg.fov_deg))
        scat = scat.scintillate(rng, cfg.rcs_fluctuation_db, cfg.scatterer_jitter_m)
        modes = self.slot_n_frequencies(len(scenes))
        if np.all(modes == modes[0]):  # one carrier count (always in fixed mode)
            return synthesize_frames(scat, self._processor(int(modes[0])).plan, cfg.link, rng,
                                     n_rows=cfg.n_frequencies)
        out = np.zeros((len(scenes), cfg.n_frequencies, cfg.n_samples), dtype=np.complex64)
        for m in np.unique(modes):
            idx = np.nonzero(modes == m)[0]
            sub = scat.select(idx)
            out[idx] = synthesize_frames(sub, self._processor(int(m)).plan, cfg.link, rng,
                                         n_rows=cfg.n_frequencies)
        return out

    def _interference(self, n_frames: int, rng: np.random.Generator) -> np.ndarray:
        """Other cars' FMCW chirps crossing the carriers (``radar.cw_doppler.cw_interference``)."""
        cfg = self.config
        modes = self.slot_n_frequencies(n_frames)
        out = np.zeros((n_frames, cfg.n_frequencies, cfg.n_samples), np.complex128)
        for m in np.unique(modes):
            idx = np.nonzero(modes == m)[0]
            out[idx] = cw_interference(self.plan(int(m)), self.faults.interferers, cfg.link,
                                       math.radians(cfg.fov_deg), idx.size, rng,
                                       n_rows=cfg.n_frequencies)
        return out

    # -- processing ------------------------------------------------------
    def _active_rows(self, signals: np.ndarray) -> np.ndarray:
        cfg = self.config
        if signals.shape[1:] != (cfg.n_frequencies, cfg.n_samples):
            raise ValueError(
                f"signal frames must have shape ({cfg.n_frequencies}, {cfg.n_samples}) "
                f"(carriers, samples), got {signals.shape[1:]}"
            )
        if not self.adaptive:
            return np.full(signals.shape[0], cfg.n_frequencies)
        live = np.any(signals != 0, axis=2)  # (B, rows)
        n_active = live.sum(axis=1)
        leading = np.array([bool(np.all(row[:k])) for row, k in zip(live, n_active, strict=True)])
        if not np.all(leading & ((n_active == 2) | (n_active == cfg.n_frequencies))):
            raise ValueError(
                "adaptive MFCW frames must hold 2 or n_frequencies leading transmitted rows "
                "(the rest zero)"
            )
        return n_active

    def _process_batch(self, signals: np.ndarray, return_intermediate: bool):
        n_batch = signals.shape[0]
        n_active = self._active_rows(signals)
        signals = suppress_interference(signals, self._mitigation)
        per_frame: list[dict[str, Any]] = [dict() for _ in range(n_batch)]
        dets: list[Detections] = [Detections.empty()] * n_batch
        keep_info = self.adaptive or return_intermediate
        groups = np.unique(n_active)
        for m in groups:
            if groups.size == 1 and m == signals.shape[1]:  # every frame, every row
                idx, x = range(n_batch), signals
            else:
                idx = np.nonzero(n_active == m)[0]
                x = signals[idx, :m]
            self._process_group(x, int(m), idx, dets, per_frame if keep_info else None)
        if self.adaptive:
            self._update_slots(n_batch, n_active, per_frame)
        if return_intermediate:
            return dets, per_frame
        return dets

    def _process_group(self, x, m, idx, dets, per_frame) -> None:
        cfg = self.config
        proc = self._processor(m)
        peaks, stat = proc.process(x)
        sep = separate(
            peaks.values, peaks.value_var, cfg.max_targets_per_peak_used,
            cfg.model_order_false_alarm, cfg.min_component_snr_db,
        )
        k_max = sep.psi.shape[1]
        use = np.arange(k_max)[None, :] < sep.n_targets[:, None]
        rng_m = C_MPS * sep.psi / (4.0 * np.pi * cfg.frequency_step_hz)
        rate = -peaks.doppler_hz * C_MPS / (2.0 * proc.reference_hz)
        snr = 10.0 * np.log10(np.maximum(np.abs(sep.amp) ** 2, 1e-30)
                              / peaks.value_var[:, None])
        keep = use & (rng_m <= cfg.max_range_m)
        p_idx, k_idx = np.nonzero(keep)
        frame = peaks.frame[p_idx]
        cols = dict(
            range_m=rng_m[p_idx, k_idx],
            range_rate_mps=rate[p_idx],
            snr_db=snr[p_idx, k_idx],
            doppler_hz=peaks.doppler_hz[p_idx],
            n_in_peak=sep.n_targets[p_idx].astype(float),
            low_confidence=sep.low_confidence[p_idx].astype(float),
        )
        for local, b in enumerate(idx):
            sel = frame == local
            dets[b] = Detections(
                cols["range_m"][sel],
                cols["range_rate_mps"][sel],
                np.full(int(sel.sum()), np.nan),
                cols["snr_db"][sel],
                {k: cols[k][sel] for k in ("doppler_hz", "n_in_peak", "low_confidence")},
            )
            if per_frame is None:
                continue
            psel = peaks.frame == local
            per_frame[b] = dict(
                n_frequencies=m,
                spectrum=stat[local],
                threshold=proc.threshold,
                doppler_hz=peaks.doppler_hz[psel],
                values=peaks.values[psel],
                value_var=peaks.value_var[psel],
                n_in_peak=sep.n_targets[psel],
                low_confidence=sep.low_confidence[psel],
            )

    # -- adaptive state --------------------------------------------------
    def _update_slots(self, n_batch: int, n_active: np.ndarray, per_frame) -> None:
        cfg = self.config
        while len(self._slots) < n_batch:
            self._slots.append(_Slot())
        for b in range(n_batch):
            slot, info, m = self._slots[b], per_frame[b], int(n_active[b])
            values = info["values"]
            fd = info["doppler_hz"]
            amp = np.abs(values[:, 0])
            step = np.mod(np.angle(values[:, 0] * np.conj(values[:, 1])), 2.0 * np.pi)
            amp_hist, step_hist = self._extend_history(slot, fd, amp, step)
            if m == 2:
                if self._beating(amp_hist, step_hist):
                    slot.n_active = cfg.n_frequencies
                    slot.pair_free_cycles = 0
                else:
                    slot.n_active = 2
            else:
                if np.any(info["n_in_peak"] >= 2):
                    slot.pair_free_cycles = 0
                else:
                    slot.pair_free_cycles += 1
                slot.n_active = (2 if slot.pair_free_cycles >= cfg.release_cycles
                                 else cfg.n_frequencies)
            slot.doppler_hz, slot.amplitude, slot.phase_step = fd, amp_hist, step_hist

    def _extend_history(self, slot: _Slot, fd, amp, step):
        """Each peak's amplitude and phase step over the last cycles (NaN where unseen).

        A peak continues the history of the last cycle's peak nearest in
        Doppler, within ``doppler_gate_mps``.
        """
        cfg = self.config
        window = cfg.variation_window_cycles
        amp_hist = np.full((fd.size, window), np.nan)
        step_hist = np.full((fd.size, window), np.nan)
        amp_hist[:, -1], step_hist[:, -1] = amp, step
        if fd.size and slot.doppler_hz.size:
            gate_hz = 2.0 * cfg.doppler_gate_mps * cfg.carrier_hz / C_MPS
            dist = np.abs(fd[:, None] - slot.doppler_hz[None, :])
            nearest = np.argmin(dist, axis=1)
            matched = dist[np.arange(fd.size), nearest] <= gate_hz
            old_a = slot.amplitude[nearest][:, 1:]
            old_s = slot.phase_step[nearest][:, 1:]
            width = min(window - 1, old_a.shape[1])
            if width > 0:
                amp_hist[matched, -1 - width:-1] = old_a[matched, -width:]
                step_hist[matched, -1 - width:-1] = old_s[matched, -width:]
        return amp_hist, step_hist

    def _beating(self, amp_hist: np.ndarray, step_hist: np.ndarray) -> bool:
        """A Doppler peak whose amplitude and/or phase step varied by the set fraction.

        Over the window, amplitude variation = (max - min) / max; phase-step
        variation = spread of the step (unwrapped about the latest value) over
        the latest step, i.e. the relative change of the measured range.
        """
        cfg = self.config
        seen = np.sum(np.isfinite(amp_hist), axis=1) >= 2
        if not np.any(seen):
            return False
        a, ph = amp_hist[seen], step_hist[seen]
        top = np.nanmax(a, axis=1)
        amp_var = (top - np.nanmin(a, axis=1)) / np.maximum(top, 1e-30)
        latest = ph[:, -1]
        dev = np.angle(np.exp(1j * (ph - latest[:, None])))
        phase_var = (np.nanmax(dev, axis=1) - np.nanmin(dev, axis=1)) / np.maximum(latest, 1e-3)
        big_a = amp_var >= cfg.variation_fraction
        big_p = phase_var >= cfg.variation_fraction
        vary = (big_a & big_p) if cfg.variation_rule == "and" else (big_a | big_p)
        return bool(np.any(vary))


register_radar("mfcw",
               lambda faults=None, **kw: MfcwRadar(MfcwConfig(**kw), faults=faults))
