"""Multi-target tracking: radar detections in, tracks out (one update per radar cycle).

Model. A constant-velocity state (x, y, vx, vy) in the ego frame (relative
position and velocity), measured as (range, range rate, azimuth) through an
extended Kalman filter (EKF). The EKF is the right tool here: the measurement
is only mildly nonlinear at automotive geometry (azimuth noise ~0.003 rad), its
Jacobian is closed form and cheap, and the range rate - the best measured
quantity - cannot be turned into a linear converted measurement. A UKF would
cost ~9 sigma points per track for no accuracy gain at this noise level.

Process noise is white acceleration (filterpy's ``Q_discrete_white_noise``)
that adapts to manoeuvres: a quiet level keeps constant-speed tracks smooth,
and when a track's filtered normalised innovation squared (NIS) rises above a
threshold - a lead that starts braking, or the ego braking, both of which
change the relative velocity - a manoeuvre level is added for that update, so
the track follows within a few cycles instead of lagging (Bar-Shalom's
adjustable process noise). Gates use the manoeuvre level so that a target
that starts to brake is not gated out before the filter reacts.

Detections without azimuth (multi-frequency CW radar, NaN azimuth) start
range-only tracks: the same state with x = range, vx = range rate and the
lateral part (y, vy) zero and unobserved (zero rows and columns in the
covariance, no lateral process noise); ``has_azimuth`` is False. A range-only
track that later receives a detection with azimuth is re-initialised from it
(keeping its id) and becomes a full track; a full track that receives a
detection without azimuth is updated in range and range rate only.

Association: chi-square gates (threshold from ``gate_probability`` through
``scipy.stats.chi2``) on the innovation of every track x detection pair,
evaluated at once with numpy; global nearest neighbour with
``scipy.optimize.linear_sum_assignment`` on the cost d^2 + ln|S|. Track
management: M-of-N confirmation within a track's first N cycles, coasting
through up to ``max_coast_misses`` consecutive misses, deletion, stable ids.
Detections inside an existing track's gate never start a new track (no
duplicate tracks from a target that returns two detections). A car's rear face
returns one or two detections per cycle from anywhere across it (the radar
resolves its halves inside ~50 m); the gated detections a track did not get
from the assignment join the one it did, and the track is updated with their
mean (the face's centroid), nearest-track first. Updating with the assigned
detection alone would lock a track onto one half of the car: near the ego, a
50 % overlap target's track then sat 0.5 m off its centre line, outside a
1.2 m path corridor.

Height. Every track also weighs its strongest detection's echo level
against range under the radar's own elevation pattern and mount height
(``radar.elevation_evidence``: what it can and cannot tell is stated
there): ``Tracks.height_m`` is the best-fitting return height,
``Tracks.overhead_evidence`` the log-likelihood ratio of a structure above
the road (a gantry, a bridge) against a road-level object, and
``Tracks.overhead`` that evidence where it is strong. The evidence never
changes a track's kinematics; a flagged track is only allowed to coast
longer, through the fade it is expected to show as it leaves the beam.

Compiled. The tracks live in fixed-capacity arrays, and each stage - the
EKF's predict and linearisation over all tracks (radar/ekf.py), the gates,
the extent cap, the join of extra detections, the correction, management,
births and merging - is a numba function over all of them. One compiled call
(``_step``) runs a whole cycle, the assignment included
where the gates' conflicts are stars (``_assign_stars``: a car's two
detections in one track's gate); only where they are not does it stop after
gating, for scipy's ``linear_sum_assignment``, and a second call
(``_finish_step``, around ``_finish``) completes the cycle. A compiled call
costs a dispatch per argument and a boxing per returned array, so the state
(tracks, EKF cache, parameters) lives in three flat buffers (``_TrackStore``)
that the call cuts into its named arrays (``_views``).
filterpy supplies the process-noise model and is the reference the tests
check the filter against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import njit
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from radar import elevation_evidence as elev
from radar.base import MeasurementNoise
from radar.detections import Detections
from radar.ekf import (
    inverse_sym,
    measurement_variance,
    new_update_scratch,
    predict_all,
    update_one,
    white_accel_q,
    wrap_angle,
)
from radar.validation import require_int, require_positive, require_range

_OWNER = "TrackerConfig"
_BIG_COST = 1e9


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings; every field validated at construction.

    Measurement noise (one sigma) defaults suit a good 77 GHz FMCW radar; the
    environment sets them per radar from ``RadarFrontEnd.measurement_noise``
    (``TrackerConfig.for_radar``). The range and azimuth sigmas each have a
    floor and an SNR part given at 100 m that grows as R^2
    (``range_sigma_at_100m_m``, ``azimuth_sigma_at_100m_deg``; 0 by default).
    ``extent_sigma_m`` is the lateral spread
    of a car's detections about its centre line: a radar that resolves a
    1.8 m rear face returns one or two detections per cycle anywhere across it
    (and, through glint, up to a metre beyond its edges), so one detection's
    azimuth variance is sigma_az^2 + (extent_sigma_m / R)^2 (the fmcw_dbf radar
    measured: 0.5-1.1 m RMS at 15-50 m, where it resolves the face; 0.05-0.2 m
    beyond 55 m, where it does not). With the radar's angle noise alone (0.08 m
    at 30 m) the filter takes each detection for the car's centre: its lateral
    speed swings by metres per second and detections from the other side of
    the same car fall outside the gate and start phantom tracks. The extent
    is bounded, not Gaussian: two detections of one car are never more than
    ``max_lateral_innovation_m`` apart laterally (its width plus glint), so a
    detection farther than that from a track's predicted lateral position is
    outside its gate whatever the chi-square test says (without the bound a
    young track, whose lateral gate spans +-4 m, took the detections of two
    parked cars 6.3 m apart in turn and sat between them, in the ego's path).

    Near the ego the radar's field of view (``fov_half_angle_deg`` each side
    of boresight; the default is the FMCW-DBF radar's, ``radar.fmcw.FmcwDbfConfig``)
    is narrower than a face (``face_width_m``, a car's) inside 5.1 m: a
    centred car's face fills it, and an offset car shows only its inner part.
    Its detections are then of the visible part, and a track is measured at
    that part's centroid (``radar.ekf.face_view``, blending into the point
    model out to 6.4 m): where the view is filled the bearing says nothing of
    the lateral offset, and where it clips one side it says half.
    Measured as the face's centre instead, a lead followed 1.7 m behind,
    reported at 0.0 deg every cycle, slid round its range circle to -1.3 rad
    (the azimuth's weight there, through the extent term, was nil, and the
    range rate's lateral terms moved it); measured by its azimuth alone, a 50 %
    overlap lead's track was pulled inwards to the visible part. Zero
    ``face_width_m`` is the point model everywhere. Where the face fills the
    view (inside 2.6 m for a car up to 0.5 m off centre), no measurement sees
    the lateral state: it is considered, not estimated (Schmidt-Kalman, as
    for a detection without angle), and its lateral speed, which nothing can
    check there, relaxes to zero, each such update adding the pseudo-measurement
    vy = 0 with sigma ``blind_lateral_speed_sigma_mps`` (road users move along
    the road): a track that entered the view at a stale 0.13 m/s drifted
    0.6 m aside in 4 s without it.

    ``process_accel_sigma_mps2`` is the quiet white-acceleration level per
    axis; ``maneuver_accel_sigma_mps2`` the level used while a manoeuvre is
    detected, i.e. while the track's exponentially
    averaged NIS per measurement dimension (weight ``maneuver_nis_smoothing``
    on the newest value) exceeds ``maneuver_nis_threshold`` (its expected
    value is 1 without a manoeuvre). ``init_lateral_speed_sigma_mps`` is the
    prior on a new track's lateral speed (its longitudinal speed follows from
    the range rate). Confirmation: ``confirm_m`` hits within the first
    ``confirm_n`` cycles; a confirmed track is deleted after more than
    ``max_coast_misses`` consecutive misses. d theta / dR is reported as 0
    while |dR/dt| < ``dtheta_dr_min_range_rate_mps``.

    Merging: two tracks with azimuth closer than ``merge_lateral_m`` laterally
    (less than a car's width: two road users side by side cannot be), within
    ``merge_range_m`` in range and ``merge_range_rate_mps`` in range rate are
    one object (a car's two halves, tracked from the cycle both were first
    seen); they become one track, the older, with the moment-preserving merge
    of the two estimates. Zero disables merging.

    Overhead evidence (``radar.elevation_evidence``): the radar's elevation
    pattern as the radar declares it (``elevation_beamwidth_deg`` -3 dB one
    way, Gaussian, floor ``elevation_sidelobe_db`` one way, ``mount_height_m``;
    the defaults are the FMCW-DBF radar's, ``radar.fmcw.FmcwDbfConfig``), the
    level's per-cycle fluctuation ``level_sigma_db``, the height classes
    (road up to ``road_max_height_m``, overhead from ``overhead_min_height_m``)
    and the decision: log-likelihood ratio >= ``overhead_evidence_threshold``,
    at least ``overhead_min_samples`` levels and a fall of at least
    ``overhead_min_fall_db`` along the overhead curve; a level more than
    ``level_jump_db`` above the overhead fit restarts the evidence, one more
    than ``level_clip_sigmas`` sigma below a fit counts as that much. A track
    flagged overhead is expected to fade below the detection threshold as it
    leaves the beam, and to return on the sidelobe floor: it coasts up to
    ``overhead_max_coast_misses`` misses instead of ``max_coast_misses``.
    """

    range_sigma_m: float = 0.1
    range_rate_sigma_mps: float = 0.1
    azimuth_sigma_deg: float = 0.15
    range_sigma_at_100m_m: float = 0.0
    azimuth_sigma_at_100m_deg: float = 0.0
    extent_sigma_m: float = 0.7
    max_lateral_innovation_m: float = 2.5
    face_width_m: float = 1.8
    fov_half_angle_deg: float = 10.0
    blind_lateral_speed_sigma_mps: float = 0.5
    process_accel_sigma_mps2: float = 0.5
    maneuver_accel_sigma_mps2: float = 6.0
    maneuver_nis_threshold: float = 3.0
    maneuver_nis_smoothing: float = 0.25
    gate_probability: float = 0.9995
    confirm_m: int = 3
    confirm_n: int = 4
    max_coast_misses: int = 8
    init_lateral_speed_sigma_mps: float = 2.0
    max_tracks: int = 64
    dtheta_dr_min_range_rate_mps: float = 0.2
    merge_lateral_m: float = 1.5
    merge_range_m: float = 1.0
    merge_range_rate_mps: float = 0.5
    elevation_beamwidth_deg: float = 6.0
    elevation_sidelobe_db: float = 20.0
    mount_height_m: float = 0.5
    level_sigma_db: float = 4.0
    road_max_height_m: float = 3.0
    overhead_min_height_m: float = 4.5
    overhead_evidence_threshold: float = 20.0
    overhead_min_fall_db: float = 10.0
    overhead_min_samples: int = 20
    level_jump_db: float = 8.0
    level_clip_sigmas: float = 2.0
    overhead_max_coast_misses: int = 40

    def __post_init__(self) -> None:
        require_range(_OWNER, "range_sigma_m", self.range_sigma_m, 0.0, 50.0, lo_open=True)
        require_range(
            _OWNER, "range_rate_sigma_mps", self.range_rate_sigma_mps, 0.0, 50.0, lo_open=True
        )
        require_range(_OWNER, "azimuth_sigma_deg", self.azimuth_sigma_deg, 0.0, 30.0, lo_open=True)
        require_range(_OWNER, "range_sigma_at_100m_m", self.range_sigma_at_100m_m, 0.0, 50.0)
        require_range(
            _OWNER, "azimuth_sigma_at_100m_deg", self.azimuth_sigma_at_100m_deg, 0.0, 30.0
        )
        require_range(_OWNER, "extent_sigma_m", self.extent_sigma_m, 0.0, 10.0)
        require_range(
            _OWNER, "max_lateral_innovation_m", self.max_lateral_innovation_m, 0.0, math.inf,
            lo_open=True,
        )
        require_range(_OWNER, "face_width_m", self.face_width_m, 0.0, 10.0)
        require_range(_OWNER, "fov_half_angle_deg", self.fov_half_angle_deg, 0.0, 89.0,
                      lo_open=True)
        require_positive(_OWNER, "blind_lateral_speed_sigma_mps",
                         self.blind_lateral_speed_sigma_mps)
        require_range(
            _OWNER,
            "process_accel_sigma_mps2",
            self.process_accel_sigma_mps2,
            0.0,
            50.0,
            lo_open=True,
        )
        require_range(
            _OWNER,
            "maneuver_accel_sigma_mps2",
            self.maneuver_accel_sigma_mps2,
            float(self.process_accel_sigma_mps2),
            100.0,
        )
        require_positive(_OWNER, "maneuver_nis_threshold", self.maneuver_nis_threshold)
        require_range(
            _OWNER, "maneuver_nis_smoothing", self.maneuver_nis_smoothing, 0.0, 1.0, lo_open=True
        )
        require_range(_OWNER, "gate_probability", self.gate_probability, 0.5, 1.0, hi_open=True)
        require_int(_OWNER, "confirm_n", self.confirm_n, 1, 64)
        require_int(_OWNER, "confirm_m", self.confirm_m, 1, int(self.confirm_n))
        require_int(_OWNER, "max_coast_misses", self.max_coast_misses, 0, 1000)
        require_positive(_OWNER, "init_lateral_speed_sigma_mps", self.init_lateral_speed_sigma_mps)
        require_int(_OWNER, "max_tracks", self.max_tracks, 1, 10_000)
        require_range(
            _OWNER, "dtheta_dr_min_range_rate_mps", self.dtheta_dr_min_range_rate_mps, 0.0, 100.0
        )
        require_range(_OWNER, "merge_lateral_m", self.merge_lateral_m, 0.0, 10.0)
        require_range(_OWNER, "merge_range_m", self.merge_range_m, 0.0, 10.0)
        require_range(_OWNER, "merge_range_rate_mps", self.merge_range_rate_mps, 0.0, 10.0)
        self._validate_elevation()

    def _validate_elevation(self) -> None:
        require_range(_OWNER, "elevation_beamwidth_deg", self.elevation_beamwidth_deg, 1.0, 60.0)
        require_range(_OWNER, "elevation_sidelobe_db", self.elevation_sidelobe_db, 3.0, 80.0)
        require_range(_OWNER, "mount_height_m", self.mount_height_m, 0.1, 3.0)
        require_range(_OWNER, "level_sigma_db", self.level_sigma_db, 0.1, 20.0)
        require_range(_OWNER, "road_max_height_m", self.road_max_height_m, 0.0, 10.0)
        require_range(_OWNER, "overhead_min_height_m", self.overhead_min_height_m,
                      float(self.road_max_height_m), 20.0, lo_open=True)
        require_range(_OWNER, "overhead_evidence_threshold", self.overhead_evidence_threshold,
                      0.0, math.inf, lo_open=True)
        require_range(_OWNER, "overhead_min_fall_db", self.overhead_min_fall_db, 0.0, 80.0)
        require_int(_OWNER, "overhead_min_samples", self.overhead_min_samples, 2, 10_000)
        require_range(_OWNER, "level_jump_db", self.level_jump_db, 0.0, 80.0, lo_open=True)
        require_range(_OWNER, "level_clip_sigmas", self.level_clip_sigmas, 0.0, 10.0,
                      lo_open=True)
        require_int(_OWNER, "overhead_max_coast_misses", self.overhead_max_coast_misses,
                    int(self.max_coast_misses), 1000)

    def height_grid(self) -> np.ndarray:
        """The return heights above the road (m) the overhead evidence weighs: the road
        (0 to ``road_max_height_m``), in between, and up to twice the overhead minimum."""
        return np.arange(0.0, 2.0 * self.overhead_min_height_m + 0.25, 0.5)

    def evidence_parameters(self) -> np.ndarray:
        """The compiled evidence's parameter vector (``radar.elevation_evidence``)."""
        par = np.zeros(elev.N_PAR)
        par[elev.P_HALF] = math.radians(self.elevation_beamwidth_deg) / 2.0
        par[elev.P_FLOOR] = -2.0 * self.elevation_sidelobe_db
        par[elev.P_SIGMA] = self.level_sigma_db
        par[elev.P_THRESHOLD] = self.overhead_evidence_threshold
        par[elev.P_MIN_FALL] = self.overhead_min_fall_db
        par[elev.P_JUMP] = self.level_jump_db
        par[elev.P_CLIP] = self.level_clip_sigmas
        par[elev.P_MIN_SAMPLES] = self.overhead_min_samples
        par[elev.P_MOUNT] = self.mount_height_m
        return par

    @classmethod
    def for_radar(cls, noise: MeasurementNoise, **overrides: Any) -> TrackerConfig:
        """The defaults with a radar's measurement noise (``RadarFrontEnd.measurement_noise``).

        A radar without angle keeps the default azimuth sigma (never used: its
        detections have NaN azimuth and make range-only tracks). ``overrides``
        set any other field.
        """
        if not isinstance(noise, MeasurementNoise):
            raise ValueError(f"noise must be a MeasurementNoise, got {type(noise).__name__}")
        fields_ = {
            "range_sigma_m": noise.range_sigma_m,
            "range_sigma_at_100m_m": noise.range_sigma_at_100m_m,
            "range_rate_sigma_mps": noise.range_rate_sigma_mps,
            "azimuth_sigma_at_100m_deg": noise.azimuth_sigma_at_100m_deg,
            "extent_sigma_m": noise.extent_sigma_m,
            "max_lateral_innovation_m": noise.max_lateral_innovation_m,
            "fov_half_angle_deg": noise.half_field_of_view_deg,
        }
        if noise.azimuth_sigma_deg is not None:
            fields_["azimuth_sigma_deg"] = noise.azimuth_sigma_deg
        return cls(**{**fields_, **overrides})

    @property
    def azimuth_sigma_rad(self) -> float:
        return float(np.radians(self.azimuth_sigma_deg))

    def measurement_variance(self) -> tuple[np.ndarray, np.ndarray]:
        """(floor, growth) of the (range, range rate, azimuth) variances: at range R a
        detection's variance is floor + growth * (R / 100 m)^4 (azimuth: plus the
        extent term of ``azimuth_variance``)."""
        floor = np.array(
            [self.range_sigma_m**2, self.range_rate_sigma_mps**2, self.azimuth_sigma_rad**2]
        )
        growth = np.array(
            [self.range_sigma_at_100m_m**2, 0.0, math.radians(self.azimuth_sigma_at_100m_deg)**2]
        )
        return floor, growth

    def azimuth_variance(self, range_m: float | np.ndarray) -> float | np.ndarray:
        """Variance (rad^2) of one detection's azimuth at ``range_m``: the radar's angle
        noise plus the target's extent, sigma_az(R)^2 + (extent_sigma_m / R)^2."""
        r = np.asarray(range_m)
        floor, growth = self.measurement_variance()
        return floor[2] + growth[2] * (r / 100.0) ** 4 + (self.extent_sigma_m / r) ** 2

    def range_variance(self, range_m: float | np.ndarray) -> float | np.ndarray:
        """Variance (m^2) of one detection's range at ``range_m``."""
        floor, growth = self.measurement_variance()
        return floor[0] + growth[0] * (np.asarray(range_m) / 100.0) ** 4

    def gate_threshold(self, dof: int) -> float:
        """Chi-square gate on the squared Mahalanobis distance for ``dof`` measurements."""
        return float(chi2.ppf(self.gate_probability, dof))


@dataclass(frozen=True)
class Tracks:
    """Tracks after one update: equal-length arrays, one entry per track.

    Confirmed and tentative tracks are both included (filter with
    ``tracks.select(tracks.confirmed)``). Positions and velocities are in the
    ego frame relative to the ego. For a range-only track (``has_azimuth``
    False) x is the range, vx the range rate, and y, vy, azimuth, d theta / dR
    and the lateral covariance rows are 0 (not estimated). ``covariance`` is
    (n, 4, 4) over (x, y, vx, vy); ``age`` counts cycles since birth, ``misses``
    consecutive missed cycles.
    """

    id: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    range_m: np.ndarray
    range_rate_mps: np.ndarray
    azimuth_rad: np.ndarray
    dtheta_dr: np.ndarray
    age: np.ndarray
    hits: np.ndarray
    misses: np.ndarray
    confirmed: np.ndarray
    has_azimuth: np.ndarray
    covariance: np.ndarray
    height_m: np.ndarray | None = None
    overhead_evidence: np.ndarray | None = None
    overhead: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.id)
        for name, fill in (("height_m", np.full(n, np.nan)), ("overhead_evidence", np.zeros(n)),
                           ("overhead", np.zeros(n, bool))):
            if getattr(self, name) is None:
                object.__setattr__(self, name, fill)
        for name in _TRACK_FIELDS:
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"Tracks.{name} must have length {n}, got shape {getattr(self, name).shape}"
                )
        if self.covariance.shape[1:] != (4, 4):
            raise ValueError(
                f"Tracks.covariance must have shape ({n}, 4, 4), got {self.covariance.shape}"
            )

    @classmethod
    def _trusted(cls, *columns: np.ndarray) -> Tracks:
        """Tracks from columns the tracker built consistent (no re-validation)."""
        out = object.__new__(cls)
        out.__dict__.update(zip(_TRACK_FIELDS, columns, strict=True))
        return out

    @classmethod
    def empty(cls) -> Tracks:
        """No tracks (a shared instance: its zero-length arrays hold nothing to change)."""
        return _EMPTY_TRACKS

    def __len__(self) -> int:
        return int(self.id.shape[0])

    def select(self, mask: np.ndarray) -> Tracks:
        """The tracks where ``mask`` (bool or index array) selects."""
        return Tracks(*(getattr(self, f)[mask] for f in _TRACK_FIELDS))

    @property
    def position_sigma_m(self) -> np.ndarray:
        """One-sigma (x, y) position uncertainty, shape (n, 2)."""
        return np.sqrt(np.stack([self.covariance[:, 0, 0], self.covariance[:, 1, 1]], axis=1))

    def as_table(self) -> str:
        """A plain-text table, one row per track."""
        rows = ["    id conf  az  age hits miss   range_m  rate_mps       y_m     vy_mps  az_deg"]
        for i in range(len(self)):
            rows.append(
                f"{self.id[i]:6d} {'Y' if self.confirmed[i] else 'n':>4} "
                f"{'Y' if self.has_azimuth[i] else 'n':>3} {self.age[i]:4d} {self.hits[i]:4d} "
                f"{self.misses[i]:4d} {self.range_m[i]:9.3f} {self.range_rate_mps[i]:9.3f} "
                f"{self.y[i]:9.3f} {self.vy[i]:10.3f} {np.degrees(self.azimuth_rad[i]):7.2f}"
            )
        return "\n".join(rows)


_TRACK_FIELDS = tuple(f.name for f in fields(Tracks))


def _empty_tracks() -> Tracks:
    f = np.zeros(0)
    i = np.zeros(0, dtype=np.int64)
    b = np.zeros(0, dtype=bool)
    c = np.zeros((0, 4, 4))
    for arr in (f, i, b, c):
        arr.setflags(write=False)
    return Tracks(i, f, f, f, f, f, f, f, f, i, i, i, b, b, c, f, f, b)


_EMPTY_TRACKS = _empty_tracks()


#: The packed store's int header: live tracks, cycle, next id, then the sizes the views
#: are cut to (capacity, evidence columns, evidence parameters).
_H_N, _H_CYCLE, _H_NEXT_ID, _H_CAP, _H_EV, _H_EPAR = range(6)
_N_HEAD = 6
_N_PAR, _N_IPAR = 15, 5


class _TrackStore:
    """The tracker's state in three flat buffers (float, int, bool) and its views.

    A compiled call costs a dispatch per argument and a boxing per returned array:
    the whole state (tracks, EKF cache, parameters) goes in as three arrays, and
    ``_views`` cuts them into the named arrays, in compiled code and, once, here.
    Rows 0..n-1 of the track arrays are the live tracks: ``x`` (x, y, vx, vy), ``p``
    the 4 x 4 covariance, ``lat`` 1 with a lateral state and 0 for a range-only
    track, ``nis`` the averaged NIS per measurement dimension; ``ids``, ``born`` (the
    cycle of birth), ``hits`` / ``misses`` counts, ``confirmed`` and ``has_az``
    flags; ``ev`` the overhead evidence (``radar.elevation_evidence``, one row per
    track); ``h``, ``jac``, ``pht``, ``s``, ``dman`` the EKF cache (``radar.ekf.predict_all``).
    """

    def __init__(self, par: np.ndarray, ipar: np.ndarray, q: np.ndarray, dq: np.ndarray,
                 r_model: np.ndarray, epar: np.ndarray, cap: int, n_ev: int) -> None:
        n_float = (_N_PAR + 3 + 3 + 6 + epar.size
                   + cap * (4 + 16 + 1 + 1 + n_ev + 3 + 12 + 12 + 9 + 9))
        self.fbuf = np.zeros(n_float)
        self.ibuf = np.zeros(_N_HEAD + _N_IPAR + 4 * cap, np.int64)
        self.bbuf = np.zeros(2 * cap, np.bool_)
        self.ibuf[_H_CAP], self.ibuf[_H_EV], self.ibuf[_H_EPAR] = cap, n_ev, epar.size
        (self.par, self.q, self.dq, self.r_model, self.epar, self.x, self.p, self.lat,
         self.nis, self.ev, self.h, self.jac, self.pht, self.s, self.dman, self.ipar,
         self.ids, self.born, self.hits, self.misses, self.confirmed,
         self.has_az) = _views(self.fbuf, self.ibuf, self.bbuf)
        self.par[:], self.ipar[:], self.q[:], self.dq[:] = par, ipar, q, dq
        self.r_model[:], self.epar[:] = r_model, epar

    @property
    def n(self) -> int:
        """Live tracks (rows 0..n-1)."""
        return int(self.ibuf[_H_N])


# ------------------------------------------------------------------ compiled kernels


@njit(cache=True)
def _check_measurements(rng: np.ndarray, rate: np.ndarray, az: np.ndarray,
                        snr: np.ndarray) -> tuple:
    """(z (m, 3) with azimuth 0 where NaN, has-azimuth flags, error code).

    Error code 0: valid; 1: a range not finite or <= 0, or a range rate not
    finite; 2: an azimuth infinite or outside [-pi, pi]; 4: an SNR not finite.
    """
    m = rng.shape[0]
    z = np.empty((m, 3))
    has = np.empty(m, np.bool_)
    for j in range(m):
        if not (math.isfinite(rng[j]) and rng[j] > 0.0 and math.isfinite(rate[j])):
            return z, has, 1
        a = az[j]
        has[j] = not math.isnan(a)
        if has[j] and not -math.pi <= a <= math.pi:
            return z, has, 2
        if not math.isfinite(snr[j]):
            return z, has, 4
        z[j, 0], z[j, 1], z[j, 2] = rng[j], rate[j], a if has[j] else 0.0
    return z, has, 0


@njit(cache=True)
def _gate(
    n: int, z: np.ndarray, det_has: np.ndarray, has_az: np.ndarray, misses: np.ndarray,
    h: np.ndarray, s: np.ndarray, dman: np.ndarray, gate2: float, gate3: float,
) -> tuple:
    """Chi-square gates of every track x detection pair: (d2, cost, gated), each (n, m).

    Gate covariance: S plus one manoeuvre step D per cycle since the track's
    last hit, so a target that starts to brake, or one that has coasted, stays
    gated. 3-dof where both track and detection have an azimuth, else 2-dof
    (range, range rate). Cost d^2 + ln|gate covariance| for the assignment.
    """
    m = z.shape[0]
    d2 = np.empty((n, m))
    cost = np.empty((n, m))
    gated = np.zeros((n, m), np.bool_)
    g = np.empty((3, 3))
    ginv = np.empty((3, 3))
    for i in range(n):
        extra = 1.0 + misses[i]
        for a in range(3):
            for b in range(3):
                g[a, b] = s[i, a, b] + extra * dman[i, a, b]
        det3 = inverse_sym(g, 3, ginv)
        logdet3 = math.log(max(det3, 1e-300))
        det2 = g[0, 0] * g[1, 1] - g[0, 1] * g[0, 1]
        for j in range(m):
            e0 = z[j, 0] - h[i, 0]
            e1 = z[j, 1] - h[i, 1]
            if has_az[i] and det_has[j]:
                e2 = wrap_angle(z[j, 2] - h[i, 2])
                dd = (ginv[0, 0] * e0 * e0 + ginv[1, 1] * e1 * e1 + ginv[2, 2] * e2 * e2
                      + 2.0 * (ginv[0, 1] * e0 * e1 + ginv[0, 2] * e0 * e2
                               + ginv[1, 2] * e1 * e2))
                d2[i, j] = dd
                cost[i, j] = dd + logdet3
                gated[i, j] = dd <= gate3
            else:
                dd = (g[1, 1] * e0 * e0 - 2.0 * g[0, 1] * e0 * e1 + g[0, 0] * e1 * e1) / det2
                d2[i, j] = dd
                cost[i, j] = dd + math.log(det2)
                gated[i, j] = dd <= gate2
    return d2, cost, gated


@njit(cache=True)
def _cap(
    gated: np.ndarray, z: np.ndarray, det_has: np.ndarray, has_az: np.ndarray, x: np.ndarray,
    max_lateral_m: float,
) -> None:
    """The extent bound: a detection farther than ``max_lateral_m`` laterally from a
    track's predicted position is outside its gate (both with azimuth)."""
    n, m = gated.shape
    for i in range(n):
        if not has_az[i]:
            continue
        for j in range(m):
            if gated[i, j] and det_has[j]:
                if abs(z[j, 0] * math.sin(z[j, 2]) - x[i, 1]) > max_lateral_m:
                    gated[i, j] = False


@njit(cache=True)
def _unambiguous(gated: np.ndarray) -> bool:
    """True when every track and every detection is in at most one gate."""
    n, m = gated.shape
    col = np.zeros(m, np.int64)
    for i in range(n):
        row = 0
        for j in range(m):
            if gated[i, j]:
                row += 1
                col[j] += 1
        if row > 1:
            return False
    for j in range(m):
        if col[j] > 1:
            return False
    return True


#: Cost gap (d^2 + ln|S| units) below which the two best choices of a star count as
#: tied: ``_assign_stars`` then leaves the assignment to scipy. Scipy's own rounding,
#: at the 1e9 no-gate cost, is about 1e-6.
_STAR_TIE = 1e-3


@njit(cache=True)
def _star_leaf(centre: int, gated: np.ndarray, cost: np.ndarray, by_row: bool,
               count: np.ndarray, others: np.ndarray) -> int:
    """The least-cost leaf of a star (track ``centre``'s gated detections, or with
    ``by_row`` False detection ``centre``'s gating tracks; ``count`` the centres'
    and ``others`` the leaves' numbers of gated pairs), skipping leaves in other
    gates too (another star's); -1 without a leaf, -2 where two conflicts share a
    pair (not a star) or the two best costs lie within ``_STAR_TIE``."""
    n_leaf = gated.shape[1] if by_row else gated.shape[0]
    best, second, leaf = math.inf, math.inf, -1
    for k in range(n_leaf):
        if not (gated[centre, k] if by_row else gated[k, centre]):
            continue
        if others[k] > 1:
            if count[centre] > 1:
                return -2  # two tracks and two detections in one conflict
            continue
        c = cost[centre, k] if by_row else cost[k, centre]
        if c < best:
            best, second, leaf = c, best, k
        elif c < second:
            second = c
    if leaf >= 0 and second - best < _STAR_TIE:
        return -2
    return leaf


@njit(cache=True)
def _assign_stars(gated: np.ndarray, cost: np.ndarray, assigned: np.ndarray) -> bool:
    """The global-nearest-neighbour assignment where every set of conflicting gates is
    a star: one track gating several detections that no other track gates (the two
    halves of a car), or one detection in several tracks' gates that gate nothing
    else. The optimum then gives each star's centre its least-cost leaf, and every
    other gated pair is alone. Fills ``assigned`` and returns True; returns False
    (``assigned`` undefined) where a conflict is not a star or a star's two best
    costs lie within ``_STAR_TIE`` (scipy's ``linear_sum_assignment`` decides)."""
    n, m = gated.shape
    row = np.zeros(n, np.int64)
    col = np.zeros(m, np.int64)
    for i in range(n):
        for j in range(m):
            if gated[i, j]:
                row[i] += 1
                col[j] += 1
    for i in range(n):
        # A track's detections; those in other gates too are their detection's star.
        assigned[i] = _star_leaf(i, gated, cost, True, row, col) if row[i] else -1
        if assigned[i] == -2 or (row[i] > 1 and assigned[i] < 0):
            return False
    for j in range(m):
        if col[j] > 1:
            i = _star_leaf(j, gated, cost, False, col, row)
            if i < 0:
                return False
            assigned[i] = j
    return True


@njit(cache=True)
def _join(
    assigned: np.ndarray, gated: np.ndarray, d2: np.ndarray, z: np.ndarray,
    det_has: np.ndarray, has_az: np.ndarray, snr: np.ndarray,
) -> tuple:
    """Each track's measurement: its assigned detection and the joining ones, averaged.

    A gated detection no track was assigned joins the assigned track it is
    nearest to (smallest d^2) among those of the same angle status (track and
    its assigned detection both with azimuth, or both without); the track is
    updated with the mean (the face's centroid; azimuths averaged as
    differences from the assigned one). Returns (zt (n, 3), births (bool, m):
    detections outside every gate, level (n, 2): range and SNR of the track's
    strongest detection, its assigned or a joining one).
    """
    n, m = gated.shape
    taken = np.zeros(m, np.bool_)
    for i in range(n):
        if assigned[i] >= 0:
            taken[assigned[i]] = True
    owner = np.empty(m, np.int64)
    births = np.ones(m, np.bool_)
    for j in range(m):
        owner[j] = -1
        best = math.inf
        for i in range(n):
            if not gated[i, j]:
                continue
            births[j] = False
            a = assigned[i]
            if taken[j] or a < 0 or has_az[i] != det_has[j] or det_has[a] != det_has[j]:
                continue
            if d2[i, j] < best:
                best = d2[i, j]
                owner[j] = i
    zt = np.zeros((n, 3))
    count = np.zeros(n)
    level = np.zeros((n, 2))
    for i in range(n):
        a = assigned[i]
        if a >= 0:
            zt[i, 0], zt[i, 1], zt[i, 2] = z[a, 0], z[a, 1], z[a, 2]
            count[i] = 1.0
            level[i, 0], level[i, 1] = z[a, 0], snr[a]
    for j in range(m):
        i = owner[j]
        if i >= 0:
            a = assigned[i]
            if snr[j] > level[i, 1]:
                level[i, 0], level[i, 1] = z[j, 0], snr[j]
            zt[i, 0] += z[j, 0]
            zt[i, 1] += z[j, 1]
            zt[i, 2] += wrap_angle(z[j, 2] - z[a, 2])
            count[i] += 1.0
    for i in range(n):
        if count[i] > 1.0:
            a = assigned[i]
            zt[i, 0] /= count[i]
            zt[i, 1] /= count[i]
            zt[i, 2] = wrap_angle(z[a, 2] + (zt[i, 2] - z[a, 2]) / count[i])
    return zt, births, level


@njit(cache=True)
def _init_state(
    x: np.ndarray, p: np.ndarray, rng: float, rate: float, az: float, has_az: bool,
    r_model: np.ndarray, extent2: float, lateral_speed_var: float,
) -> None:
    """State and covariance from one detection.

    With azimuth: position from polar (azimuth variance with the target's
    extent, as in ``TrackerConfig.azimuth_variance``); vx from the range rate
    under the prior vy ~ N(0, lateral_speed_var) (road users mostly move along
    the road); the covariance is the measurement covariance carried through
    the Jacobian of that map. Without: x = range, vx = range rate, no lateral part.
    """
    r2 = rng * rng
    sr2 = measurement_variance(r_model, r2, 0)
    sv2 = measurement_variance(r_model, r2, 1)
    sa2 = measurement_variance(r_model, r2, 2) + extent2 / r2
    p[:] = 0.0
    if not has_az:
        x[0], x[1], x[2], x[3] = rng, 0.0, rate, 0.0
        p[0, 0], p[2, 2] = sr2, sv2
        return
    c = max(math.cos(az), 0.1)  # vx = rate / cos(az) needs az away from 90 deg
    s = math.sin(az)
    rs, rc = rng * s, rng * c
    x[0], x[1], x[2], x[3] = rc, rs, rate / c, 0.0
    p[0, 0] = c * c * sr2 + rs * rs * sa2
    p[0, 1] = p[1, 0] = c * s * sr2 - rs * rc * sa2
    p[1, 1] = s * s * sr2 + rc * rc * sa2
    p[2, 2] = (sv2 + s * s * lateral_speed_var) / (c * c)
    p[2, 3] = p[3, 2] = -s / c * lateral_speed_var
    p[3, 3] = lateral_speed_var


@njit(cache=True)
def _hypotheses(epar: np.ndarray) -> tuple:
    """(heights, classes) of the overhead evidence from its packed parameters: the
    ``elev.N_PAR`` settings, then the heights, then their classes."""
    k = (epar.size - elev.N_PAR) // 2
    return epar[elev.N_PAR:elev.N_PAR + k], epar[elev.N_PAR + k:]


@njit(cache=True)
def _correct(
    n: int, assigned: np.ndarray, zt: np.ndarray, det_has: np.ndarray,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, hits: np.ndarray,
    misses: np.ndarray, has_az: np.ndarray, dq: np.ndarray, r_model: np.ndarray, extent2: float,
    lateral_speed_var: float, nis_smoothing: float, nis_threshold: float,
    blind_speed_var: float,
    h: np.ndarray, jac: np.ndarray, pht: np.ndarray, s: np.ndarray, dman: np.ndarray,
    level: np.ndarray, epar: np.ndarray, ev: np.ndarray,
) -> None:
    """Update every assigned track with its measurement ``zt[i]``, and its overhead
    evidence with its strongest detection's level (``level[i]``: range, SNR).

    A range-only track that meets an angle measurement restarts its state from
    it (keeping its id); a full track met by a detection without azimuth is
    updated in range and range rate only.
    """
    scratch = new_update_scratch()
    zg, cls = _hypotheses(epar)
    for i in range(n):
        a = assigned[i]
        if a < 0:
            continue
        elev.add(ev[i], level[i, 0], level[i, 1], zg, cls, epar[:elev.N_PAR])
        hits[i] += 1
        misses[i] = 0
        if not has_az[i] and det_has[a]:
            has_az[i] = True
            lat[i] = 1.0
            nis[i] = 1.0
            _init_state(x[i], p[i], zt[i, 0], zt[i, 1], zt[i, 2], True, r_model, extent2,
                        lateral_speed_var)
            continue
        update_one(i, zt[i], det_has[a] and has_az[i], x, p, lat, nis, dq, nis_smoothing,
                   nis_threshold, blind_speed_var, h, jac, pht, s, dman, scratch)


@njit(cache=True)
def _compact(
    n: int, gone: np.ndarray, x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray,
    ids: np.ndarray, born: np.ndarray, hits: np.ndarray, misses: np.ndarray,
    confirmed: np.ndarray, has_az: np.ndarray, ev: np.ndarray,
) -> int:
    """Drop the rows where ``gone``, keeping order; returns the new n."""
    k = 0
    for i in range(n):
        if gone[i]:
            continue
        if k != i:
            for a in range(4):
                x[k, a] = x[i, a]
                for b in range(4):
                    p[k, a, b] = p[i, a, b]
            lat[k], nis[k], ids[k], born[k] = lat[i], nis[i], ids[i], born[i]
            hits[k], misses[k] = hits[i], misses[i]
            confirmed[k], has_az[k] = confirmed[i], has_az[i]
            ev[k, :] = ev[i, :]
        k += 1
    return k


@njit(cache=True)
def _stable_order(keys: np.ndarray) -> np.ndarray:
    """Indices that sort ``keys`` ascending, ties in index order (insertion sort: the
    tracker sorts a few dozen keys)."""
    n = keys.size
    order = np.arange(n)
    for i in range(1, n):
        j, v = i, order[i]
        while j > 0 and keys[order[j - 1]] > keys[v]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = v
    return order


@njit(cache=True)
def _manage(
    n: int, assigned: np.ndarray, cycle: int, confirm_m: int, confirm_n: int, max_miss: int,
    max_miss_overhead: int, n_hyp: int,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, ids: np.ndarray,
    born: np.ndarray, hits: np.ndarray, misses: np.ndarray, confirmed: np.ndarray,
    has_az: np.ndarray, ev: np.ndarray,
) -> int:
    """Misses, M-of-N confirmation and deletion; compacts the table, returns the new n.

    A confirmed track goes after more than ``max_miss`` consecutive misses; a
    tentative one as soon as it can no longer reach M hits within its first N
    cycles (the birth cycle is the first). A track flagged overhead fades out of
    the elevation beam by design: it goes after ``max_miss_overhead`` misses.
    """
    gone = np.zeros(n, np.bool_)
    for i in range(n):
        if assigned[i] < 0:
            misses[i] += 1
        if confirmed[i]:
            limit = max_miss_overhead if elev.flagged(ev[i], n_hyp) else max_miss
            gone[i] = misses[i] > limit
        elif hits[i] >= confirm_m:
            confirmed[i] = True
        else:
            gone[i] = hits[i] + (confirm_n - 1 - (cycle - born[i])) < confirm_m
    return _compact(n, gone, x, p, lat, nis, ids, born, hits, misses, confirmed, has_az,
                    ev)


@njit(cache=True)
def _birth(
    n: int, births: np.ndarray, z: np.ndarray, det_has: np.ndarray, snr: np.ndarray,
    next_id: int, cycle: int, confirmed_at_birth: bool, r_model: np.ndarray, extent2: float,
    lateral_speed_var: float, epar: np.ndarray,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, ids: np.ndarray,
    born: np.ndarray, hits: np.ndarray, misses: np.ndarray, confirmed: np.ndarray,
    has_az: np.ndarray, ev: np.ndarray,
) -> int:
    """Tentative tracks at rows n.. from detections ``births`` (indices); returns the new n."""
    for j in births:
        has = det_has[j]
        _init_state(x[n], p[n], z[j, 0], z[j, 1], z[j, 2], has, r_model, extent2,
                    lateral_speed_var)
        lat[n] = 1.0 if has else 0.0
        nis[n] = 1.0
        ids[n] = next_id
        next_id += 1
        born[n] = cycle
        hits[n] = 1
        misses[n] = 0
        confirmed[n] = confirmed_at_birth
        has_az[n] = has
        zg, _ = _hypotheses(epar)
        elev.start(ev[n], z[j, 0], snr[j], zg, epar[:elev.N_PAR])
        n += 1
    return n


@njit(cache=True)
def _merge_candidates(
    n: int, lateral_m: float, range_m: float, range_rate_mps: float,
    x: np.ndarray, ids: np.ndarray, born: np.ndarray, has_az: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Pairs (older, younger) of tracks with azimuth within ``range_m``,
    ``range_rate_mps`` and ``lateral_m`` of each other; returns (pa, pb, count)."""
    rr = np.empty(n)
    rad = np.full(n, math.inf)
    for i in range(n):
        if has_az[i]:
            r = math.hypot(x[i, 0], x[i, 1])
            if r == 0.0:
                r = 1e-9
            rad[i] = r
            rr[i] = (x[i, 0] * x[i, 2] + x[i, 1] * x[i, 3]) / r
    order = _stable_order(rad)  # by range: only neighbours within range_m
    pa = np.empty(n * n, np.int64)
    pb = np.empty(n * n, np.int64)
    k = 0
    for u in range(n):
        i = order[u]
        if not has_az[i]:
            break
        for v in range(u + 1, n):
            j = order[v]
            if not has_az[j] or rad[j] - rad[i] > range_m:
                break
            if abs(rr[i] - rr[j]) <= range_rate_mps and abs(x[i, 1] - x[j, 1]) <= lateral_m:
                older = born[i] < born[j] or (born[i] == born[j] and ids[i] < ids[j])
                pa[k], pb[k] = (i, j) if older else (j, i)
                k += 1
    return pa, pb, k


@njit(cache=True)
def _merge_pair(a: int, b: int, x: np.ndarray, p: np.ndarray, hits: np.ndarray,
                misses: np.ndarray, confirmed: np.ndarray, ev: np.ndarray, n_hyp: int) -> None:
    """Track ``b`` merged into track ``a`` in place: x = (x1 + x2) / 2,
    P = (P1 + P2) / 2 + d d^T / 4 with d = x1 - x2 (the pair's mean and spread). The
    merged track keeps the overhead evidence of the two with more levels (the longer
    history of the one object; a level that contradicts it restarts it)."""
    if elev.samples(ev[b]) > elev.samples(ev[a]):
        ev[a, :] = ev[b, :]
    d = np.empty(4)
    for r in range(4):
        d[r] = x[a, r] - x[b, r]
        x[a, r] = 0.5 * (x[a, r] + x[b, r])
    for r in range(4):
        for c in range(4):
            p[a, r, c] = 0.5 * (p[a, r, c] + p[b, r, c]) + 0.25 * d[r] * d[c]
    hits[a] = max(hits[a], hits[b])
    misses[a] = min(misses[a], misses[b])
    confirmed[a] = confirmed[a] or confirmed[b]


@njit(cache=True)
def _merge(
    n: int, lateral_m: float, range_m: float, range_rate_mps: float,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, ids: np.ndarray,
    born: np.ndarray, hits: np.ndarray, misses: np.ndarray, confirmed: np.ndarray,
    has_az: np.ndarray, ev: np.ndarray, n_hyp: int,
) -> int:
    """Merge tracks of one object (``TrackerConfig`` docstring): the younger into the older.

    Candidates come from ``_merge_candidates``; pairs are merged oldest first,
    each track at most once per cycle, with equal weights (``_merge_pair``).
    Compacts the table; returns the new n.
    """
    pa, pb, k = _merge_candidates(n, lateral_m, range_m, range_rate_mps, x, ids, born, has_az)
    if k == 0:
        return n
    key = np.empty(k, np.int64)
    for u in range(k):
        key[u] = ids[pa[u]]  # ids grow with the birth cycle: id order is (born, id) order
    gone = np.zeros(n, np.bool_)
    for u in _stable_order(key):
        a, b = pa[u], pb[u]
        if gone[a] or gone[b]:
            continue
        _merge_pair(a, b, x, p, hits, misses, confirmed, ev, n_hyp)
        gone[b] = True
    return _compact(n, gone, x, p, lat, nis, ids, born, hits, misses, confirmed, has_az,
                    ev)


@njit(cache=True)
def _kinematics(n: int, x: np.ndarray, min_rate: float) -> np.ndarray:
    """(8, n): x, y, vx, vy, range, range rate, azimuth, d theta / dR of each track.

    d theta / dR = (d theta / dt) / (dR / dt) = (x vy - y vx) / (R^2 dR/dt),
    reported as 0 while |dR/dt| < ``min_rate``.
    """
    out = np.empty((8, n))
    for i in range(n):
        px, py, vx, vy = x[i, 0], x[i, 1], x[i, 2], x[i, 3]
        r = math.sqrt(px * px + py * py)
        if r == 0.0:
            r = 1e-9
        rr = (px * vx + py * vy) / r
        out[0, i], out[1, i], out[2, i], out[3, i] = px, py, vx, vy
        out[4, i], out[5, i], out[6, i] = r, rr, math.atan2(py, px)
        out[7, i] = 0.0 if abs(rr) < min_rate else (px * vy - py * vx) / (r * r * rr)
    return out


@njit(cache=True)
def _predict_and_gate(
    n: int, dt: float, z: np.ndarray, det_has: np.ndarray, q: np.ndarray, dq: np.ndarray,
    r_model: np.ndarray, extent2: float, face_half_m: float, tan_fov: float, gate2: float,
    gate3: float, max_lateral_m: float,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, misses: np.ndarray, has_az: np.ndarray,
    h: np.ndarray, jac: np.ndarray, pht: np.ndarray, s: np.ndarray, dman: np.ndarray,
) -> tuple:
    """Predict and linearise every track, gate, cap: (d2, cost, gated, assigned, ambiguous).

    ``assigned[i]`` is the detection assigned to track i (-1: none). When no
    track or detection is in two gates the assignment is immediate and done
    here; otherwise ``ambiguous`` is True and the caller assigns (``_assign``).
    """
    assigned = np.full(n, -1)
    predict_all(n, dt, x, p, lat, q, dq, r_model, extent2, face_half_m, tan_fov, h, jac, pht,
                s, dman)
    d2, cost, gated = _gate(n, z, det_has, has_az, misses, h, s, dman, gate2, gate3)
    _cap(gated, z, det_has, has_az, x, max_lateral_m)
    ambiguous = not _unambiguous(gated)
    if not ambiguous:
        for i in range(n):
            for j in range(z.shape[0]):
                if gated[i, j]:
                    assigned[i] = j
    return d2, cost, gated, assigned, ambiguous


@njit(cache=True)
def _correct_and_manage(
    n: int, assigned: np.ndarray, gated: np.ndarray, d2: np.ndarray, z: np.ndarray,
    det_has: np.ndarray, cycle: int, confirm_m: int, confirm_n: int, max_miss: int,
    dq: np.ndarray, r_model: np.ndarray, extent2: float, lateral_speed_var: float,
    nis_smoothing: float, nis_threshold: float, blind_speed_var: float,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, ids: np.ndarray,
    born: np.ndarray, hits: np.ndarray, misses: np.ndarray, confirmed: np.ndarray,
    has_az: np.ndarray,
    h: np.ndarray, jac: np.ndarray, pht: np.ndarray, s: np.ndarray, dman: np.ndarray,
    snr: np.ndarray, max_miss_overhead: int, epar: np.ndarray, ev: np.ndarray,
) -> tuple:
    """Join, correct, manage: (births: the detections outside every gate, the new n)."""
    zt, births, level = _join(assigned, gated, d2, z, det_has, has_az, snr)
    _correct(n, assigned, zt, det_has, x, p, lat, nis, hits, misses, has_az, dq, r_model,
             extent2, lateral_speed_var, nis_smoothing, nis_threshold, blind_speed_var, h,
             jac, pht, s, dman, level, epar, ev)
    n_hyp = (epar.size - elev.N_PAR) // 2
    n = _manage(n, assigned, cycle, confirm_m, confirm_n, max_miss, max_miss_overhead, n_hyp,
                x, p, lat, nis, ids, born, hits, misses, confirmed, has_az, ev)
    count = 0
    for j in range(births.size):
        count += births[j]
    idx = np.empty(count, np.int64)
    count = 0
    for j in range(births.size):
        if births[j]:
            idx[count] = j
            count += 1
    return idx, n


@njit(cache=True)
def _merge_and_snapshot(
    n: int, merge_lateral_m: float, merge_range_m: float, merge_range_rate_mps: float,
    min_rate: float, cycle: int,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, ids: np.ndarray,
    born: np.ndarray, hits: np.ndarray, misses: np.ndarray, confirmed: np.ndarray,
    has_az: np.ndarray, ev: np.ndarray, n_hyp: int,
) -> tuple:
    """Merge, then the snapshot's columns: (n, kinematics (8, n), counts (4, n: id, age,
    hits, misses), flags (3, n: confirmed, has azimuth, overhead), covariance (n, 4, 4),
    height (2, n: height, overhead evidence))."""
    if n > 1 and merge_lateral_m > 0.0:
        n = _merge(n, merge_lateral_m, merge_range_m, merge_range_rate_mps, x, p, lat, nis,
                   ids, born, hits, misses, confirmed, has_az, ev, n_hyp)
    counts = np.empty((4, n), np.int64)
    flags = np.empty((3, n), np.bool_)
    height = np.empty((2, n))
    for i in range(n):
        counts[0, i], counts[1, i], counts[2, i], counts[3, i] = (
            ids[i], cycle - born[i], hits[i], misses[i])
        flags[0, i], flags[1, i] = confirmed[i], has_az[i]
        flags[2, i] = elev.flagged(ev[i], n_hyp)
        height[0, i], height[1, i] = elev.height(ev[i], n_hyp), elev.evidence(ev[i], n_hyp)
    return n, _kinematics(n, x, min_rate), counts, flags, p[:n].copy(), height


# The fused update's parameters: one float and one int vector instead of a dozen
# scalars (each argument of a compiled call costs its dispatch).
_P_DT, _P_EXT2, _P_GATE2, _P_GATE3, _P_MAX_LAT, _P_LAT_VAR = 0, 1, 2, 3, 4, 5
_P_NIS_SMOOTHING, _P_NIS_THRESHOLD, _P_MERGE_LAT, _P_MERGE_RANGE = 6, 7, 8, 9
_P_MERGE_RATE, _P_MIN_RATE, _P_FACE_HALF, _P_TAN_FOV, _P_BLIND_VAR = 10, 11, 12, 13, 14
_I_CONFIRM_M, _I_CONFIRM_N, _I_MAX_MISS, _I_MAX_TRACKS, _I_MAX_MISS_OVERHEAD = 0, 1, 2, 3, 4
#: ``_step``'s status: done, bad range or rate, bad azimuth, assignment needed, bad SNR.
_DONE, _BAD_RANGE, _BAD_AZIMUTH, _AMBIGUOUS, _BAD_SNR = 0, 1, 2, 3, 4


@njit(cache=True)
def _with_room(n: int, births: np.ndarray, snr: np.ndarray, max_tracks: int) -> np.ndarray:
    """The births (detection indices, ascending) there is room for: all, or the
    strongest ``max_tracks - n`` (by SNR, ties in index order), ascending."""
    room = max_tracks - n
    if room <= 0:
        return births[:0]
    if births.size <= room:
        return births
    strongest = np.argsort(-snr[births], kind="mergesort")[:room]
    return np.sort(births[strongest])


@njit(cache=True)
def _finish(
    n: int, assigned: np.ndarray, gated: np.ndarray, d2: np.ndarray, z: np.ndarray,
    det_has: np.ndarray, snr: np.ndarray, cycle: int, next_id: int, par: np.ndarray,
    ipar: np.ndarray, dq: np.ndarray, r_model: np.ndarray,
    x: np.ndarray, p: np.ndarray, lat: np.ndarray, nis: np.ndarray, ids: np.ndarray,
    born: np.ndarray, hits: np.ndarray, misses: np.ndarray, confirmed: np.ndarray,
    has_az: np.ndarray, ev: np.ndarray, epar: np.ndarray,
    h: np.ndarray, jac: np.ndarray, pht: np.ndarray, s: np.ndarray, dman: np.ndarray,
) -> tuple:
    """After the assignment: join, correct, manage, birth (the strongest first when
    the table is short of room), merge, snapshot. Returns (n, next_id, kinematics,
    counts, flags, covariance, height) (``_merge_and_snapshot``)."""
    if n:
        births, n = _correct_and_manage(
            n, assigned, gated, d2, z, det_has, cycle, ipar[_I_CONFIRM_M],
            ipar[_I_CONFIRM_N], ipar[_I_MAX_MISS], dq, r_model, par[_P_EXT2],
            par[_P_LAT_VAR], par[_P_NIS_SMOOTHING], par[_P_NIS_THRESHOLD],
            par[_P_BLIND_VAR],
            x, p, lat, nis, ids, born, hits, misses, confirmed, has_az, h, jac, pht, s, dman,
            snr, ipar[_I_MAX_MISS_OVERHEAD], epar, ev)
    else:
        births = np.arange(z.shape[0])
    births = _with_room(n, births, snr, ipar[_I_MAX_TRACKS])
    if births.size:
        n = _birth(n, births, z, det_has, snr, next_id, cycle, ipar[_I_CONFIRM_M] <= 1,
                   r_model, par[_P_EXT2], par[_P_LAT_VAR], epar, x, p, lat, nis, ids, born,
                   hits, misses, confirmed, has_az, ev)
        next_id += births.size
    n, kin, counts, flags, cov, height = _merge_and_snapshot(
        n, par[_P_MERGE_LAT], par[_P_MERGE_RANGE], par[_P_MERGE_RATE], par[_P_MIN_RATE],
        cycle, x, p, lat, nis, ids, born, hits, misses, confirmed, has_az, ev,
        (epar.size - elev.N_PAR) // 2)
    return n, next_id, kin, counts, flags, cov, height


@njit(cache=True)
def _views(fbuf: np.ndarray, ibuf: np.ndarray, bbuf: np.ndarray) -> tuple:
    """The named arrays of the packed store (``_TrackStore``), as views of its buffers:
    (par, q, dq, r_model, epar, x, p, lat, nis, ev, h, jac, pht, s, dman, ipar, ids,
    born, hits, misses, confirmed, has_az)."""
    cap, n_ev, n_epar = ibuf[_H_CAP], ibuf[_H_EV], ibuf[_H_EPAR]
    o = 0
    par = fbuf[o:o + _N_PAR]
    o += _N_PAR
    q = fbuf[o:o + 3]
    dq = fbuf[o + 3:o + 6]
    r_model = fbuf[o + 6:o + 12].reshape((2, 3))
    o += 12
    epar = fbuf[o:o + n_epar]
    o += n_epar
    x = fbuf[o:o + 4 * cap].reshape((cap, 4))
    o += 4 * cap
    p = fbuf[o:o + 16 * cap].reshape((cap, 4, 4))
    o += 16 * cap
    lat = fbuf[o:o + cap]
    nis = fbuf[o + cap:o + 2 * cap]
    o += 2 * cap
    ev = fbuf[o:o + n_ev * cap].reshape((cap, n_ev))
    o += n_ev * cap
    h = fbuf[o:o + 3 * cap].reshape((cap, 3))
    o += 3 * cap
    jac = fbuf[o:o + 12 * cap].reshape((cap, 3, 4))
    o += 12 * cap
    pht = fbuf[o:o + 12 * cap].reshape((cap, 4, 3))
    o += 12 * cap
    s = fbuf[o:o + 9 * cap].reshape((cap, 3, 3))
    o += 9 * cap
    dman = fbuf[o:o + 9 * cap].reshape((cap, 3, 3))
    k = _N_HEAD
    ipar = ibuf[k:k + _N_IPAR]
    k += _N_IPAR
    ids = ibuf[k:k + cap]
    born = ibuf[k + cap:k + 2 * cap]
    hits = ibuf[k + 2 * cap:k + 3 * cap]
    misses = ibuf[k + 3 * cap:k + 4 * cap]
    return (par, q, dq, r_model, epar, x, p, lat, nis, ev, h, jac, pht, s, dman, ipar, ids,
            born, hits, misses, bbuf[:cap], bbuf[cap:2 * cap])


@njit(cache=True)
def _snapshot_out(n: int, next_id: int, cycle: int, ibuf: np.ndarray, kin: np.ndarray,
                  height: np.ndarray) -> np.ndarray:
    """Store (n, cycle, next id) in the header; the float columns (10, n): kinematics
    then height and overhead evidence."""
    ibuf[_H_N], ibuf[_H_CYCLE], ibuf[_H_NEXT_ID] = n, cycle, next_id
    cols = np.empty((10, n))
    cols[:8] = kin
    cols[8:] = height
    return cols


@njit(cache=True)
def _step(rng: np.ndarray, rate: np.ndarray, az: np.ndarray, snr: np.ndarray,
          fbuf: np.ndarray, ibuf: np.ndarray, bbuf: np.ndarray) -> tuple:
    """One tracker cycle in one compiled call on the packed store (``_TrackStore``):
    check the detections, predict and gate every track and, unless the gates are
    ambiguous, the rest (``_finish``); the header advanced.

    Returns (status, float columns (10, n), counts, flags, covariance, spill):
    status ``_DONE`` with the snapshot (``_snapshot_out``); ``_BAD_RANGE`` /
    ``_BAD_AZIMUTH`` / ``_BAD_SNR`` with nothing changed; ``_AMBIGUOUS`` with the
    tracks predicted, the header's cycle set, and ``spill`` packing what the
    caller's assignment and ``_finish_step`` need (d2, cost, gated, assigned, z,
    det_has; ``_unspill``).
    """
    (par, q, dq, r_model, epar, x, p, lat, nis, ev, h, jac, pht, s, dman, ipar, ids, born,
     hits, misses, confirmed, has_az) = _views(fbuf, ibuf, bbuf)
    n, cycle, next_id = ibuf[_H_N], ibuf[_H_CYCLE] + 1, ibuf[_H_NEXT_ID]
    z, det_has, err = _check_measurements(rng, rate, az, snr)
    m = z.shape[0]
    counts = np.empty((4, 0), np.int64)
    flags = np.empty((3, 0), np.bool_)
    cov = np.empty((0, 4, 4))
    spill = np.empty(0)
    if err:
        return err, np.empty((10, 0)), counts, flags, cov, spill
    d2 = np.empty((n, m))
    gated = np.zeros((n, m), np.bool_)
    assigned = np.full(n, -1)
    if n:
        d2, cost, gated, assigned, ambiguous = _predict_and_gate(
            n, par[_P_DT], z, det_has, q, dq, r_model, par[_P_EXT2], par[_P_FACE_HALF],
            par[_P_TAN_FOV], par[_P_GATE2], par[_P_GATE3], par[_P_MAX_LAT], x, p, lat, misses,
            has_az, h, jac, pht, s, dman)
        if ambiguous and not _assign_stars(gated, cost, assigned):
            ibuf[_H_CYCLE] = cycle
            spill = np.empty(3 * n * m + n + 4 * m)
            k = 0
            for i in range(n):
                for j in range(m):
                    spill[k], spill[k + n * m] = d2[i, j], cost[i, j]
                    spill[k + 2 * n * m] = gated[i, j]
                    k += 1
            k = 3 * n * m
            for i in range(n):
                spill[k + i] = assigned[i]
            k += n
            for j in range(m):
                spill[k + 4 * j:k + 4 * j + 3] = z[j]
                spill[k + 4 * j + 3] = det_has[j]
            return _AMBIGUOUS, np.empty((10, 0)), counts, flags, cov, spill
    n, next_id, kin, counts, flags, cov, height = _finish(
        n, assigned, gated, d2, z, det_has, snr, cycle, next_id, par, ipar, dq, r_model,
        x, p, lat, nis, ids, born, hits, misses, confirmed, has_az, ev, epar,
        h, jac, pht, s, dman)
    return _DONE, _snapshot_out(n, next_id, cycle, ibuf, kin, height), counts, flags, cov, spill


def _unspill(spill: np.ndarray, n: int, m: int) -> tuple:
    """``_step``'s spill as (d2, cost, gated, assigned, z, det_has)."""
    nm = n * m
    d2 = spill[:nm].reshape(n, m)
    cost = spill[nm:2 * nm].reshape(n, m)
    gated = spill[2 * nm:3 * nm].reshape(n, m) != 0.0
    assigned = spill[3 * nm:3 * nm + n].astype(np.int64)
    tail = spill[3 * nm + n:].reshape(m, 4)
    return d2, cost, gated, assigned, np.ascontiguousarray(tail[:, :3]), tail[:, 3] != 0.0


@njit(cache=True)
def _finish_step(assigned: np.ndarray, gated: np.ndarray, d2: np.ndarray, z: np.ndarray,
                 det_has: np.ndarray, snr: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
                 bbuf: np.ndarray) -> tuple:
    """``_finish`` on the packed store after the caller's assignment: (float columns,
    counts, flags, covariance), the header advanced."""
    (par, q, dq, r_model, epar, x, p, lat, nis, ev, h, jac, pht, s, dman, ipar, ids, born,
     hits, misses, confirmed, has_az) = _views(fbuf, ibuf, bbuf)
    cycle = ibuf[_H_CYCLE]
    n, next_id, kin, counts, flags, cov, height = _finish(
        ibuf[_H_N], assigned, gated, d2, z, det_has, snr, cycle, ibuf[_H_NEXT_ID], par, ipar,
        dq, r_model, x, p, lat, nis, ids, born, hits, misses, confirmed, has_az, ev, epar,
        h, jac, pht, s, dman)
    return _snapshot_out(n, next_id, cycle, ibuf, kin, height), counts, flags, cov


# ------------------------------------------------------------------ the tracker


class KalmanTracker:
    """EKF multi-target tracker; call ``update(detections)`` once per radar cycle.

    ``dt`` is the radar cycle time (s). The tracks live in fixed-capacity
    arrays (``max_tracks`` rows); every stage - predict and linearise, gate,
    the extent cap, join, correct, manage, birth, merge - is a compiled
    function over all tracks, and one compiled call runs them all (two where
    ambiguous gates need scipy's ``linear_sum_assignment`` between them).
    Each update returns a fresh ``Tracks``.

    Examples
    --------
    >>> import numpy as np
    >>> from radar.detections import Detections
    >>> tracker = KalmanTracker(dt=0.05)
    >>> tracks = tracker.update(Detections([40.0], [-5.0], [0.01], [20.0]))
    >>> len(tracks), bool(tracks.confirmed[0])
    (1, False)
    """

    def __init__(self, dt: float = 0.05, config: TrackerConfig | None = None) -> None:
        if config is None:
            config = TrackerConfig()
        if not isinstance(config, TrackerConfig):
            raise ValueError(f"config must be a TrackerConfig, got {type(config).__name__}")
        self.dt = require_range("KalmanTracker", "dt", dt, 0.0, 2.0, lo_open=True)
        self.config = cfg = config
        self._q = white_accel_q(self.dt, cfg.process_accel_sigma_mps2)
        self._dq = white_accel_q(self.dt, cfg.maneuver_accel_sigma_mps2) - self._q
        self._r = np.array(cfg.measurement_variance())
        self._ext2 = cfg.extent_sigma_m**2
        self._lat_var = cfg.init_lateral_speed_sigma_mps**2
        self._gate2 = cfg.gate_threshold(2)
        self._gate3 = cfg.gate_threshold(3)
        par = np.array([
            self.dt, self._ext2, self._gate2, self._gate3, cfg.max_lateral_innovation_m,
            self._lat_var, cfg.maneuver_nis_smoothing, cfg.maneuver_nis_threshold,
            cfg.merge_lateral_m, cfg.merge_range_m, cfg.merge_range_rate_mps,
            cfg.dtheta_dr_min_range_rate_mps, 0.5 * cfg.face_width_m,
            math.tan(math.radians(cfg.fov_half_angle_deg)),
            cfg.blind_lateral_speed_sigma_mps**2], np.float64)
        ipar = np.array(
            [cfg.confirm_m, cfg.confirm_n, cfg.max_coast_misses, cfg.max_tracks,
             cfg.overhead_max_coast_misses], np.int64)
        heights = cfg.height_grid()
        classes = elev.hypothesis_classes(heights, cfg.road_max_height_m,
                                          cfg.overhead_min_height_m)
        epar = np.concatenate([cfg.evidence_parameters(), heights, classes.astype(np.float64)])
        self._store = _TrackStore(par, ipar, self._q, self._dq, self._r, epar, cfg.max_tracks,
                                  elev.n_columns(heights.size))
        self._bufs = (self._store.fbuf, self._store.ibuf, self._store.bbuf)
        self._ambiguous_cycles = 0  # updates that needed scipy's assignment
        self.reset()

    # ------------------------------------------------------------------ API

    def reset(self) -> None:
        """Forget every track; ids start again from 1."""
        head = self._store.ibuf
        head[_H_N], head[_H_CYCLE], head[_H_NEXT_ID] = 0, 0, 1
        self._tracks = Tracks.empty()

    def load_kernels(self) -> bool:
        """Load (or compile) the compiled code of both update paths now, on a scratch
        tracker of the same settings; this tracker is left as it is.

        An update whose gates conflict beyond stars (two tracks, each with both of two
        detections in its gate) needs scipy's assignment and a second compiled call
        (``_finish_step``), which numba then loads from its cache, tens of ms, on the
        first such cycle (about 1 in 70 env cycles). A benchmark calls this before
        its timed window. Returns whether the scratch cycles reached that path
        (they do with the default gates).
        """
        scratch = KalmanTracker(self.dt, self.config)
        for lateral_m in (1.5, 1.5, 0.3):  # two tracks, then both detections in both gates
            az = np.arctan2(np.array([lateral_m, -lateral_m]), 40.0)
            scratch.update(Detections(np.array([40.0, 40.0]), np.array([-5.0, -5.0]), az,
                                      np.array([20.0, 20.0])))
        return scratch._ambiguous_cycles > 0

    @property
    def tracks(self) -> Tracks:
        """The tracks after the latest update."""
        return self._tracks

    def __len__(self) -> int:
        return self._store.n

    def update(self, dets: Detections) -> Tracks:
        """Predict every track one cycle, associate ``dets``, update, manage, return tracks.

        Parameters
        ----------
        dets : Detections
            This cycle's detections (NaN azimuth: no angle measured).

        Returns
        -------
        Tracks
            Every live track after the update (a snapshot: later updates do not
            change it).
        """
        if not isinstance(dets, Detections):
            raise ValueError(
                f"KalmanTracker.update needs a radar.Detections, got {type(dets).__name__}"
            )
        fbuf, ibuf, bbuf = self._bufs
        if ibuf[_H_N] == 0 and dets.range_m.shape[0] == 0:  # nothing to track: only the clock
            ibuf[_H_CYCLE] += 1
            self._tracks = _EMPTY_TRACKS
            return _EMPTY_TRACKS
        snr = dets.snr_db
        status, cols, counts, flags, cov, spill = _step(
            dets.range_m, dets.range_rate_mps, dets.azimuth_rad, snr, fbuf, ibuf, bbuf)
        if status == _AMBIGUOUS:
            self._ambiguous_cycles += 1
            d2, cost, gated, assigned, z, det_has = _unspill(spill, int(ibuf[_H_N]),
                                                             snr.shape[0])
            _assign(gated, cost, assigned)
            cols, counts, flags, cov = _finish_step(assigned, gated, d2, z, det_has, snr,
                                                    fbuf, ibuf, bbuf)
        elif status != _DONE:
            _raise_bad_detections(status, dets)
        if cols.shape[1] == 0:
            self._tracks = _EMPTY_TRACKS
            return _EMPTY_TRACKS
        x, y, vx, vy, rng, rate, az, dtheta, height, evidence = cols
        tid, age, hits, misses = counts
        confirmed, has_az, overhead = flags
        self._tracks = Tracks._trusted(tid, x, y, vx, vy, rng, rate, az, dtheta, age, hits,
                                       misses, confirmed, has_az, cov, height, evidence,
                                       overhead)
        return self._tracks

    # ------------------------------------------------------------ internals

def _raise_bad_detections(status: int, dets: Detections) -> None:
    """The error ``_step`` found in ``dets`` (status ``_BAD_*``), named."""
    if status == _BAD_RANGE:
        raise ValueError(
            "Detections.range_m must be finite and > 0 and range_rate_mps finite, got "
            f"range_m={dets.range_m!r}, range_rate_mps={dets.range_rate_mps!r}"
        )
    if status == _BAD_AZIMUTH:
        raise ValueError(
            f"Detections.azimuth_rad must be NaN or in [-pi, pi], got {dets.azimuth_rad!r}"
        )
    raise ValueError(f"Detections.snr_db must be finite, got {dets.snr_db!r}")


def _assign(gated: np.ndarray, cost: np.ndarray, assigned: np.ndarray) -> None:
    """Global nearest neighbour over ambiguous gates: ``assigned[i]`` = detection of track i.

    ``linear_sum_assignment`` on the cost d^2 + ln|S|, pairs outside the gates
    excluded. It decides every track's detection, the unambiguous gates' too (which
    every optimum keeps), so whatever ``assigned`` held (``_assign_stars`` may have
    written some leaves before it gave up) is cleared first: no detection can be left
    assigned to a second track.
    """
    rows, cols = linear_sum_assignment(np.where(gated, cost, _BIG_COST))
    ok = gated[rows, cols]
    assigned[:] = -1
    assigned[rows[ok]] = cols[ok]
