"""FMCW radar with 8-channel digital beam forming, grouping and up/down pairing (Toyota).

Signal chain (PATENT_NOTES.md section 3), one path for a batch of frames:

1. ``synthesize``: the complex baseband beat signal of a triangular sweep,
   shape (batch, 2 intervals, channels, samples), from geometry and the radar
   equation (slant range from the mount, the elevation beam's two-way gain,
   occlusion, and for extended targets a steady dominant scatterer plus
   scatterers with a fresh random phase each cycle: radar.scene), plus
   complex white noise at the receiver's noise floor.
2. Window (Hann) and FFT per channel (scipy.fft, complex64).
3. DBF: one matrix product with the 41 tapered steering vectors gives the
   beam x beat power map of each interval (its power and floor one compiled
   pass, radar.fmcw_maps), in units of the noise floor of one
   cell (known analytically from the config, see ``noise_cell_power``).
4. Level peaks: local maxima in beat frequency per beam above the
   noise-referenced threshold ``-ln(pfa) x noise power`` (per-cell false-alarm
   probability ``pfa`` for complex Gaussian noise, whose cell power is
   exponentially distributed); peaks that the Hann window's range sidelobes
   of a stronger peak of the same beam explain are dropped.
5. Grouping: peaks of equal beat bin (+- ``group_tolerance_bins``, default 0:
   one echo peaks in the same bin in every beam, and a tolerance would chain
   neighbouring targets of adjacent beats together) in adjacent
   beams (runs in the beam-last map; connected components over the whole
   batch with a tolerance); a run breaks at a beam-profile valley deeper than
   ``group_valley_db`` (separate lobes: two targets, or a strong target's
   sidelobes); typical angle at the highest peak, edge angles where the level
   has fallen ``edge_drop_db``. The sidelobe guard drops groups that a
   stronger group's sidelobe envelope explains, the envelope taken over the
   offsets reachable inside the field of view (not the grating lobe).
6. Refinement per group: maximum-likelihood beat frequency and angle on the
   raw 8 x 128 samples (rectangular weighting, a few Newton steps from the
   interpolated map peak; radar.fmcw_kernels), which is what reaches the Cramer-Rao bound.
7. Splitting: a group wider than ``max_group_width_deg`` (the patent's test),
   or one whose snapshot a single echo does not explain (noise-referenced
   residual test), is split: first the patent's power subtraction of the
   standard distribution, then a coherent two-source least-squares fit on the
   channel snapshot at the peak bin over the group's beams and the lobes a
   valley cut off, because echoes add as fields (radar.fmcw_split,
   radar.two_echo), fitted jointly to the group's snapshot and its
   counterpart's in the other interval (the same two angles, independent
   noise). A weaker second echo beyond the main lobe may be as weak as the
   stronger one's beam pattern there allows. Each echo of a split then gets
   its own beat (beamed with the other echo nulled), and where the two beats
   differ, both beats and angles are refined jointly (RELAX: each echo on the
   samples less the other's estimate), so two targets of one group keep
   their own ranges and rates. Where those two point echoes (a steering
   vector each) leave significantly more unexplained than two beats with free
   spatial signatures (an extended, glinting face is no steering vector, and
   the point model lends it the neighbour's beat), the beats come from that
   free fit (radar.fmcw_kernels.two_tone_fit: every scatterer of one car shares
   its beat). An echo whose beat is another bin's is dropped.
   An echo-level guard drops echoes that stronger echoes' beam patterns
   explain (the lobes of a split pair), except a split echo that the other
   group's own split resolved as well (one run cut in two by a valley).
8. Pairing of up and down echoes by angle (level, then width, break ties;
   squared mismatches): one least-cost assignment per frame over all its up
   and down echoes, each free to stay unpaired at a cost (not forced to pair
   as many as it can), preferring pairs that fit the frame's stationary world
   within their own rate noise and penalising pairs that take an echo from
   such a pair of no worse match (a mispair of neighbouring posts); an echo
   of that world whose partner the other map holds below the detection
   threshold pairs with nothing else. Or by beat-frequency rank for
   comparison. Leftovers are dropped as noise, and pairs nearer than
   ``min_range_m`` are not reported. Range and speed from the paired beats:
   fr = (fb1 + fb2) / 2, fd = (fb2 - fb1) / 2, R = c fr / (4 df fm),
   v = c fd / (2 f0).

Speed (the radar is the observation model inside every environment step):
stages pass typed tables (radar.fmcw_tables: peaks, groups, group fits,
echoes), every stage works on the whole batch's table, and the stages that
dominated the cost are compiled (numba, nopython, cached): the refinement with
its split test and the split echoes' beats (radar.fmcw_kernels), the two-echo
pair search (radar.two_echo), and the pairing's echo selection, candidates and
measurements (radar.fmcw_pairing), each looping over its table's rows; the
map power and floor (radar.fmcw_maps) and the receiver's interference detector
(radar.interference) likewise. The FFT stays in scipy.fft (complex64), the beam
former one numpy matrix product per frame; signals and maps are complex64/float32.
Each compiled row depends only on its own frame's samples, so a frame gives the
same numbers alone or in any batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.fft
from scipy.signal import windows
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.special import gammainccinv

from radar import fmcw_grouping, fmcw_kernels, fmcw_maps, fmcw_pairing, fmcw_split
from radar.base import RadarFrontEnd
from radar.constants import BOLTZMANN_T0_W_PER_HZ, C_MPS
from radar.detections import Detections
from radar.faults import RadarFaults
from radar.fmcw_synthesis import (
    echo_constants,
    elevation_gain,
    synthesize_frames,
    visible_limits,
)
from radar.fmcw_tables import EchoTable, GroupFit, GroupTable, PeakTable
from radar.interference import (
    MITIGATIONS,
    MitigationConfig,
    VictimRamp,
    interference_row,
    mitigate,
)
from radar.phasors import cis
from radar.registry import register_radar
from radar.scene import Scene, batch_scatterers  # noqa: F401  (re-exported for callers)
from radar.validation import (
    require_choice,
    require_int,
    require_positive,
    require_range,
)

INTERVALS = ("up", "down")
# Pairing cost: the squares of the angle mismatch (in units of the tolerance) and the
# level mismatch (per 6 dB) decide; the width (per 10 deg) only breaks remaining ties.
_PAIR_LEVEL_SCALE_DB = 6.0
_PAIR_WIDTH_SCALE_DEG = 10.0
# Pairing gates: the angle tolerance is at least this many standard deviations of the
# two echoes' angle difference, an echo's angle noise taken as this (deg) over the square
# root of its SNR (twice the Cramer-Rao bound of fmcw_accuracy, 0.77 deg at 0 dB, for the
# neighbours' leakage); the two echoes' levels may differ by at most this (dB).
_PAIR_ANGLE_SIGMAS = 4.0
_ANGLE_NOISE_DEG = 1.55
_PAIR_MAX_LEVEL_DB = 12.0
# A split's two-source search looks this far (in beam widths) beyond the group's edges,
# on a grid of this step before zooming in.
_SPLIT_MARGIN_BEAMWIDTHS = 0.5
_SPLIT_GRID_DEG = 0.45
# ... from the group's edges at this drop below its peak (dB).
_SPLIT_WINDOW_DROP_DB = 12.0
# A split is fitted jointly to its group's snapshot and at most this many minus one of
# the other interval's groups (fmcw_split.split_groups).
_SPLIT_MAX_SNAPSHOTS = 2
# Misfit groups narrower than this (in -3 dB beam widths) are fragments, not split.
_MIN_SPLIT_WIDTH_BEAMS = 0.5
# Stationary-world pairing (FmcwDbfRadar._stationary_consistent): histogram bin and
# range of s = -rate / cos(azimuth), votes a peak needs, tolerance, and the cost bonus
# (in the pairing cost's units) of a consistent candidate.
_STATIONARY_BIN_MPS = 0.25
_STATIONARY_MAX_MPS = 70.0
_STATIONARY_MIN_VOTES = 3
_STATIONARY_TOL_MPS = 0.3
_STATIONARY_BONUS = 1.0
# ... and the extra cost of an inconsistent candidate that shares an echo with a
# consistent one of no higher cost (FmcwDbfRadar._pair_and_measure).
_STATIONARY_RIVAL_PENALTY = 1.5
# ... a candidate's own rate noise, in standard deviations of its rate at this many times
# the Cramer-Rao bound (as _ANGLE_NOISE_DEG: the neighbours' leakage), added in quadrature.
_STATIONARY_SIGMAS = 3.0
_RATE_NOISE_FACTOR = 2.0
# Pairing assignment: an echo left unpaired costs this (in the cost's units: a squared
# angle mismatch in tolerances), so a pair is made only below twice this.
_PAIR_NO_PAIR_COST = 2.0
# A stationary echo's partner is confirmed in the other map at this per-cell false-alarm
# probability, unless an echo within this many bins (and a beam width) explains it.
_CONFIRM_PFA = 1e-2
_CONFIRM_TOL_BINS = 1.5
# ... for echoes within 10 dB of the detection threshold, the confirmed level within
# 10 dB of the echo's own.
_CONFIRM_MAX_OVER_THRESHOLD = 10.0
_CONFIRM_MAX_RATIO = 10.0
# A single echo's refined SNR may exceed its map peak by straddle and taper losses
# (about 3 dB) and noise; beyond 6 dB (a power ratio of 4) it is leakage.
_MAX_REFINED_OVER_MAP = 4.0
# The two echoes of a split may differ by at most this power ratio (12 dB).
_MAX_SPLIT_LEVEL_RATIO = 10.0 ** 1.2
# The echo sidelobe guard counts only echoes this much (power ratio, 6 dB) stronger,
# and not those of a group that has an echo of its own within this (deg) of the echo.
_ECHO_TWIN_DEG = 1.0
_ECHO_GUARD_MIN_RATIO = 10.0 ** 0.6
# Beat offsets (bins) searched for each echo of a split before its Newton refinement.
_SPLIT_BEAT_GRID_BINS = np.arange(-3.0, 3.01, 0.5)
# Joint (RELAX) refinement passes over the two echoes of a split.
_SPLIT_RELAX_ITERATIONS = 2
# ... for the echoes of a split whose beats (nulled beams) differ by more than this (bins).
_SPLIT_RELAX_MIN_BINS = 0.25
# The two-beat fit of a split (fmcw_kernels.two_tone_fit): offsets (bins) from the group's
# beat searched, the least separation of the two beats (bins), and the separation from
# which each echo's angle comes from its own beat's spatial signature.
_SPLIT_TONE_GRID_BINS = np.arange(-1.5, 1.501, 0.05)
_SPLIT_TONE_MIN_SEP_BINS = 0.15
_SPLIT_TONE_ANGLE_MIN_BINS = 0.5
# ... the most power its two tones may carry relative to what they explain (more: two
# large tones close together that mostly cancel, a fit of noise),
_SPLIT_TONE_MAX_CANCELLATION = 2.0
# ... the farthest (bins) a beat may move from the point echoes' (beyond: another echo's),
_SPLIT_TONE_MAX_SHIFT_BINS = 0.75
# ... the least part of each beat's signature power its own steering vector must hold
# (one compact face; a wall across the view, a gantry, spreads each beat over it),
_SPLIT_TONE_MIN_COHERENCE = 0.6
# ... and the least part of the single beat's power the second must add (a car's own
# return is not exactly one tone: under 1.5 %).
_SPLIT_TONE_MIN_FRACTION = 0.025
# A split echo whose beat lies farther than this (bins) from its group's is not its own.
_SPLIT_MAX_BEAT_OFFSET = 1.0
# Two echoes 2.3 deg apart in antiphase carry 1.8x the power of their sum (more
# with noise); a fit whose echoes carry more than this is rejected as an artefact.
_MAX_SPLIT_CANCELLATION = 10.0
# The widest rear face (m) a split's one-face model allows a target: a wide car's
# (radar.fmcw_split._face_power); a pair must explain more than such a face does.
_SPLIT_FACE_WIDTH_M = 2.0
# ... and the share of a face's power in its glinting (random-phase) part that the model
# assumes: a car's, half (a steady centre and a diffuse rest, Rician K = 0 dB).
_SPLIT_FACE_DIFFUSE = 0.5


#: A map whose measured noise floor exceeds the thermal one by this factor (1.8 dB)
#: is re-referenced to its own floor (``FmcwDbfRadar._maps``).
FLOOR_RISE_LIMIT = 1.5
#: Strong echoes the interference repair models on a row's clean samples before its AR
#: fill (``radar.interference.tone_model``): a car is one to three tones in a row.
MITIGATION_TONES = 4
#: The burst detector's threshold on a sample's power over its row's median power
#: (``radar.interference.MitigationConfig.threshold``). Against the true noise median a
#: noise sample passes 20 with probability 2^-20 = 1e-6, but the median of a 128-sample
#: row is itself about 13 % noisy, which lifts that tail several times, and a frame holds
#: about 4,000 such tests (2 intervals x 8 channels x 128 samples, and their third
#: differences): 2.2 % of the clean frames of env episodes get a false flag and a repair
#: (a few samples cancelled and filled, about 4 ms of CPU). A higher threshold misses the
#: weak bursts of distant interferers instead: at 24 (0.3 % of clean frames flagged) the
#: floor behind an interferer 150 m ahead rises by 3 dB and three interferers leave 0.9
#: ghosts a frame against 0.63; at 28 (none of 4,038 clean frames) by 4 dB
#: (``python -m benchmarks radar_faults --quick``). The sensitivity is kept.
MITIGATION_THRESHOLD = 20.0


@dataclass(frozen=True)
class FmcwDbfConfig:
    """FMCW-DBF radar settings: the patent's figures as defaults, plus documented choices.

    Patent figures: triangular sweep, 128 complex samples at 200 kHz in each of
    the up and down intervals (T = 0.64 ms per interval, FFT bin 1562.5 Hz,
    triangle frequency fm = 1 / (2 T) = 781.25 Hz), 8 receive channels,
    41 beams from -10 to +10 deg in 0.5 deg steps, anti-alias cut at 77 kHz.

    Choices (the patent's were not recoverable), checked in ``__post_init__``:

    - ``f0_hz`` = 76.5 GHz (lambda = 3.92 mm): Doppler fd = 2 v f0 / c = 510 Hz per m/s.
    - ``sweep_width_hz`` = 57.6 MHz per interval: fr = 4 df fm R / c = 600 Hz per m,
      so fr(100 m) = 60 kHz and a bin is 2.6 m (= c / (2 df), the range
      resolution). At 95 m and 30 m/s the beats are 57 +- 15.3 kHz, inside the
      77 kHz cut. Complex (I/Q) sampling: negative beats (a close target
      closing fast, fr < fd) are legal; the receiver conjugates the down
      interval so both intervals' beats grow with range.
    - 8 elements at ``element_spacing_wavelengths`` = 2 lambda: aperture 16
      lambda, a 3.8 deg (-3 dB) beam after the 25 dB Taylor taper, so two cars
      2 m apart at 50 m (2.3 deg) fall into one group and must be split.
      Grating lobes sit at +-30 deg; the element/radome pattern is modelled
      as flat inside ``fov_half_angle_deg`` and zero outside, so nothing
      outside the field of view (or beyond ``max_range_m``) is seen.
    - Elevation: ``elevation_beamwidth_deg`` = 6 deg (-3 dB, one way; public
      77 GHz long-range datasheets give about 4-14 deg), a Gaussian beam
      without tilt, ``mount_height_m`` = 0.5 m (bumper; 0.4-0.8 m is usual).
      A car's return centre (``Target.z_m`` = 0.5 m) sits on the beam axis;
      a gantry 5.5 m up is 2.9 deg above it at 100 m (-5.5 dB two way) and
      14 deg at 20 m (on the sidelobe floor ``elevation_sidelobe_db`` = 20 dB
      one way, -40 dB two way); a road plate (z = 0) is 1.4 deg below it at
      20 m (-1.4 dB) and 5.7 deg at 5 m (-22 dB). Range is the slant range.
    - Link budget: ``tx_power_dbm`` 10, ``tx_gain_dbi`` 20, ``rx_gain_dbi`` 10
      per element, ``system_loss_db`` 6, ``noise_figure_db`` 14. Noise per
      complex sample is k T0 fs F. A 10 dBsm point at 50 m on a beam then has
      a detection SNR (peak cell over the noise floor after FFT and beam
      former) of 29.8 dB; ``FmcwDbfRadar.point_target_snr_db`` gives it for
      any range and RCS. Amplitude follows the radar equation sqrt(sigma) / R^2.
    - ``min_range_m`` = 1.5 m: the array's far-field distance 2 D^2 / lambda
      (D = 7 x 2 lambda); nearer, plane-wave beams do not hold and the beat is
      within a bin of DC, so nearer pairs are not reported (a very close
      object's range sidelobes are removed by the range sidelobe guard).
    - ``interference_mitigation`` = "interpolate": other radars' chirp bursts
      are found in the samples before the range FFT, cancelled with their
      modelled pulse, searched for again in the residual, and the flagged
      samples filled with the strong echoes' tones fitted to the clean samples
      plus AR interpolation of the rest (``radar.interference.mitigate``);
      a frame with no burst found is left
      bit for bit as it is. "zero" / "taper" zero the flagged samples, "off"
      does nothing.
    - ``pfa`` = 1e-5 per map cell: threshold 11.5 x the cell noise power (10.6 dB).
    """

    f0_hz: float = 76.5e9
    sweep_width_hz: float = 57.6e6
    n_samples: int = 128
    sample_rate_hz: float = 200e3
    n_channels: int = 8
    element_spacing_wavelengths: float = 2.0
    beam_min_deg: float = -10.0
    beam_max_deg: float = 10.0
    beam_step_deg: float = 0.5
    fov_half_angle_deg: float = 10.0
    elevation_beamwidth_deg: float = 6.0
    mount_height_m: float = 0.5
    elevation_sidelobe_db: float = 20.0
    anti_alias_cutoff_hz: float = 77e3
    max_range_m: float = 110.0
    min_range_m: float = 1.5
    tx_power_dbm: float = 10.0
    tx_gain_dbi: float = 20.0
    rx_gain_dbi: float = 10.0
    system_loss_db: float = 6.0
    noise_figure_db: float = 14.0
    taper_sidelobe_db: float = 25.0
    pfa: float = 1e-5
    interference_mitigation: str = "interpolate"
    group_tolerance_bins: int = 0
    edge_drop_db: float = 3.0
    group_valley_db: float = 6.0
    max_group_width_deg: float = 4.6
    sidelobe_margin_db: float = 3.0
    split_pfa: float = 1e-3
    split_min_residual_fraction: float = 0.0
    min_split_separation_deg: float = 1.0
    pair_angle_tolerance_deg: float = 1.0
    pairing: str = "angle"

    def __post_init__(self) -> None:
        o = "FmcwDbfConfig"
        require_range(o, "f0_hz", self.f0_hz, 1e9, 300e9)
        require_positive(o, "sweep_width_hz", self.sweep_width_hz)
        require_int(o, "n_samples", self.n_samples, 16, 8192)
        require_positive(o, "sample_rate_hz", self.sample_rate_hz)
        require_int(o, "n_channels", self.n_channels, 2, 64)
        require_range(o, "element_spacing_wavelengths", self.element_spacing_wavelengths, 0.1, 10.0)
        require_range(o, "beam_min_deg", self.beam_min_deg, -60.0, 60.0)
        require_range(o, "beam_max_deg", self.beam_max_deg, self.beam_min_deg, 60.0, lo_open=True)
        require_range(o, "beam_step_deg", self.beam_step_deg, 0.01, 10.0)
        require_range(o, "fov_half_angle_deg", self.fov_half_angle_deg, 0.1, 60.0)
        require_range(o, "elevation_beamwidth_deg", self.elevation_beamwidth_deg, 1.0, 60.0)
        require_range(o, "mount_height_m", self.mount_height_m, 0.1, 3.0)
        require_range(o, "elevation_sidelobe_db", self.elevation_sidelobe_db, 3.0, 80.0)
        require_range(
            o, "anti_alias_cutoff_hz", self.anti_alias_cutoff_hz, 0.0, self.sample_rate_hz / 2,
            lo_open=True,
        )
        require_range(o, "max_range_m", self.max_range_m, 1.0, 1000.0)
        require_range(o, "min_range_m", self.min_range_m, 0.0, self.max_range_m / 2)
        # The sweep must resolve the road: at least 8 range cells out to max_range_m,
        # and no finer than a centimetre.
        resolution = C_MPS / (2.0 * self.sweep_width_hz)
        if not 0.01 <= resolution <= self.max_range_m / 8.0:
            raise ValueError(
                f"{o}.sweep_width_hz = {self.sweep_width_hz!r} gives a range resolution "
                f"c / (2 sweep_width_hz) of {resolution:.4g} m; it must be within "
                f"[0.01, max_range_m / 8 = {self.max_range_m / 8.0:g}] m, i.e. sweep_width_hz in "
                f"[{C_MPS / (2.0 * self.max_range_m / 8.0):.4g}, {C_MPS / 0.02:.4g}] Hz"
            )
        require_range(o, "tx_power_dbm", self.tx_power_dbm, -30.0, 50.0)
        require_range(o, "tx_gain_dbi", self.tx_gain_dbi, -10.0, 50.0)
        require_range(o, "rx_gain_dbi", self.rx_gain_dbi, -10.0, 50.0)
        require_range(o, "system_loss_db", self.system_loss_db, 0.0, 60.0)
        require_range(o, "noise_figure_db", self.noise_figure_db, 0.0, 60.0)
        require_range(o, "taper_sidelobe_db", self.taper_sidelobe_db, 13.0, 60.0)
        require_range(o, "pfa", self.pfa, 0.0, 0.1, lo_open=True)
        require_choice(o, "interference_mitigation", self.interference_mitigation, MITIGATIONS)
        require_int(o, "group_tolerance_bins", self.group_tolerance_bins, 0, 8)
        require_range(o, "edge_drop_db", self.edge_drop_db, 0.5, 20.0)
        require_range(o, "group_valley_db", self.group_valley_db, 1.0, 60.0)
        require_range(o, "max_group_width_deg", self.max_group_width_deg, 0.1, 90.0)
        require_range(o, "sidelobe_margin_db", self.sidelobe_margin_db, 0.0, 30.0)
        require_range(o, "split_pfa", self.split_pfa, 0.0, 0.5, lo_open=True)
        require_range(o, "split_min_residual_fraction", self.split_min_residual_fraction, 0.0, 1.0)
        require_range(o, "min_split_separation_deg", self.min_split_separation_deg, 0.0, 20.0)
        require_range(o, "pair_angle_tolerance_deg", self.pair_angle_tolerance_deg, 0.0, 20.0,
                      lo_open=True)
        require_choice(o, "pairing", self.pairing, ("angle", "frequency_order"))
        n_beams = round((self.beam_max_deg - self.beam_min_deg) / self.beam_step_deg) + 1
        require_int(o, "number of beams ((beam_max_deg - beam_min_deg) / beam_step_deg + 1)",
                    n_beams, 2, 1001)
        # The sharpest range the sweep must map inside the anti-alias band.
        fr_max = self.range_to_beat_hz(self.max_range_m)
        if fr_max > self.anti_alias_cutoff_hz:
            raise ValueError(
                f"{o}.max_range_m = {self.max_range_m!r} gives a beat of {fr_max:.0f} Hz, above "
                f"anti_alias_cutoff_hz = {self.anti_alias_cutoff_hz:g}; lower max_range_m or "
                f"sweep_width_hz"
            )
        # No grating lobe may enter the field of view while a beam looks inside it.
        reach = math.sin(math.radians(self.fov_half_angle_deg)) + max(
            abs(math.sin(math.radians(self.beam_min_deg))),
            abs(math.sin(math.radians(self.beam_max_deg))),
        )
        if self.element_spacing_wavelengths * reach >= 1.0:
            raise ValueError(
                f"{o}.element_spacing_wavelengths = {self.element_spacing_wavelengths!r} lets a "
                f"grating lobe into the +-{self.fov_half_angle_deg:g} deg field of view; it must "
                f"be below {1.0 / reach:.3f}"
            )

    # Derived quantities (used by the radar, the tests and the benchmarks).
    @property
    def interval_s(self) -> float:
        return self.n_samples / self.sample_rate_hz

    @property
    def modulation_hz(self) -> float:
        """fm, the triangle frequency (one up plus one down interval per period)."""
        return 1.0 / (2.0 * self.interval_s)

    @property
    def wavelength_m(self) -> float:
        return C_MPS / self.f0_hz

    @property
    def bin_hz(self) -> float:
        return self.sample_rate_hz / self.n_samples

    def range_to_beat_hz(self, range_m: np.ndarray | float) -> np.ndarray | float:
        """fr = 4 df fm R / c."""
        return 4.0 * self.sweep_width_hz * self.modulation_hz * range_m / C_MPS

    def beat_to_range_m(self, fr_hz: np.ndarray | float) -> np.ndarray | float:
        return C_MPS * fr_hz / (4.0 * self.sweep_width_hz * self.modulation_hz)

    def speed_to_doppler_hz(self, closing_speed_mps: np.ndarray | float) -> np.ndarray | float:
        """fd = 2 v f0 / c, v > 0 closing."""
        return 2.0 * closing_speed_mps * self.f0_hz / C_MPS

    def doppler_to_speed_mps(self, fd_hz: np.ndarray | float) -> np.ndarray | float:
        return C_MPS * fd_hz / (2.0 * self.f0_hz)

    @property
    def beam_angles_deg(self) -> np.ndarray:
        n = round((self.beam_max_deg - self.beam_min_deg) / self.beam_step_deg) + 1
        return self.beam_min_deg + self.beam_step_deg * np.arange(n)


@dataclass(frozen=True)
class PeakGroup:
    """A level-peak group of one interval (patent steps S17-S22)."""

    interval: str
    beams: np.ndarray  # beam index of each member peak
    bins: np.ndarray  # beat bin index (into FmcwIntermediate.beat_hz) of each member
    levels_db: np.ndarray  # member peak levels, dB over the cell noise floor
    typical_beam: int
    typical_angle_deg: float  # beam angle of the highest peak (the patent's typical angle)
    left_edge_deg: float
    right_edge_deg: float
    width_deg: float
    beat_hz: float  # refined beat frequency
    angle_deg: float  # refined (ML) angle of a single echo
    level_db: float  # detection SNR of the refined single echo
    sidelobe: bool  # explained by a stronger group's sidelobes, dropped
    split: bool  # split into two echoes
    subtraction_angle_deg: float  # second typical angle after power subtraction (NaN if none)


@dataclass(frozen=True)
class Echo:
    """One target candidate in one interval: a group, or one half of a split group."""

    interval: str
    group: int  # index into FmcwIntermediate.groups
    beat_hz: float
    angle_deg: float
    snr_db: float
    width_deg: float


@dataclass(frozen=True)
class FmcwIntermediate:
    """The DSP's intermediate products for one frame, for plots and tests."""

    beam_angles_deg: np.ndarray  # (beams,)
    beat_hz: np.ndarray  # (bins,) beat frequency of each map column
    power_db_up: np.ndarray  # (beams, bins) dB over the noise floor of one cell
    power_db_down: np.ndarray
    threshold_db: float
    peaks_up: np.ndarray  # (n, 3): beam index, bin index, level dB
    peaks_down: np.ndarray
    groups: tuple[PeakGroup, ...]
    echoes: tuple[Echo, ...]
    pairs: tuple[tuple[int, int], ...]  # (up, down) indices into echoes, one per detection


class FmcwDbfRadar(RadarFrontEnd):
    """Toyota's FMCW-DBF radar: grouping in beam x beat maps and pairing by angle.

    ``faults`` (``radar.RadarFaults``) degrade it at signal level; unless
    ``config.interference_mitigation`` is "off" the receiver suppresses
    interference bursts in the samples before the range FFT.
    """

    signal_ndim = 3
    channel_axis = 1  # a frame is (interval, channel, sample)
    per_scene_generators = True

    def __init__(self, config: FmcwDbfConfig | None = None,
                 faults: RadarFaults | None = None) -> None:
        cfg = FmcwDbfConfig() if config is None else config
        if not isinstance(cfg, FmcwDbfConfig):
            raise ValueError(f"config must be an FmcwDbfConfig, got {type(cfg).__name__}")
        self.config = cfg
        self._mitigation = MitigationConfig(
            method=cfg.interference_mitigation, threshold=MITIGATION_THRESHOLD,
            pulse_bandwidth=2.0 * cfg.anti_alias_cutoff_hz / cfg.sample_rate_hz,
            max_tones=MITIGATION_TONES)
        n, k = cfg.n_samples, cfg.n_channels
        # Element positions across the aperture (wavelengths, centred, positive left).
        self._elem = (np.arange(k) - (k - 1) / 2.0) * cfg.element_spacing_wavelengths
        self._time = np.arange(n) - (n - 1) / 2.0  # centred sample index
        self.beam_angles_deg = cfg.beam_angles_deg
        self._beam_u = np.sin(np.radians(self.beam_angles_deg))
        self._window = windows.hann(n, sym=False)
        self._taper = windows.taylor(k, nbar=3, sll=cfg.taper_sidelobe_db, norm=False)
        steer = np.exp(2j * np.pi * np.outer(self._beam_u, self._elem))
        # Beam j output = sum_k conj(taper_k a_k(u_j)) x_k.
        self._dbf = np.conj(steer * self._taper).astype(np.complex64)
        # Band inside the anti-alias cut, ascending beat frequency.
        half = int(math.floor(cfg.anti_alias_cutoff_hz / cfg.bin_hz))
        offsets = np.arange(-half, half + 1)
        self._band = np.mod(offsets, n)
        self.beat_hz = offsets * cfg.bin_hz
        # Noise: complex white, variance k T0 fs F per sample; here in units of k T0 fs.
        self.noise_power = 10.0 ** (cfg.noise_figure_db / 10.0)
        self.noise_cell_power = self.noise_power * np.sum(self._window**2) * np.sum(self._taper**2)
        # The beam former applied as (cells, K) @ (K, beams), scaled so that the
        # power map comes out in units of the cell noise power.
        self._dbf_scaled = (np.conj(steer * self._taper).T
                            / math.sqrt(self.noise_cell_power)).astype(np.complex64)
        self._window32 = self._window.astype(np.float32)
        # The maps' raised-floor test level and ln 2, in the maps' float32 (_maps).
        self._floor_levels = (np.float32(FLOOR_RISE_LIMIT * math.log(2.0)),
                              np.float32(math.log(2.0)))
        self._window_energy = float(np.sum(self._window**2))
        # fr -> R = c fr / (4 df fm) (FmcwDbfConfig.beat_to_range_m).
        self._range_denom = 4.0 * cfg.sweep_width_hz * cfg.modulation_hz
        # fd -> rate = -c fd / (2 f0), and the farthest pair reported (a bin beyond the
        # maximum range): the pairing's constants.
        self._speed_denom = 2.0 * cfg.f0_hz
        self._pair_max_range_m = cfg.max_range_m + cfg.beat_to_range_m(cfg.bin_hz)
        self.processing_gain = (
            np.sum(self._window) ** 2 / np.sum(self._window**2)
            * np.sum(self._taper) ** 2 / np.sum(self._taper**2)
        )
        # A split echo's SNR per |sum of the Hann-weighted snapshot|^2 (fmcw_split).
        self._split_snr_scale = self.processing_gain / self.noise_power / np.sum(self._window) ** 2
        self.threshold = -math.log(cfg.pfa)  # in units of the cell noise power
        # Cramer-Rao variance (Hz^2) of one interval's beat times its detection SNR
        # (benchmarks.fmcw_accuracy.crb): 6 fs^2 G / ((2 pi)^2 K N (N^2 - 1)).
        self._beat_var_snr = (6.0 * cfg.sample_rate_hz**2 * self.processing_gain
                              / ((2.0 * math.pi) ** 2 * k * n * (n * n - 1.0)))
        # Echoes that repeat a stronger one within these are dropped before pairing.
        self._unique_tol_hz = (cfg.group_tolerance_bins + 0.75) * cfg.bin_hz
        self._unique_tol_deg = 0.5 * max(cfg.min_split_separation_deg, cfg.beam_step_deg)
        # Radar equation: received power per channel = budget * sigma / R^4 (units of k T0 fs).
        lam = cfg.wavelength_m
        db = cfg.tx_power_dbm - 30.0 + cfg.tx_gain_dbi + cfg.rx_gain_dbi - cfg.system_loss_db
        self._budget = (
            10.0 ** (db / 10.0) * lam**2 / (4.0 * math.pi) ** 3
            / (BOLTZMANN_T0_W_PER_HZ * cfg.sample_rate_hz)
        )
        # The synthesis' constants (radar.fmcw_synthesis), once.
        self._visible_limits = visible_limits(self)
        self._echo_constants = echo_constants(self)
        # Standard distribution: the tapered beam's power response to one echo
        # against (u_beam - u_echo), normalised to 1, stored on a fine grid.
        span = 2.0 * (abs(self._beam_u).max() + math.sin(math.radians(cfg.fov_half_angle_deg)))
        self._std_du = np.linspace(-span, span, 4001)
        resp = np.abs(np.exp(2j * np.pi * np.outer(self._std_du, self._elem)) @ self._taper) ** 2
        self._std_resp = resp / resp.max()
        # Row j: the standard distribution over the beams for an echo on beam j.
        self._std_rows = np.stack([self.standard_distribution(self._beam_u, uj)
                                   for uj in self._beam_u])
        centre = int(np.argmin(np.abs(self._std_du)))
        below = np.nonzero(self._std_resp < 0.5)[0]
        lo, hi = below[below < centre].max(), below[below > centre].min()
        #: -3 dB width of the tapered beam on boresight.
        self.beamwidth_deg = math.degrees(self._std_du[hi - 1] - self._std_du[lo + 1])
        # Sidelobe envelope: the largest response at or beyond each |du|, over the
        # offsets a beam and an echo inside the field of view can have (|du| up to
        # max |u_beam| + sin(fov)); the grating lobe beyond that can never be seen.
        pos = self._std_du >= 0.0
        self._env_du = self._std_du[pos]
        reach = abs(self._beam_u).max() + math.sin(math.radians(cfg.fov_half_angle_deg))
        resp = np.where(self._env_du <= reach, self._std_resp[pos], 0.0)
        self._env_resp = np.maximum.accumulate(resp[::-1])[::-1]
        # Only true sidelobes count: inside the first null the envelope is zero.
        r = self._std_resp[pos]
        first_null = int(np.argmax((r[1:-1] <= r[:-2]) & (r[1:-1] < r[2:]))) + 1
        self._env_resp[:first_null] = 0.0
        # Range sidelobe envelope of the beat window: the largest power response
        # (relative to the peak) at d - 1/2 bins or beyond, for whole-bin offsets d.
        pad = 32
        wspec = np.abs(scipy.fft.fft(self._window, n * pad)) ** 2
        wspec = wspec[: n * pad // 2] / wspec[0]
        run_max = np.maximum.accumulate(wspec[::-1])[::-1]
        d_bins = np.arange(n // 2)
        self._range_env = run_max[np.clip((d_bins - 0.5) * pad, 0, wspec.size - 1).astype(int)]
        self._res_threshold = float(gammainccinv(k - 1, cfg.split_pfa))
        # The split's GLRT thresholds for a joint fit of 1 .. _SPLIT_MAX_SNAPSHOTS snapshots.
        # [0]: one more complex amplitude; [m]: a second angle and m amplitudes.
        self._glrt_thresholds = np.array([float(gammainccinv(m + 1, cfg.split_pfa))
                                          for m in range(_SPLIT_MAX_SNAPSHOTS + 1)])
        # A second beat (with its own K-channel signature) is significant at split_pfa.
        self._tone_threshold = self.noise_power * float(gammainccinv(k + 1, cfg.split_pfa))
        # ... and two point echoes (a steering vector each) leave significantly more: the
        # free signatures' 2 (K - 1) more complex unknowns, at split_pfa.
        self._tone_model_threshold = self.noise_power * float(
            gammainccinv(2 * (k - 1), cfg.split_pfa))
        # Per-call constants of the level peaks and the grouping: the sidelobe margin as a
        # power ratio, the drops of a group's edges and of its split window (dB), and the
        # bins within which a stronger group's sidelobes count.
        self._sidelobe_margin = 10.0 ** (cfg.sidelobe_margin_db / 10.0)
        self._edge_drops_db = np.array([cfg.edge_drop_db, _SPLIT_WINDOW_DROP_DB])
        self._guard_tol_bins = max(cfg.group_tolerance_bins, 1)
        self._init_faults(faults)  # last: it reads the noise power

    # ------------------------------------------------------------------ info
    @property
    def cycle_time_s(self) -> float:
        return 2.0 * self.config.interval_s

    @property
    def half_field_of_view_rad(self) -> float:
        return math.radians(self.config.fov_half_angle_deg)

    def standard_distribution(self, beam_u: np.ndarray, echo_u: float) -> np.ndarray:
        """Normalised beam-power response to a single echo at sin(angle) ``echo_u``."""
        return np.interp(np.asarray(beam_u) - echo_u, self._std_du, self._std_resp)

    def point_target_snr_db(
        self, range_m: float | np.ndarray, rcs_dbsm: float | np.ndarray
    ) -> float | np.ndarray:
        """Detection SNR of a point echo centred on a bin and a beam (no straddle loss)."""
        sigma = 10.0 ** (np.asarray(rcs_dbsm, dtype=float) / 10.0)
        power = self._budget * sigma / np.asarray(range_m, dtype=float) ** 4
        return 10.0 * np.log10(power * self.processing_gain / self.noise_power)

    def elevation_gain(self, elevation_rad: np.ndarray) -> np.ndarray:
        """One-way power gain of the elevation beam: Gaussian (-3 dB at half the
        beamwidth) down to a sidelobe floor ``elevation_sidelobe_db`` below the peak."""
        cfg = self.config
        return elevation_gain(elevation_rad, cfg.elevation_beamwidth_deg, cfg.elevation_sidelobe_db)

    # ------------------------------------------------------------ synthesis
    def _synthesize_batch(self, scenes: Sequence[Scene],
                          rng: np.random.Generator | Sequence[np.random.Generator]) -> np.ndarray:
        """Noise plus echoes, compiled (``radar.fmcw_synthesis``); ``rng`` one Generator
        or one per scene."""
        return synthesize_frames(self, scenes, rng)

    @property
    def mitigation_config(self) -> MitigationConfig:
        """The receiver's interference suppression settings (``radar.interference``)."""
        return self._mitigation

    @property
    def sample_noise_power(self) -> float:
        return float(self.noise_power)

    def victim_ramps(self) -> tuple[VictimRamp, VictimRamp]:
        """The transmit sweep over the up and down intervals (frame instant at their junction).

        The receiver conjugates the down interval (its beats then grow with range).
        """
        cfg = self.config
        slope = cfg.sweep_width_hz / cfg.interval_s
        return (VictimRamp(cfg.f0_hz - cfg.sweep_width_hz / 2, slope, -cfg.interval_s),
                VictimRamp(cfg.f0_hz + cfg.sweep_width_hz / 2, -slope, 0.0, conjugated=True))

    def _interference(self, n_frames: int, rng: np.random.Generator) -> np.ndarray:
        """Other radars' chirps in this radar's samples (``radar.interference``).

        Amplitude: one-way Friis from the interferer's range, through one
        element's gain and half the system loss, in units of k T0 fs; the
        element pattern is flat inside the field of view and zero outside, as
        for echoes. Each interferer's chirp timing is drawn afresh every cycle.
        """
        cfg = self.config
        out = np.zeros((n_frames, 2, cfg.n_channels, cfg.n_samples), np.complex128)
        ramps = self.victim_ramps()
        for itf in self.faults.interferers:
            if abs(itf.azimuth_deg) > cfg.fov_half_angle_deg:
                rng.random(n_frames)  # the same draws whether or not it is seen
                continue
            power = itf.received_power_w(cfg.wavelength_m, cfg.rx_gain_dbi,
                                         cfg.system_loss_db / 2.0)
            amp = math.sqrt(power / (BOLTZMANN_T0_W_PER_HZ * cfg.sample_rate_hz))
            steer = cis(np.sin(np.radians(itf.azimuth_deg)) * self._elem).astype(np.complex128)
            t0 = rng.random(n_frames) * itf.period_s
            for f in range(n_frames):
                for iv, ramp in enumerate(ramps):
                    row = interference_row(ramp, cfg.sample_rate_hz, cfg.n_samples,
                                           cfg.anti_alias_cutoff_hz, amp, itf.f_start_hz,
                                           itf.slope_hz_per_s, itf.chirp_s, itf.period_s,
                                           float(t0[f]), rng)
                    out[f, iv] += steer[:, None] * row[None, :]
        return out

    # ----------------------------------------------------------- processing
    def _maps(self, signals: np.ndarray) -> np.ndarray:
        """Beat x beam power maps (batch, 2, bins, beams) in units of the cell noise power.

        Beams are the last axis, so the peaks of one echo in adjacent beams are
        neighbours in memory (grouping is a run-length pass) and a group's beam
        profile is one row. The windowed FFT is scipy.fft's (complex64), the beam
        former one matrix product per frame; the power and the floor (below) are
        one compiled pass (radar.fmcw_maps.beam_power).

        The floor: for noise alone a cell's power is exponential with mean 1
        (the map's unit), so the median over a beam's beat cells is ln 2; the
        few cells that hold echoes barely move it. Per beam, because an
        interferer's bursts are coherent across the channels and raise the floor
        most in the beams toward it. A floor raised by more than
        ``FLOOR_RISE_LIMIT`` (interference, a noise burst) then raises the
        detection threshold with it, as a CFAR receiver's does, instead of
        flooding the chain with false peaks: that beam is divided by its measured
        floor (median / ln 2). A very strong near echo's range sidelobes can raise
        its own beam's floor as well, and that beam is re-referenced the same way
        (the masking a CFAR receiver shows); elsewhere a healthy map is left as it
        is. The median exceeds the limit exactly when more than half the cells
        do, so the pass counts them and takes a median only then.
        """
        nb, _, k, _ = signals.shape
        spec = scipy.fft.fft(signals * self._window32, axis=-1, overwrite_x=True, workers=1)
        band = np.take(spec.transpose(0, 1, 3, 2), self._band, axis=2)  # (B, 2, bins, K)
        # One product per frame (the same shape whatever the batch, so a frame's map
        # does not depend on the other frames).
        beams = np.matmul(band.reshape(nb, -1, k), self._dbf_scaled)
        return fmcw_maps.beam_power(beams, 2, *self._floor_levels)

    def _process_batch(self, signals: np.ndarray, return_intermediate: bool):
        cfg = self.config
        want = (2, cfg.n_channels, cfg.n_samples)
        if tuple(signals.shape[1:]) != want:
            raise ValueError(
                f"signal must have shape (2 intervals, n_channels = {cfg.n_channels}, "
                f"n_samples = {cfg.n_samples}) = {want}, or a batch of them; got a frame of "
                f"shape {tuple(signals.shape[1:])}"
            )
        nb = signals.shape[0]
        if self._mitigation.method != "off":
            signals = mitigate(signals, self._mitigation)[0]
        power = self._maps(signals)
        peaks = self._level_peaks(power)
        label, groups = self._group(power, peaks)
        echoes, fit = self._refine(signals, groups)
        dets, pairs_per_frame = self._pair_and_measure(echoes, nb, power, return_intermediate)
        if not return_intermediate:
            return dets
        inter = [self._intermediate(f, power, peaks, label, groups, fit, echoes,
                                    pairs_per_frame[f]) for f in range(nb)]
        return dets, inter

    def _level_peaks(self, power: np.ndarray) -> PeakTable:
        """Local maxima in beat frequency per beam above the threshold, without the
        range sidelobes of stronger peaks of the same beam (whole batch at once,
        compiled: radar.fmcw_grouping.level_peaks).

        The Hann window's spectral sidelobes (-31.5 dB, falling 18 dB an octave)
        of a very strong echo (a car at a few metres, 60-120 dB) rise above the
        threshold for many bins and would pair into ghosts. A peak ``d`` >= 2
        bins from a stronger one is a sidelobe when its level is within
        ``sidelobe_margin_db`` of that one's times the window's envelope at
        ``d`` - 1/2 bin (the true beat may lie half a bin off its peak bin).
        """
        c, f, i, j, m, v = fmcw_grouping.level_peaks(power, self.threshold, self._range_env,
                                                     self._sidelobe_margin)
        return PeakTable(flat=c, frame=f, interval=i, beam=j, bin=m, level=v)

    def _group(self, power: np.ndarray, pk: PeakTable) -> tuple[np.ndarray, GroupTable]:
        """Connected groups of peaks with about equal beat in adjacent beams, with their stats.

        Groups are numbered by their first peak in (frame, interval, beam, bin)
        order. With ``group_tolerance_bins`` = 0 a group is a run of adjacent
        beams at one bin: consecutive cells of the beam-last map (no graph);
        otherwise peaks link to the next beam within the tolerance and the
        groups are the connected components of the whole batch's graph.
        """
        npk = pk.frame.size
        nbin, nbeam = power.shape[2], power.shape[3]
        if npk == 0:
            e, z = np.zeros(0, np.int64), np.zeros(0)
            return e, GroupTable(
                frame=e, interval=e, beam=e, bin=e, level=np.zeros(0, np.float32), jmin=e,
                jmax=e, left_deg=z, right_deg=z, width_deg=z, wide_left_deg=z, wide_right_deg=z,
                profile=np.zeros((0, nbeam), np.float32), lp_bins=np.zeros((0, 3), np.float32),
                angle0_deg=z, sidelobe=np.zeros(0, bool))
        cfg = self.config
        f, i, j, m, level = pk.frame, pk.interval, pk.beam, pk.bin, pk.level
        if cfg.group_tolerance_bins == 0:
            label, top, jmin, jmax = fmcw_grouping.peak_runs(pk.flat, j, level, nbin, nbeam,
                                                              cfg.group_valley_db)
        else:
            label, _, top, jmin, jmax = self._components(pk, nbin, nbeam)
        gf, gi, gj, gm = f[top], i[top], j[top], m[top]
        # Edges at edge_drop_db, and the split's search window where the level has
        # fallen _SPLIT_WINDOW_DROP_DB (it holds both lobes of a group of two echoes,
        # whose dip is shallower).
        profile, lp_bins, left, right, angle0, sidelobe = fmcw_grouping.group_stats(
            power, gf, gi, gj, gm, jmin, jmax, self.beam_angles_deg, self._beam_u,
            self._edge_drops_db, cfg.beam_step_deg, self._env_du, self._env_resp,
            self._guard_tol_bins, self._sidelobe_margin)
        left, wide_left = left
        right, wide_right = right
        gl = level[top]
        return label, GroupTable(
            frame=gf, interval=gi, beam=gj, bin=gm, level=gl, jmin=jmin, jmax=jmax,
            left_deg=left, right_deg=right, width_deg=right - left, wide_left_deg=wide_left,
            wide_right_deg=wide_right, profile=profile, lp_bins=lp_bins, angle0_deg=angle0,
            sidelobe=sidelobe)

    def _components(self, pk, nbin: int, nbeam: int):
        """Groups as connected components when beats may differ by the grouping tolerance."""
        tol = self.config.group_tolerance_bins
        flat, j, m = pk.flat, pk.beam, pk.bin
        npk = flat.size
        ids = np.arange(npk)
        src, dst = [ids], [ids]
        for d in range(-tol, tol + 1):
            ok = (j + 1 < nbeam) & (m + d >= 0) & (m + d < nbin)
            target = flat + d * nbeam + 1
            pos = np.minimum(np.searchsorted(flat, target), npk - 1)
            link = ok & (flat[pos] == target)
            src.append(ids[link])
            dst.append(pos[link])
        src_a, dst_a = np.concatenate(src), np.concatenate(dst)
        graph = coo_matrix((np.ones(src_a.size, np.int8), (src_a, dst_a)), shape=(npk, npk))
        ng, comp = connected_components(graph, directed=False)
        # Number the components by their first peak in (frame, interval, beam, bin) order.
        key = ((pk.frame * 2 + pk.interval) * nbeam + j) * nbin + m
        first_key = np.full(ng, np.iinfo(np.int64).max)
        np.minimum.at(first_key, comp, key)
        rank = np.empty(ng, np.int64)
        rank[np.argsort(first_key)] = np.arange(ng)
        label = rank[comp]
        order = np.lexsort((key, -pk.level, label))
        first = np.r_[0, np.nonzero(np.diff(label[order]))[0] + 1]
        top = order[first]
        jmin = np.minimum.reduceat(j[order], first)
        jmax = np.maximum.reduceat(j[order], first)
        return label, ng, top, jmin, jmax

    def _echo_sidelobes(self, e: EchoTable, g: GroupTable) -> np.ndarray:
        """Echoes that the sidelobes of stronger echoes of other groups explain.

        The group guard compares beam-map peaks; after the split, the echoes'
        own angles and levels are known, and two echoes of one split group (two
        cars abreast, in antiphase) put more into their sidelobes, relative to
        their summed peak, than one echo does. An echo is a sidelobe when its
        SNR is within ``sidelobe_margin_db`` of the in-phase sum of the beam
        responses (main lobe and sidelobes: the standard distribution, its nulls
        filled by the sidelobe envelope) of the
        stronger echoes of other groups at the same beat (+-1 bin) of its frame
        and interval at its angle: (sum_b sqrt(snr_b std(u_a - u_b)))^2. Only
        echoes at least 6 dB stronger count, so that two resolved echoes of
        about equal level (two cars abreast) never explain each other. Nor do the
        echoes of a group whose own split resolved a split echo as a source of its
        own (an echo within ``_ECHO_TWIN_DEG``): two groups of one run that a valley
        cut apart each find both echoes of the pair, and the stronger one's main
        lobe there says nothing about the weaker, which both fits resolved.
        """
        return fmcw_pairing.echo_sidelobes(
            e.frame * 2 + e.interval, e.group, g.bin, e.u, e.snr, _ECHO_GUARD_MIN_RATIO,
            max(self.config.group_tolerance_bins, 1), self._std_du, self._std_resp,
            self._env_du, self._env_resp, 10.0 ** (self.config.sidelobe_margin_db / 10.0),
            e.split, math.sin(math.radians(_ECHO_TWIN_DEG)))

    # ---------------------------------------------------------- refinement
    def _refine(self, signals: np.ndarray, g: GroupTable) -> tuple[EchoTable, GroupFit]:
        """ML beat and angle per group, the split test, and splits: echoes of the batch.

        The maximum-likelihood fit of each group with its split test (and the
        beats of each split's echoes) is compiled (radar.fmcw_kernels.fit_groups),
        group by group on the raw K x N samples of its (frame, interval).
        """
        cfg = self.config
        ng = g.n
        nb = signals.shape[0]
        n, k = cfg.n_samples, cfg.n_channels
        x = signals.reshape(nb * 2, k, n)
        t_step, u_step = 0.25 / n, 0.25 / (k * cfg.element_spacing_wavelengths)
        s2 = self.noise_power * self._window_energy
        # A single echo must leave a significant residual (noise test), and
        # optionally a set part of the snapshot: an extended target (a car's
        # rear face at 40 m) leaves 1-2 %, two cars abreast at 50 m 3-50 %. A group
        # narrower than half a beam that one echo does not explain is a noise or
        # sidelobe fragment (a valley cut it off): it has no echo of its own. A weak
        # real echo is narrow too (its flanks under the threshold) but fits. The
        # refined (rectangular) estimate of a single echo cannot be much above the
        # group's (Hann) map peak; when it is, the group is a noise peak and the
        # estimate the slow sinc leakage of a far stronger echo in another bin.
        g_nu, g_u, g_snr, status, y_all = fmcw_kernels.fit_groups(
            x, g.frame, g.interval, g.bin, g.lp_bins, g.angle0_deg, g.width_deg, g.level,
            g.sidelobe, self.beat_hz, cfg.bin_hz, cfg.sample_rate_hz, self._elem, self._time,
            self._window, t_step, u_step, self.processing_gain, self.noise_power, s2,
            self._res_threshold, cfg.split_min_residual_fraction, cfg.max_group_width_deg,
            _MIN_SPLIT_WIDTH_BEAMS * self.beamwidth_deg, _MAX_REFINED_OVER_MAP)
        g_split, g_sub = np.zeros(ng, bool), np.full(ng, np.nan)
        single = np.nonzero(status == fmcw_kernels.GROUP_SINGLE)[0]
        parts = [(single, g_nu[single], g_u[single], g_snr[single], g.width_deg[single],
                  np.zeros(single.size, bool))]
        gg = np.nonzero(status == fmcw_kernels.GROUP_SUSPECT)[0]
        if gg.size:
            nu_sus, fi_sus = g_nu[gg], g.frame[gg] * 2 + g.interval[gg]
            n_src, src_u, src_snr, g_sub[gg] = fmcw_split.split_groups(
                gg, g.frame, g.interval, g.bin, g.jmin, g.jmax, g.beam, g.wide_left_deg,
                g.wide_right_deg, g.width_deg, g.profile, g_u, y_all[gg], self._elem,
                self.beam_angles_deg, self._std_rows,
                _SPLIT_MARGIN_BEAMWIDTHS * self.beamwidth_deg, cfg.fov_half_angle_deg,
                _SPLIT_GRID_DEG, cfg.group_tolerance_bins + 2, self.threshold,
                cfg.min_split_separation_deg, cfg.max_group_width_deg, s2,
                self._glrt_thresholds,
                self._split_snr_scale,
                _MAX_SPLIT_LEVEL_RATIO, _MAX_SPLIT_CANCELLATION, g.level, y_all,
                _SPLIT_MAX_SNAPSHOTS, self._std_du, self._std_resp, self._env_du,
                self._env_resp, 10.0 ** (cfg.sidelobe_margin_db / 10.0), self.beat_hz,
                float(cfg.beat_to_range_m(1.0)), _SPLIT_FACE_WIDTH_M, _SPLIT_FACE_DIFFUSE)
            g_split[gg] = n_src == 2
            # Each echo of a split gets its own beat (its own range and rate); echoes of
            # different beats get both beats and angles jointly (RELAX), so that neither
            # keeps a share of the other's (at one beat, the nulled beams already give
            # each its own). An echo whose own beat lies more than a bin from its group's
            # is the leak of another bin's echo (which that bin's group reports): not
            # this group's.
            parts.append(fmcw_kernels.split_echoes(
                x, gg, fi_sus, nu_sus, n_src, src_u, src_snr, g.width_deg[gg],
                self.beamwidth_deg, self._elem, self._time, _SPLIT_BEAT_GRID_BINS, t_step,
                u_step, _SPLIT_RELAX_ITERATIONS, _SPLIT_RELAX_MIN_BINS, _SPLIT_MAX_BEAT_OFFSET,
                self.processing_gain, self.noise_power, _SPLIT_TONE_GRID_BINS,
                _SPLIT_TONE_MIN_SEP_BINS, self._tone_threshold, _SPLIT_TONE_MIN_FRACTION,
                _SPLIT_TONE_ANGLE_MIN_BINS, self._tone_model_threshold,
                _SPLIT_TONE_MAX_CANCELLATION, _SPLIT_TONE_MAX_SHIFT_BINS,
                _SPLIT_TONE_MIN_COHERENCE, *self._row_beats(nb, g, g_nu, status)))
        grp, e_nu, e_u, e_snr, e_width, e_split = (
            parts[0] if len(parts) == 1 else (np.concatenate(c) for c in zip(*parts, strict=True)))
        echoes = EchoTable(group=grp, frame=g.frame[grp], interval=g.interval[grp], nu=e_nu,
                           u=e_u, snr=e_snr, width_deg=e_width, split=e_split)
        drop = self._echo_sidelobes(echoes, g)
        if drop.any():  # most cycles drop none: the table as it is
            echoes = echoes.take(~drop)
        return echoes, GroupFit(nu=g_nu, u=g_u, snr=g_snr, split=g_split, sub_deg=g_sub)

    @staticmethod
    def _row_beats(nb: int, g: GroupTable, g_nu: np.ndarray,
                   status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The refined beats of the groups with an echo, by (frame, interval) row:
        row r's are beats[start[r]:start[r + 1]] (groups are in row order;
        radar.fmcw_kernels.row_beats)."""
        return fmcw_kernels.row_beats(g.frame, g.interval, status, g_nu, nb)

    # ------------------------------------------------------------- pairing
    def _pair_and_measure(self, e, nb: int, power: np.ndarray, want_pairs: bool = False):
        """Pair up and down echoes per frame, then range and speed from the paired beats.

        Returns the detections per frame and, if ``want_pairs``, the (up, down)
        echo indices of each frame's detections (else None).
        """
        cfg = self.config
        # Repeats of a stronger echo (same frame, interval, about the same beat and
        # angle) are dropped: a split group's echo found again by a neighbour, or one
        # target whose peaks straddle two bins (strongest first, ties by index).
        beat, ang, level_db, up, dn, cu, cd, su, sd = fmcw_pairing.pairing_echoes(
            e.frame, e.interval, e.nu, e.u, e.snr, cfg.sample_rate_hz, nb,
            self._unique_tol_hz, self._unique_tol_deg)
        fu = e.frame[up]
        by_angle = cfg.pairing == "angle"
        # The up x down candidates within each frame that pass the gates. The angle
        # tolerance widens for weak echoes (their angle noise), and the two halves of
        # one object carry about the same power (its fluctuation is common to both
        # intervals).
        ci, cj, a, b, cost, speed = fmcw_pairing.pair_candidates(
            up, dn, e.frame, nb, beat, ang, e.snr, level_db, e.width_deg, C_MPS,
            self._range_denom, cfg.min_range_m, self._pair_max_range_m,
            by_angle, cfg.pair_angle_tolerance_deg, _PAIR_ANGLE_SIGMAS, _ANGLE_NOISE_DEG**2,
            _PAIR_MAX_LEVEL_DB, _PAIR_LEVEL_SCALE_DB, _PAIR_WIDTH_SCALE_DEG, self._speed_denom)
        if by_angle:
            stat, s_frame = self._stationary_consistent(e.frame[a], speed, nb,
                                                        e.snr[a], e.snr[b])
            # A pair that takes an echo from a stationary-consistent rival that matches
            # at least as well (angle, level) costs more: among competing pairings of
            # posts, the one whose pairs each fit the stationary world wins, even
            # against two pairs of lower total cost (a mispair of neighbouring posts'
            # halves). A moving target's own pair matches better than a chance
            # consistent mix of its echo with a post's, so it is not penalised.
            rival = fmcw_pairing.stationary_rivals(ci, cj, cost, stat, up.size, dn.size)
            cost = cost - _STATIONARY_BONUS * stat + _STATIONARY_RIVAL_PENALTY * rival
            # A stationary object's echo whose partner the other map holds below the
            # detection threshold is no mover's: it pairs with nothing else.
            if np.isfinite(s_frame).any():
                lone = self._lone_stationary_halves(e, up, dn, beat, ang, s_frame, power)
                keep = stat | ~(lone[a] | lone[b])
                ci, cj, a, b, cost = ci[keep], cj[keep], a[keep], b[keep], cost[keep]
            # One least-cost assignment per frame over its up and down echoes, each
            # free to stay unpaired (radar.fmcw_pairing.assign_pairs).
            pick = fmcw_pairing.assign_pairs(ci, cj, cost, fu, su, sd, cu, cd, _PAIR_NO_PAIR_COST)
        else:
            # Beat-frequency rank within the frame, up against down.
            ru = np.empty(up.size, int)
            ou = np.lexsort((beat[up], fu))
            ru[ou] = np.arange(up.size) - su[fu[ou]]
            rd = np.empty(dn.size, int)
            fdn = e.frame[dn]
            od = np.lexsort((beat[dn], fdn))
            rd[od] = np.arange(dn.size) - sd[fdn[od]]
            pick = np.nonzero(ru[ci] == rd[cj])[0]
        pa, pb, rng_m, rate, az, snr_db, beat_up, beat_down, cuts = fmcw_pairing.measure_pairs(
            a[pick], b[pick], e.frame, nb, beat, e.u, e.snr, C_MPS, self._range_denom,
            self._speed_denom)
        split = e.split[pa] | e.split[pb]
        cuts = cuts.tolist()
        # The kernel's own float64 columns, sliced per frame (no re-validation).
        if nb == 1:
            dets = [Detections.of_arrays(rng_m, rate, az, snr_db, {
                "beat_up_hz": beat_up, "beat_down_hz": beat_down, "split": split})]
        else:
            dets = [Detections.of_arrays(rng_m[s], rate[s], az[s], snr_db[s], {
                "beat_up_hz": beat_up[s], "beat_down_hz": beat_down[s], "split": split[s]})
                for s in (slice(lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True))]
        if not want_pairs:
            return dets, None
        pairs = [list(zip(pa[lo:hi].tolist(), pb[lo:hi].tolist(), strict=True))
                 for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)]
        return dets, pairs

    def _stationary_consistent(self, frame: np.ndarray, speed: np.ndarray, nb: int,
                               snr_up: np.ndarray, snr_down: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """Candidate pairs consistent with the frame's stationary world (radar-internal).

        A stationary object seen at azimuth theta closes at v_ego cos(theta), so
        the correct pairs of all the posts, parked cars and signs of a frame
        share one value of s = -rate / cos(theta) (the ego speed), while a
        mispairing of two neighbouring posts is off by the range difference's
        beat (a 10 m gap: about 6 m/s). s is histogrammed over the frame's
        candidates (0.25 m/s bins, summed over three); a peak of at least
        ``_STATIONARY_MIN_VOTES`` is the stationary world (its mean s is the
        frame's estimate of the ego speed, from the radar's own echoes: the radar
        is not told the ego speed), and candidates whose s lies within their
        own noise of it are marked, to be preferred in the assignment: the
        tolerance is ``_STATIONARY_TOL_MPS`` (the estimate's own spread) and
        ``_STATIONARY_SIGMAS`` standard deviations of the candidate's rate (the
        Cramer-Rao bound of its two beats at their SNRs, ``snr_up`` and
        ``snr_down``, times ``_RATE_NOISE_FACTOR`` for the neighbours' leakage)
        added in quadrature, so a weak post's correct pair is recognised while
        a mispair of neighbouring posts (several m/s off) is not. Moving targets
        are not affected, as their pairs do not fall into the peak. ``speed``
        is each candidate's s (fmcw_pairing.pair_candidates). Returns the flags
        per candidate and each frame's stationary speed (NaN: none).
        """
        cfg = self.config
        sigma_fd = 0.5 * np.sqrt(self._beat_var_snr / np.maximum(snr_up, 1.0)
                                 + self._beat_var_snr / np.maximum(snr_down, 1.0))
        sigma_rate = _RATE_NOISE_FACTOR * cfg.doppler_to_speed_mps(sigma_fd)
        tol = np.sqrt(_STATIONARY_TOL_MPS**2 + (_STATIONARY_SIGMAS * sigma_rate) ** 2)
        return fmcw_pairing.stationary_consistent(
            frame, speed, nb, _STATIONARY_BIN_MPS, _STATIONARY_MAX_MPS, _STATIONARY_MIN_VOTES,
            np.ascontiguousarray(tol, np.float64))

    def _lone_stationary_halves(self, e: EchoTable, up: np.ndarray, dn: np.ndarray,
                                beat: np.ndarray, ang: np.ndarray, s_frame: np.ndarray,
                                power: np.ndarray) -> np.ndarray:
        """Echoes (bool per echo) that are one half of a stationary object whose other
        half lies below the detection threshold (radar.fmcw_pairing.lone_stationary_halves).

        In a frame with a stationary world (speed s), an echo at azimuth theta,
        were it stationary, has its partner 2 fd(s cos theta) up (an up echo)
        or down (a down echo) in the other interval. When the map holds a
        significant level there (``_CONFIRM_PFA``: the beat and angle are
        predicted, so a lower threshold than detection's) that no echo of that
        interval explains, the echo is that object's: a near-threshold post
        whose other half fell below the threshold, which would otherwise pair
        with another post's lone half into a ghost between them.
        """
        cfg = self.config
        idx = np.concatenate([up, dn])
        idx = idx[np.argsort(e.frame[idx], kind="stable")]
        out = np.zeros(len(e), bool)
        if idx.size == 0:
            return out
        s = s_frame[e.frame[idx]]
        fd = cfg.speed_to_doppler_hz(s * np.cos(np.radians(ang[idx])))
        partner = beat[idx] + np.where(e.interval[idx] == 0, 2.0, -2.0) * fd
        beam = np.clip(np.rint((ang[idx] - cfg.beam_min_deg) / cfg.beam_step_deg), 0,
                       self.beam_angles_deg.size - 1).astype(np.int64)
        out[idx] = fmcw_pairing.lone_stationary_halves(
            power, e.frame[idx], e.interval[idx], (beat[idx] - self.beat_hz[0]) / cfg.bin_hz,
            (partner - self.beat_hz[0]) / cfg.bin_hz, beam, e.u[idx], e.snr[idx],
            _CONFIRM_TOL_BINS, math.sin(math.radians(self.beamwidth_deg)),
            -math.log(_CONFIRM_PFA), self.threshold * _CONFIRM_MAX_OVER_THRESHOLD,
            _CONFIRM_MAX_RATIO)
        return out

    # -------------------------------------------------------- intermediate
    def _intermediate(self, f: int, power: np.ndarray, pk: PeakTable, label: np.ndarray,
                      g: GroupTable, fit: GroupFit, e: EchoTable,
                      pairs: list[tuple[int, int]]) -> FmcwIntermediate:
        """Frame ``f``'s intermediate products from the batch's tables."""
        cfg = self.config
        # Maps as (beams, bins), the way the patent draws them.
        to_db = np.ascontiguousarray(
            10.0 * np.log10(np.maximum(power[f].transpose(0, 2, 1), 1e-30)))
        # Peaks in (frame, interval, beam, bin) order, as the maps are drawn.
        by_beam = np.lexsort((pk.bin, pk.beam, pk.interval, pk.frame))
        pk, label = pk.take(by_beam), label[by_beam]
        peaks = []
        for i in range(2):
            sel = (pk.frame == f) & (pk.interval == i)
            peaks.append(np.column_stack([pk.beam[sel], pk.bin[sel],
                                          10.0 * np.log10(pk.level[sel])]))
        gids = np.nonzero(g.frame == f)[0]
        gmap = {int(q): p for p, q in enumerate(gids)}

        def deg(u):
            return float(np.degrees(np.arcsin(u))) if np.isfinite(u) else math.nan

        def db(p):
            return float(10.0 * np.log10(p)) if np.isfinite(p) and p > 0 else math.nan

        groups = []
        for q in gids:
            sel = label == q
            groups.append(PeakGroup(
                interval=INTERVALS[g.interval[q]],
                beams=pk.beam[sel], bins=pk.bin[sel],
                levels_db=10.0 * np.log10(pk.level[sel]),
                typical_beam=int(g.beam[q]),
                typical_angle_deg=float(self.beam_angles_deg[g.beam[q]]),
                left_edge_deg=float(g.left_deg[q]), right_edge_deg=float(g.right_deg[q]),
                width_deg=float(g.width_deg[q]),
                beat_hz=float(fit.nu[q] * cfg.sample_rate_hz),
                angle_deg=deg(fit.u[q]),
                level_db=db(fit.snr[q]),
                sidelobe=bool(g.sidelobe[q]),
                split=bool(fit.split[q]),
                subtraction_angle_deg=float(fit.sub_deg[q]),
            ))
        eids = np.nonzero(e.frame == f)[0]
        emap = {int(q): p for p, q in enumerate(eids)}
        echoes = tuple(
            Echo(
                interval=INTERVALS[e.interval[q]], group=gmap[int(e.group[q])],
                beat_hz=float(e.nu[q] * cfg.sample_rate_hz),
                angle_deg=deg(e.u[q]), snr_db=db(e.snr[q]),
                width_deg=float(e.width_deg[q]),
            )
            for q in eids
        )
        return FmcwIntermediate(
            beam_angles_deg=self.beam_angles_deg.copy(), beat_hz=self.beat_hz.copy(),
            power_db_up=to_db[0], power_db_down=to_db[1],
            threshold_db=10.0 * math.log10(self.threshold),
            peaks_up=peaks[0], peaks_down=peaks[1], groups=tuple(groups), echoes=echoes,
            pairs=tuple((emap[a], emap[b]) for a, b in pairs),
        )


def _parabolic(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Vertex offset (in samples, within +-0.5) of the parabola through (-1, a), (0, b), (1, c)."""
    den = a - 2.0 * b + c
    off = np.where(den < 0.0, 0.5 * (a - c) / np.where(den < 0.0, den, -1.0), 0.0)
    return np.clip(off, -0.5, 0.5)


register_radar("fmcw_dbf",
               lambda faults=None, **kw: FmcwDbfRadar(FmcwDbfConfig(**kw), faults=faults))
