"""A track's height from its echo level against range: the "overhead / drivable" flag.

The radar has one elevation beam and measures no elevation angle, but it
knows its own antenna pattern and mount height. An object's echo, normalised
for range (the level L = SNR + 40 log10 R, in dB), is its RCS plus the
two-way elevation gain at its elevation angle, asin(dz / R) with dz its
height above the mount. A car's return centre sits on the beam axis: its
level stays flat, on average, as the ego closes in. An overhead structure (a
sign gantry, a bridge: 4.5 m and more above the road) sits ever farther off
the axis: its level falls along the beam's own curve, -6.02 (theta / half
beamwidth)^2 dB two way for the Gaussian beam, down to the sidelobe floor.

Model. Height hypotheses z_k above the road (``height_grid``); under each,
the residual r_k = L - G(asin((z_k - mount) / R)) is the object's RCS plus
fluctuation (Rician per cycle, glint), i.e. constant plus noise of about
``level_sigma_db``. Each track keeps, per hypothesis, the sums of its
residuals (weight, sum, sum of squares), so the sum of squared errors about
the best constant, SSE_k, is a recursive statistic of its whole history. The
evidence is the log-likelihood ratio of the best overhead hypothesis
(z >= ``overhead_min_height_m``) against the best road-level one
(z <= ``road_max_height_m``: cars, trucks, a plate on the road):
(min_road SSE - min_overhead SSE) / (2 sigma^2). A track is flagged overhead
only on strong evidence: at least ``min_samples`` levels, the evidence at
least ``threshold``, and a fall along the best overhead curve of at least
``min_fall_db`` across the ranges seen (a fall of many dB over a span of
range, never one cycle).

Robustness, where a fall could be faked. A deep fade or a noise burst (a
level far below the fit) would look like a fall: a residual more than
``clip_sigmas`` sigma below its hypothesis' running mean counts only as that
much. A level far above what the overhead curve predicts is never a fade: a
car emerging from occlusion (a cut-out), a car under the structure, a
track that took another object's detections. When the newest level is more
than ``jump_db`` above the best overhead fit, the track's evidence restarts
from that level (and so is not overhead). A car's level that rose from
censoring at long range (only its peaks detected near the threshold) falls
a few dB at most and then stays flat where the overhead curve keeps falling
by tens of dB: the evidence then goes negative.

What it can and cannot tell. It tells a structure well above the road from
a road-level object once the structure's level has fallen along the beam,
i.e. once the ego has closed from about 100 m to 60 m (5 m above the mount
with the 6 deg beam: -5.5 dB at 100 m, -15 dB at 60 m, -22 dB at 50 m). It
cannot tell anything at long range, where every hypothesis predicts nearly
the same level (the brake decisions of a fast ego or an early-braking rule
come before that), nor a low object on the road (a steel plate, 0.5 m below
the mount) from a car before a few metres: the plate's fade is 1.4 dB at
20 m and 5.6 dB at 10 m, inside a car's fluctuation. It assumes the radar's
pattern and mount are as configured (a misaligned radar, tilted in
elevation, shifts every curve); a radar whose echo ignores height (the
simulated multi-frequency CW and dual-antenna radars) shows no fall, so
nothing is flagged.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from radar.fmcw_synthesis import elevation_power_gain

#: Columns of a track's evidence row after the 3 sums per hypothesis (k = hypotheses):
#: largest and smallest range seen, the evidence, the height estimate, the flag.
_R_MAX, _R_MIN, _EVIDENCE, _HEIGHT, _FLAG = 0, 1, 2, 3, 4
N_TAIL = 5
#: Hypothesis classes: road level, in between (neither side of the test), overhead.
ROAD, BETWEEN, OVERHEAD = 0, 1, 2
#: ``par`` entries: half beamwidth (rad), two-way sidelobe floor (dB, < 0), level sigma
#: (dB), evidence threshold, minimum fall (dB), jump (dB), clip (sigmas), minimum samples,
#: mount height (m).
(P_HALF, P_FLOOR, P_SIGMA, P_THRESHOLD, P_MIN_FALL, P_JUMP, P_CLIP, P_MIN_SAMPLES,
 P_MOUNT) = range(9)
N_PAR = 9


def n_columns(n_hypotheses: int) -> int:
    """Width of a track's evidence row for ``n_hypotheses`` heights."""
    return 3 * n_hypotheses + N_TAIL


@njit(cache=True)
def two_way_gain_db(height_above_mount_m: float, range_m: float, half_rad: float,
                    floor_db: float) -> float:
    """Two-way elevation gain (dB, <= 0) of a return ``height_above_mount_m`` above the
    mount at slant range ``range_m``: the Gaussian beam, not below ``floor_db``."""
    s = abs(height_above_mount_m) / range_m
    theta = math.pi / 2.0 if s >= 1.0 else math.asin(s)
    # Two way: the one-way power gain squared, i.e. 20 log10 of it; the floor likewise.
    one_way_floor = 10.0 ** (floor_db / 20.0)
    return 20.0 * math.log10(elevation_power_gain(theta, half_rad, one_way_floor))


@njit(cache=True)
def _restart(row: np.ndarray, range_m: float, level_db: float, z: np.ndarray,
             par: np.ndarray) -> None:
    k = z.size
    for h in range(k):
        r = level_db - two_way_gain_db(z[h] - par[P_MOUNT], range_m, par[P_HALF], par[P_FLOOR])
        row[3 * h], row[3 * h + 1], row[3 * h + 2] = 1.0, r, r * r
    t = 3 * k
    row[t + _R_MAX] = row[t + _R_MIN] = range_m
    row[t + _EVIDENCE] = 0.0
    row[t + _HEIGHT] = math.nan
    row[t + _FLAG] = 0.0


@njit(cache=True)
def start(row: np.ndarray, range_m: float, snr_db: float, z: np.ndarray,
          par: np.ndarray) -> None:
    """A new track's evidence from its first detection (slant range, SNR)."""
    _restart(row, range_m, snr_db + 40.0 * math.log10(range_m), z, par)


@njit(cache=True)
def _best(row: np.ndarray, z: np.ndarray, cls: np.ndarray, want: int) -> tuple:
    """(SSE, index) of the best-fitting hypothesis of class ``want`` (-1: any)."""
    best, idx = math.inf, -1
    for h in range(z.size):
        if want >= 0 and cls[h] != want:
            continue
        w, s1, s2 = row[3 * h], row[3 * h + 1], row[3 * h + 2]
        sse = max(s2 - s1 * s1 / w, 0.0)
        if sse < best:
            best, idx = sse, h
    return best, idx


@njit(cache=True)
def add(row: np.ndarray, range_m: float, snr_db: float, z: np.ndarray, cls: np.ndarray,
        par: np.ndarray) -> None:
    """Add one cycle's level (the track's strongest detection) and update the flag."""
    k = z.size
    t = 3 * k
    level = snr_db + 40.0 * math.log10(range_m)
    half, floor, mount = par[P_HALF], par[P_FLOOR], par[P_MOUNT]
    _, ho = _best(row, z, cls, OVERHEAD)
    if ho >= 0:
        mean_o = row[3 * ho + 1] / row[3 * ho]
        predicted = mean_o + two_way_gain_db(z[ho] - mount, range_m, half, floor)
        if level - predicted > par[P_JUMP]:
            _restart(row, range_m, level, z, par)
            return
    lo = par[P_CLIP] * par[P_SIGMA]
    for h in range(k):
        r = level - two_way_gain_db(z[h] - mount, range_m, half, floor)
        mean = row[3 * h + 1] / row[3 * h]
        if r < mean - lo:
            r = mean - lo
        row[3 * h] += 1.0
        row[3 * h + 1] += r
        row[3 * h + 2] += r * r
    row[t + _R_MAX] = max(row[t + _R_MAX], range_m)
    row[t + _R_MIN] = min(row[t + _R_MIN], range_m)
    sse_road, _ = _best(row, z, cls, ROAD)
    sse_over, ho = _best(row, z, cls, OVERHEAD)
    _, hall = _best(row, z, cls, -1)
    evidence = (sse_road - sse_over) / (2.0 * par[P_SIGMA] * par[P_SIGMA])
    row[t + _EVIDENCE] = evidence
    enough = row[0] >= par[P_MIN_SAMPLES]
    row[t + _HEIGHT] = z[hall] if enough else math.nan
    fall = (two_way_gain_db(z[ho] - mount, row[t + _R_MAX], half, floor)
            - two_way_gain_db(z[ho] - mount, row[t + _R_MIN], half, floor))
    row[t + _FLAG] = 1.0 if (enough and evidence >= par[P_THRESHOLD]
                             and fall >= par[P_MIN_FALL]) else 0.0


@njit(cache=True)
def samples(row: np.ndarray) -> float:
    """How many levels the evidence holds (every hypothesis counts the same)."""
    return row[0]


@njit(cache=True)
def evidence(row: np.ndarray, k: int) -> float:
    return row[3 * k + _EVIDENCE]


@njit(cache=True)
def height(row: np.ndarray, k: int) -> float:
    return row[3 * k + _HEIGHT]


@njit(cache=True)
def flagged(row: np.ndarray, k: int) -> bool:
    return row[3 * k + _FLAG] > 0.5


def hypothesis_classes(z: np.ndarray, road_max_m: float, overhead_min_m: float) -> np.ndarray:
    """The class (``ROAD``, ``BETWEEN``, ``OVERHEAD``) of each height in ``z``."""
    return np.where(z <= road_max_m, ROAD, np.where(z >= overhead_min_m, OVERHEAD, BETWEEN))
