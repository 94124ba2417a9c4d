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

Speed. The environment steps the tracker every 50 ms cycle inside a ~500 us
budget. filterpy's ``ExtendedKalmanFilter`` object costs ~100 us per track
per update (Python overhead and a deepcopy per call), and on this hardware a
numpy call costs 1-3 us, so an EKF batched over tracks (over a hundred small
array operations) costs ~350 us even for one track. So each track's EKF runs
on plain Python floats with the CV model's and H's sparsity written out
(~10 us per track per cycle), while the work that grows with tracks x
detections - the gating - is one set of numpy operations; filterpy supplies
the process-noise model and is the reference the tests check the filter against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from filterpy.common import Q_discrete_white_noise
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from radar.detections import Detections
from radar.validation import require_int, require_positive, require_range

_OWNER = "TrackerConfig"
_BIG_COST = 1e9


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings; every field validated at construction.

    Measurement noise (one sigma) defaults suit a good 77 GHz FMCW radar; the
    environment sets them per radar. ``extent_sigma_m`` is the lateral spread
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
    """

    range_sigma_m: float = 0.1
    range_rate_sigma_mps: float = 0.1
    azimuth_sigma_deg: float = 0.15
    extent_sigma_m: float = 0.7
    max_lateral_innovation_m: float = 2.5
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

    def __post_init__(self) -> None:
        require_range(_OWNER, "range_sigma_m", self.range_sigma_m, 0.0, 50.0, lo_open=True)
        require_range(
            _OWNER, "range_rate_sigma_mps", self.range_rate_sigma_mps, 0.0, 50.0, lo_open=True
        )
        require_range(_OWNER, "azimuth_sigma_deg", self.azimuth_sigma_deg, 0.0, 30.0, lo_open=True)
        require_range(_OWNER, "extent_sigma_m", self.extent_sigma_m, 0.0, 10.0)
        require_range(
            _OWNER, "max_lateral_innovation_m", self.max_lateral_innovation_m, 0.0, math.inf,
            lo_open=True,
        )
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

    @property
    def azimuth_sigma_rad(self) -> float:
        return float(np.radians(self.azimuth_sigma_deg))

    def azimuth_variance(self, range_m: float | np.ndarray) -> float | np.ndarray:
        """Variance (rad^2) of one detection's azimuth at ``range_m``: the radar's angle
        noise plus the target's extent, sigma_az^2 + (extent_sigma_m / R)^2."""
        return self.azimuth_sigma_rad**2 + (self.extent_sigma_m / np.asarray(range_m)) ** 2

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

    def __post_init__(self) -> None:
        n = len(self.id)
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
    return Tracks(i, f, f, f, f, f, f, f, f, i, i, i, b, b, c)


_EMPTY_TRACKS = _empty_tracks()


def _white_accel_q(dt: float, sigma_mps2: float) -> tuple[float, float, float]:
    """(q_pp, q_pv, q_vv) of filterpy's discrete white-noise-acceleration Q, per axis."""
    q = Q_discrete_white_noise(dim=2, dt=dt, var=sigma_mps2 * sigma_mps2)
    return float(q[0, 0]), float(q[0, 1]), float(q[1, 1])


def _sym3_inv(
    s00: float, s01: float, s02: float, s11: float, s12: float, s22: float
) -> tuple[float, float, float, float, float, float, float]:
    """Inverse (6 unique entries) and determinant of a symmetric 3x3 matrix, by cofactors."""
    c00 = s11 * s22 - s12 * s12
    c01 = s02 * s12 - s01 * s22
    c02 = s01 * s12 - s02 * s11
    det = s00 * c00 + s01 * c01 + s02 * c02
    r = 1.0 / det
    return (
        c00 * r,
        c01 * r,
        c02 * r,
        (s00 * s22 - s02 * s02) * r,
        (s01 * s02 - s00 * s12) * r,
        (s00 * s11 - s01 * s01) * r,
        det,
    )


def _wrap(a: float) -> float:
    if -math.pi <= a <= math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# A track's symmetric 4x4 covariance is kept as its 10 unique entries:
# (p00, p01, p02, p03, p11, p12, p13, p22, p23, p33) over (x, y, vx, vy).
_UPPER = ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))


class _Track:
    """One track's filter state (plain floats: the scalar EKF is cheaper than numpy here)."""

    __slots__ = (
        "id", "born", "hits", "misses", "confirmed", "has_az", "nis", "lat",
        "x", "y", "vx", "vy", "p", "lin",
    )  # fmt: skip

    def __init__(self, track_id: int, born: int) -> None:
        self.id = track_id
        self.born = born
        self.hits = 1
        self.misses = 0
        self.confirmed = False
        self.has_az = True
        self.nis = 1.0
        self.lat = 1.0  # 1 with a lateral state, 0 for a range-only track
        self.x = self.y = self.vx = self.vy = 0.0
        self.p = (0.0,) * 10
        self.lin = ()


class KalmanTracker:
    """EKF multi-target tracker; call ``update(detections)`` once per radar cycle.

    ``dt`` is the radar cycle time (s). Each track's EKF runs on plain Python
    floats with the sparsity of the CV model and of H written out (a numpy
    call costs 1-3 us here, and a batched-over-tracks EKF needs over a hundred
    of them; the scalar update is ~10 us per track); association is one set of
    numpy operations over all tracks x detections and one
    ``linear_sum_assignment``. Each update returns a fresh ``Tracks``.
    """

    def __init__(self, dt: float = 0.05, config: TrackerConfig | None = None) -> None:
        if config is None:
            config = TrackerConfig()
        if not isinstance(config, TrackerConfig):
            raise ValueError(f"config must be a TrackerConfig, got {type(config).__name__}")
        self.dt = require_range("KalmanTracker", "dt", dt, 0.0, 2.0, lo_open=True)
        self.config = cfg = config
        self._q = _white_accel_q(self.dt, cfg.process_accel_sigma_mps2)
        man = _white_accel_q(self.dt, cfg.maneuver_accel_sigma_mps2)
        self._dq = tuple(m - q for m, q in zip(man, self._q, strict=True))
        self._r = (cfg.range_sigma_m**2, cfg.range_rate_sigma_mps**2, cfg.azimuth_sigma_rad**2)
        self._ext2 = cfg.extent_sigma_m**2
        self._gate2 = cfg.gate_threshold(2)
        self._gate3 = cfg.gate_threshold(3)
        self.reset()

    # ------------------------------------------------------------------ API

    def reset(self) -> None:
        """Forget every track; ids start again from 1."""
        self._live: list[_Track] = []
        self._next_id = 1
        self._cycle = 0
        self._tracks = Tracks.empty()

    @property
    def tracks(self) -> Tracks:
        """The tracks after the latest update."""
        return self._tracks

    def __len__(self) -> int:
        return len(self._live)

    def update(self, dets: Detections) -> Tracks:
        """Predict every track one cycle, associate ``dets``, update, manage, return tracks."""
        z, zl, det_az, wide = self._measurements(dets)
        self._cycle += 1
        live = self._live
        births = range(len(zl))
        if live:
            gate_rows = [self._predict_and_linearise(t) for t in live]
            assigned: set[int] = set()
            if zl:
                pairs, births = self._associate(gate_rows, z, zl, det_az, wide)
                for t_i, d_list in pairs:
                    d_i = d_list[0]
                    has = True if det_az is None else det_az[d_i]
                    zd = zl[d_i] if len(d_list) == 1 else self._centroid(zl, d_list)
                    self._correct(live[t_i], zd, has)
                    assigned.add(t_i)
            self._manage(assigned)
        if births:
            self._birth(births, zl, det_az, dets.snr_db)
        if len(self._live) > 1 and self.config.merge_lateral_m > 0.0:
            self._merge()
        self._tracks = self._snapshot()
        return self._tracks

    # ------------------------------------------------------------ internals

    def _measurements(
        self, dets: object
    ) -> tuple[np.ndarray, list[tuple[float, float, float]], list[bool] | None, bool]:
        """Measurements as an (m, 3) array and as tuples (range, range rate, azimuth or 0).

        Also the per-detection azimuth flags (None when every detection has an
        azimuth, the common case) and whether any azimuth is beyond +-90 deg
        (innovations then need wrapping). Checked in plain Python: for the
        tens of detections of a radar cycle that is cheaper than numpy reductions.
        """
        if not isinstance(dets, Detections):
            raise ValueError(
                f"KalmanTracker.update needs a radar.Detections, got {type(dets).__name__}"
            )
        rl = dets.range_m.tolist()
        vl = dets.range_rate_mps.tolist()
        al = dets.azimuth_rad.tolist()
        if not rl:
            return np.zeros((0, 3)), [], None, False
        isfinite = math.isfinite
        if not (all(map(isfinite, rl)) and min(rl) > 0.0 and all(map(isfinite, vl))):
            raise ValueError(
                "Detections.range_m must be finite and > 0 and range_rate_mps finite, got "
                f"range_m={dets.range_m!r}, range_rate_mps={dets.range_rate_mps!r}"
            )
        det_az = None
        if not all(map(isfinite, al)):  # NaN: no angle measured; inf is caught below
            det_az = [a == a for a in al]
            al = [a if has else 0.0 for a, has in zip(al, det_az, strict=True)]
        max_az = max(map(abs, al))
        if max_az > math.pi:
            raise ValueError(
                f"Detections.azimuth_rad must be NaN or in [-pi, pi], got {dets.azimuth_rad!r}"
            )
        z = np.array((rl, vl, al)).T
        return z, list(zip(rl, vl, al, strict=True)), det_az, max_az > 0.5 * math.pi

    @staticmethod
    def _centroid(
        zl: list[tuple[float, float, float]], d_list: list[int]
    ) -> tuple[float, float, float]:
        """Mean (range, range rate, azimuth) of one track's detections (azimuths unwrapped
        about the first)."""
        n = len(d_list)
        r0, v0, a0 = zl[d_list[0]]
        r, v, da = r0, v0, 0.0
        for j in d_list[1:]:
            rj, vj, aj = zl[j]
            r += rj
            v += vj
            da += _wrap(aj - a0)
        return r / n, v / n, _wrap(a0 + da / n)

    def _predict_and_linearise(self, t: _Track) -> list[float]:
        """Predict ``t`` one cycle; cache H, P H^T and S; return its gating row.

        Gating row: predicted (range, range rate, azimuth), the inverse of the
        gate covariance (row-major 3x3), its log-determinant, and the gate
        covariance's (range, range rate) block (3 entries) for 2-dof gating.
        """
        dt = self.dt
        L = t.lat
        qpp, qpv, qvv = self._q
        p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = t.p
        # x' = F x, P' = F P F^T + Q for the constant-velocity model, written out.
        x = t.x + dt * t.vx
        y = t.y + dt * t.vy
        vx, vy = t.vx, t.vy
        t.x, t.y = x, y
        p00, p01, p02, p03, p11, p12, p13, p22, p33 = (
            p00 + dt * (2.0 * p02 + dt * p22) + qpp,
            p01 + dt * (p03 + p12 + dt * p23),
            p02 + dt * p22 + qpv,
            p03 + dt * p23,
            p11 + dt * (2.0 * p13 + dt * p33) + L * qpp,
            p12 + dt * p23,
            p13 + dt * p33 + L * qpv,
            p22 + qvv,
            p33 + L * qvv,
        )
        t.p = (p00, p01, p02, p03, p11, p12, p13, p22, p23, p33)
        # Measurement model h = (range, range rate, azimuth) and its Jacobian
        # H = [[ux, uy, 0, 0], [a, b, ux, uy], [c, d, 0, 0]].
        r2 = x * x + y * y
        if r2 < 1e-6:
            r2 = 1e-6
        r = math.sqrt(r2)
        ux, uy = x / r, y / r
        rr = ux * vx + uy * vy
        az = math.atan2(y, x)
        a, b = (vx - rr * ux) / r, (vy - rr * uy) / r
        c, d = -y / r2, x / r2
        # P H^T (4 x 3), column by column.
        k00 = p00 * ux + p01 * uy
        k10 = p01 * ux + p11 * uy
        k20 = p02 * ux + p12 * uy
        k30 = p03 * ux + p13 * uy
        k01 = p00 * a + p01 * b + p02 * ux + p03 * uy
        k11 = p01 * a + p11 * b + p12 * ux + p13 * uy
        k21 = p02 * a + p12 * b + p22 * ux + p23 * uy
        k31 = p03 * a + p13 * b + p23 * ux + p33 * uy
        k02 = p00 * c + p01 * d
        k12 = p01 * c + p11 * d
        k22 = p02 * c + p12 * d
        k32 = p03 * c + p13 * d
        r0, r1, r2_az = self._r
        r2_az += self._ext2 / r2  # the target's extent, seen from range r
        s00 = ux * k00 + uy * k10 + r0
        s01 = ux * k01 + uy * k11
        s02 = ux * k02 + uy * k12
        s11 = a * k01 + b * k11 + ux * k21 + uy * k31 + r1
        s12 = a * k02 + b * k12 + ux * k22 + uy * k32
        s22 = c * k02 + d * k12 + r2_az
        # D = H dQ H^T: what one step of manoeuvre process noise adds to S.
        dpp, dpv, dvv = self._dq
        e0 = dpp * a + dpv * ux
        e1 = L * (dpp * b + dpv * uy)
        d00 = dpp * (ux * ux + L * uy * uy)
        d01 = ux * e0 + uy * e1
        d02 = dpp * (ux * c + L * uy * d)
        d11 = a * e0 + b * e1 + ux * (dpv * a + dvv * ux) + L * uy * (dpv * b + dvv * uy)
        d12 = dpp * (a * c + L * b * d) + dpv * (ux * c + L * uy * d)
        d22 = dpp * (c * c + L * d * d)
        t.lin = (
            r, rr, az, ux, uy, a, b, c, d,
            k00, k10, k20, k30, k01, k11, k21, k31, k02, k12, k22, k32,
            s00, s01, s02, s11, s12, s22,
            d00, d01, d02, d11, d12, d22,
        )  # fmt: skip
        # Gate covariance: one manoeuvre step more per cycle since the last hit,
        # so a target that starts to brake, or one that has coasted, stays gated.
        g = 1.0 + t.misses
        g00, g01, g02 = s00 + g * d00, s01 + g * d01, s02 + g * d02
        g11, g12, g22 = s11 + g * d11, s12 + g * d12, s22 + g * d22
        i00, i01, i02, i11, i12, i22, det = _sym3_inv(g00, g01, g02, g11, g12, g22)
        return [
            r, rr, az, i00, i01, i02, i01, i11, i12, i02, i12, i22,
            math.log(max(det, 1e-300)), g00, g01, g11,
        ]  # fmt: skip

    def _associate(
        self,
        gate_rows: list[list[float]],
        z: np.ndarray,
        zl: list[tuple[float, float, float]],
        det_az: list[bool] | None,
        wide: bool,
    ) -> tuple[list[tuple[int, list[int]]], list[int]]:
        """Chi-square gates over all track x detection pairs, then global nearest neighbour.

        Returns (track, detections) for each updated track - the assigned
        detection first, then the gated detections no track was assigned,
        each joining the track it is nearest to (smallest d^2) among those with
        the same angle status (both measured or both not) - and the detections
        that lie outside every gate (the candidates for new tracks).
        """
        G = np.array(gate_rows)
        n, m = G.shape[0], z.shape[0]
        y = z[None, :, :] - G[:, None, 0:3]  # innovations (n, m, 3)
        if wide or any(abs(row[2]) > 0.5 * math.pi for row in gate_rows):
            y[:, :, 2] = (y[:, :, 2] + np.pi) % (2.0 * np.pi) - np.pi
        s_inv = G[:, 3:12].reshape(n, 3, 3)
        live = self._live
        all_az = det_az is None and all(t.has_az for t in live)
        if all_az:
            d2 = ((y @ s_inv)[:, :, None, :] @ y[:, :, :, None])[:, :, 0, 0]
            gated = d2 <= self._gate3
            cost = d2 + G[:, 12:13]
        else:
            # 2-dof (range, range rate) where the track or the detection has no angle.
            has_az = np.array([t.has_az for t in live])
            det_has = np.ones(m, bool) if det_az is None else np.array(det_az)
            use3 = has_az[:, None] & det_has[None, :]
            y[:, :, 2] *= use3
            d2_3 = ((y @ s_inv) * y).sum(axis=2)
            g00, g01, g11 = G[:, 13:14], G[:, 14:15], G[:, 15:16]
            det2 = g00 * g11 - g01 * g01
            y0, y1 = y[:, :, 0], y[:, :, 1]
            d2_2 = (g11 * y0 * y0 - 2.0 * g01 * y0 * y1 + g00 * y1 * y1) / det2
            d2 = np.where(use3, d2_3, d2_2)
            gated = d2 <= np.where(use3, self._gate3, self._gate2)
            cost = d2 + np.where(use3, G[:, 12:13], np.log(det2))
        gr, gc = np.nonzero(gated)
        if gr.size == 0:
            return [], list(range(m))
        # The few gated pairs in plain Python: the extent bound on the lateral
        # innovation (both with azimuth), then the assignment.
        cap = self.config.max_lateral_innovation_m
        cand = []  # (track, detection, d2, cost)
        for r, c, dd, cc in zip(gr.tolist(), gc.tolist(), d2[gr, gc].tolist(),
                                cost[gr, gc].tolist(), strict=True):
            t = live[r]
            if t.has_az and (det_az is None or det_az[c]):
                zr, _, za = zl[c]
                if abs(zr * math.sin(za) - t.y) > cap:
                    continue
            cand.append((r, c, dd, cc))
        if not cand:
            return [], list(range(m))
        per_track = [0] * n
        per_det = [0] * m
        for r, c, _, _ in cand:
            per_track[r] += 1
            per_det[c] += 1
        if all(per_track[r] == 1 and per_det[c] == 1 for r, c, _, _ in cand):
            members = {r: [c] for r, c, _, _ in cand}  # no conflict: nothing to assign
        else:
            mat = np.full((n, m), _BIG_COST)
            for r, c, _, cc in cand:
                mat[r, c] = cc
            rows, cols = linear_sum_assignment(mat)
            ok = {(r, c) for r, c, _, _ in cand}
            members = {r: [c] for r, c in zip(rows.tolist(), cols.tolist(), strict=True)
                       if (r, c) in ok}
            # Gated detections no track was assigned join the nearest assigned
            # track of the same angle status (azimuth with azimuth, range-only
            # with range-only).
            taken = {mm[0] for mm in members.values()}
            best: dict[int, tuple[float, int]] = {}
            for r, c, dd, _ in cand:
                if c in taken or r not in members:
                    continue
                if not all_az:
                    same = live[r].has_az == (det_az is None or det_az[c])
                    p = members[r][0]
                    if not same or (det_az is not None and det_az[p] != det_az[c]):
                        continue
                if c not in best or dd < best[c][0]:
                    best[c] = (dd, r)
            for c in sorted(best):
                members[best[c][1]].append(c)
        inside = set(c for _, c, _, _ in cand)
        return sorted(members.items()), [j for j in range(m) if j not in inside]

    def _correct(self, t: _Track, zd: tuple[float, float, float], det_has_az: bool) -> None:
        """EKF update of ``t`` with one detection (range, range rate, azimuth)."""
        cfg = self.config
        t.hits += 1
        t.misses = 0
        if not t.has_az and det_has_az:
            # A range-only track meets an angle measurement: restart its state from it.
            self._init_state(t, zd[0], zd[1], zd[2], True)
            return
        (
            r, rr, az, ux, uy, a, b, c, d,
            k00, k10, k20, k30, k01, k11, k21, k31, k02, k12, k22, k32,
            s00, s01, s02, s11, s12, s22,
            d00, d01, d02, d11, d12, d22,
        ) = t.lin  # fmt: skip
        r0, r1, r2_az = self._r
        e0 = zd[0] - r
        e1 = zd[1] - rr
        use3 = det_has_az and t.has_az
        if use3:
            e2 = _wrap(zd[2] - az)
            dof = 3.0
        else:  # update in range and range rate only: drop H's azimuth row
            e2 = 0.0
            k02 = k12 = k22 = k32 = s02 = s12 = d02 = d12 = 0.0
            s22 = r2_az
            d22 = 0.0
            dof = 2.0
        i00, i01, i02, i11, i12, i22, _ = _sym3_inv(s00, s01, s02, s11, s12, s22)
        w0 = i00 * e0 + i01 * e1 + i02 * e2
        w1 = i01 * e0 + i11 * e1 + i12 * e2
        w2 = i02 * e0 + i12 * e1 + i22 * e2
        level = (1.0 - cfg.maneuver_nis_smoothing) * t.nis + cfg.maneuver_nis_smoothing * (
            e0 * w0 + e1 * w1 + e2 * w2
        ) / dof
        t.nis = level
        p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = t.p
        if level > cfg.maneuver_nis_threshold:
            # Manoeuvre: this prediction gets the manoeuvre process noise (P + dQ).
            L = t.lat
            dpp, dpv, dvv = self._dq
            p00, p02, p22 = p00 + dpp, p02 + dpv, p22 + dvv
            p11, p13, p33 = p11 + L * dpp, p13 + L * dpv, p33 + L * dvv
            k00, k10, k20, k30 = (
                k00 + dpp * ux,
                k10 + L * dpp * uy,
                k20 + dpv * ux,
                k30 + L * dpv * uy,
            )
            k01 += dpp * a + dpv * ux
            k11 += L * (dpp * b + dpv * uy)
            k21 += dpv * a + dvv * ux
            k31 += L * (dpv * b + dvv * uy)
            if use3:
                k02, k12, k22, k32 = (
                    k02 + dpp * c,
                    k12 + L * dpp * d,
                    k22 + dpv * c,
                    k32 + L * dpv * d,
                )
            s00, s01, s02 = s00 + d00, s01 + d01, s02 + d02
            s11, s12, s22 = s11 + d11, s12 + d12, s22 + d22
            i00, i01, i02, i11, i12, i22, _ = _sym3_inv(s00, s01, s02, s11, s12, s22)
            w0 = i00 * e0 + i01 * e1 + i02 * e2
            w1 = i01 * e0 + i11 * e1 + i12 * e2
            w2 = i02 * e0 + i12 * e1 + i22 * e2
        # x += K e with K = P H^T S^-1, i.e. P H^T (S^-1 e).
        t.x += k00 * w0 + k01 * w1 + k02 * w2
        t.y += k10 * w0 + k11 * w1 + k12 * w2
        t.vx += k20 * w0 + k21 * w1 + k22 * w2
        t.vy += k30 * w0 + k31 * w1 + k32 * w2
        # P -= K (P H^T)^T
        g00 = k00 * i00 + k01 * i01 + k02 * i02
        g01 = k00 * i01 + k01 * i11 + k02 * i12
        g02 = k00 * i02 + k01 * i12 + k02 * i22
        g10 = k10 * i00 + k11 * i01 + k12 * i02
        g11 = k10 * i01 + k11 * i11 + k12 * i12
        g12 = k10 * i02 + k11 * i12 + k12 * i22
        g20 = k20 * i00 + k21 * i01 + k22 * i02
        g21 = k20 * i01 + k21 * i11 + k22 * i12
        g22 = k20 * i02 + k21 * i12 + k22 * i22
        g30 = k30 * i00 + k31 * i01 + k32 * i02
        g31 = k30 * i01 + k31 * i11 + k32 * i12
        g32 = k30 * i02 + k31 * i12 + k32 * i22
        t.p = (
            p00 - (g00 * k00 + g01 * k01 + g02 * k02),
            p01 - (g00 * k10 + g01 * k11 + g02 * k12),
            p02 - (g00 * k20 + g01 * k21 + g02 * k22),
            p03 - (g00 * k30 + g01 * k31 + g02 * k32),
            p11 - (g10 * k10 + g11 * k11 + g12 * k12),
            p12 - (g10 * k20 + g11 * k21 + g12 * k22),
            p13 - (g10 * k30 + g11 * k31 + g12 * k32),
            p22 - (g20 * k20 + g21 * k21 + g22 * k22),
            p23 - (g20 * k30 + g21 * k31 + g22 * k32),
            p33 - (g30 * k30 + g31 * k31 + g32 * k32),
        )

    def _manage(self, assigned: set[int]) -> None:
        """Misses, M-of-N confirmation and deletion."""
        cfg = self.config
        m_hits, n_cycles, max_miss = cfg.confirm_m, cfg.confirm_n, cfg.max_coast_misses
        cycle = self._cycle
        keep = []
        for i, t in enumerate(self._live):
            if i not in assigned:
                t.misses += 1
            if t.confirmed:
                if t.misses <= max_miss:
                    keep.append(t)
                continue
            if t.hits >= m_hits:
                t.confirmed = True
                keep.append(t)
            # A tentative track goes as soon as it can no longer reach M hits
            # within its first N cycles (the birth cycle is the first).
            elif t.hits + (n_cycles - 1 - (cycle - t.born)) >= m_hits:
                keep.append(t)
        self._live = keep

    def _merge(self) -> None:
        """Merge tracks of one object (``TrackerConfig`` docstring): the younger into the older.

        The merged estimate matches the two tracks' mean and spread (equal
        weights): x = (x1 + x2) / 2, P = (P1 + P2) / 2 + d d^T / 4, d = x1 - x2.
        """
        cfg = self.config
        lat, dr_max, drr_max = cfg.merge_lateral_m, cfg.merge_range_m, cfg.merge_range_rate_mps
        rows = []
        for t in self._live:
            if t.has_az:
                r = math.hypot(t.x, t.y) or 1e-9
                rows.append((r, (t.x * t.vx + t.y * t.vy) / r, t))
        rows.sort(key=lambda row: row[0])  # by range: only neighbours within dr_max compare
        pairs = []
        for i, (ri, vi, a) in enumerate(rows):
            for rj, vj, b in rows[i + 1:]:
                if rj - ri > dr_max:
                    break
                if abs(vi - vj) <= drr_max and abs(a.y - b.y) <= lat:
                    pairs.append((a, b) if (a.born, a.id) < (b.born, b.id) else (b, a))
        if not pairs:
            return
        gone: set[int] = set()
        for a, b in sorted(pairs, key=lambda ab: (ab[0].born, ab[0].id)):  # oldest first
            if id(a) in gone or id(b) in gone:
                continue
            d = (a.x - b.x, a.y - b.y, a.vx - b.vx, a.vy - b.vy)
            a.x, a.y, a.vx, a.vy = (
                0.5 * (a.x + b.x), 0.5 * (a.y + b.y), 0.5 * (a.vx + b.vx), 0.5 * (a.vy + b.vy)
            )
            a.p = tuple(
                0.5 * (pa + pb) + 0.25 * d[u] * d[v]
                for pa, pb, (u, v) in zip(a.p, b.p, _UPPER, strict=True)
            )
            a.hits = max(a.hits, b.hits)
            a.misses = min(a.misses, b.misses)
            a.confirmed = a.confirmed or b.confirmed
            gone.add(id(b))
        self._live = [t for t in self._live if id(t) not in gone]

    def _init_state(self, t: _Track, rng: float, rate: float, az: float, has_az: bool) -> None:
        """State and covariance of ``t`` from one detection.

        With azimuth: position from polar (azimuth variance from
        ``TrackerConfig.azimuth_variance``); vx from the range rate under the
        prior vy ~ N(0, init_lateral_speed_sigma^2) (road users mostly move
        along the road); the covariance is the measurement covariance carried
        through the Jacobian of that map. Without: x = range, vx = range rate,
        no lateral part.
        """
        cfg = self.config
        sr2, sv2, sa2 = self._r
        sa2 += self._ext2 / (rng * rng)
        t.has_az = has_az
        t.lat = 1.0 if has_az else 0.0
        t.nis = 1.0
        if not has_az:
            t.x, t.y, t.vx, t.vy = rng, 0.0, rate, 0.0
            t.p = (sr2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, sv2, 0.0, 0.0)
            return
        c = max(math.cos(az), 0.1)  # vx = rate / cos(az) needs az away from 90 deg
        s = math.sin(az)
        sl2 = cfg.init_lateral_speed_sigma_mps**2
        rs, rc = rng * s, rng * c
        t.x, t.y, t.vx, t.vy = rc, rs, rate / c, 0.0
        t.p = (
            c * c * sr2 + rs * rs * sa2,
            c * s * sr2 - rs * rc * sa2,
            0.0,
            0.0,
            s * s * sr2 + rc * rc * sa2,
            0.0,
            0.0,
            (sv2 + s * s * sl2) / (c * c),
            -s / c * sl2,
            sl2,
        )

    def _birth(
        self,
        births: list[int] | range,
        zl: list[tuple[float, float, float]],
        det_az: list[bool] | None,
        snr: np.ndarray,
    ) -> None:
        """Start tentative tracks from ``births`` (detections outside every gate)."""
        room = self.config.max_tracks - len(self._live)
        if room <= 0:
            return
        if len(births) > room:  # keep the strongest
            snr_l = snr.tolist()
            births = sorted(sorted(births, key=lambda j: -snr_l[j])[:room])
        confirmed = self.config.confirm_m <= 1
        for j in births:
            t = _Track(self._next_id, self._cycle)
            self._next_id += 1
            t.confirmed = confirmed
            rng, rate, az = zl[j]
            self._init_state(t, rng, rate, az, True if det_az is None else det_az[j])
            self._live.append(t)

    def _snapshot(self) -> Tracks:
        live = self._live
        n = len(live)
        if n == 0:
            return _EMPTY_TRACKS
        min_rate = self.config.dtheta_dr_min_range_rate_mps
        cycle = self._cycle
        rows = []
        counts = []
        for t in live:
            x, y, vx, vy = t.x, t.y, t.vx, t.vy
            r = math.sqrt(x * x + y * y) or 1e-9
            rr = (x * vx + y * vy) / r
            # d theta / dR = (d theta / dt) / (dR / dt) = (x vy - y vx) / (R^2 dR/dt)
            dtdr = 0.0 if abs(rr) < min_rate else (x * vy - y * vx) / (r * r * rr)
            p = t.p  # expand the 10 unique entries to the row-major 4x4
            rows.append(
                (x, y, vx, vy, r, rr, math.atan2(y, x), dtdr, p[0], p[1], p[2], p[3],
                 p[1], p[4], p[5], p[6], p[2], p[5], p[7], p[8], p[3], p[6], p[8], p[9])
            )  # fmt: skip
            counts.append((t.id, cycle - t.born, t.hits, t.misses, t.confirmed, t.has_az))
        f = np.array(rows)
        ints = np.array(counts, dtype=np.int64).T
        flags = ints[4:6].astype(bool)
        return Tracks(
            ints[0], *f[:, :8].T, ints[1], ints[2], ints[3], *flags, f[:, 8:].reshape(n, 4, 4)
        )
