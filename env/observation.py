"""The observation vector's layout, by name, shared by the env and every controller.

Layout (float32, length ``obs_size(k)``)::

    [EGO_SPEED, EGO_DECEL, track_0 fields..., track_1 fields..., ...]

Each of the K track slots holds ``TRACK_FIELDS`` in order; slots are sorted by
threat (most threatening first). An empty slot has ``present`` = 0, range
``EMPTY_RANGE_M``, ttc ``TTC_CAP_S`` and zeros elsewhere. A track from a radar that measures no
angle has ``angle_valid`` = 0, and its angle fields then state only what such a
radar knows, that the object lies somewhere in its beam: ``azimuth`` is the
bound b of |theta| (the beam's half-angle, 90 deg unless the caller knows the
beam), ``lateral_offset`` the bound R sin(b) of |y|, lateral speed and
d(theta)/dR 0. An in-path test on these fields holds only where the whole beam
lies inside the path (R sin(b) within the path's half-width), never by
default: a range-only radar cannot tell its lane from the next one.

A structure the ego drives under is no threat and fills no slot: a track the
tracker flags overhead (``Tracks.overhead``, from its echo level against range,
``radar.elevation_evidence``) that is stationary (``drivable_overhead``, the
one predicate for every consumer: the learned policy, the patent rule and the
TTC AEB see only this vector). The layout does not change.

The encoding lives here beside the layout: ``threat_order`` ranks tracks,
``tracks_to_observation`` fills the slots, ``observation_bounds`` gives the
space's limits, ``decode`` names the parts of a vector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radar.tracking import Tracks

EGO_SPEED = 0  # own speed, m/s (>= 0)
EGO_DECEL = 1  # own deceleration, m/s^2 (positive when braking)
N_EGO = 2

TRACK_FIELDS: tuple[str, ...] = (
    "present",  # 1 if the slot holds a track
    "confirmed",  # 1 if the track passed M-of-N confirmation
    "range",  # m
    "range_rate",  # m/s, negative when closing
    "lateral_offset",  # y in the ego frame, m, positive left
    "lateral_speed",  # vy relative to the ego, m/s
    "azimuth",  # rad, positive left
    "dtheta_dr",  # d(azimuth)/d(range), rad/m (the Nissan patent's in-path test)
    "angle_valid",  # 1 if the radar measured the angle
    # Derived from the track's range and range rate alone (no truth): the two
    # quantities a braking decision turns on, given so a learned policy need
    # not learn the division.
    "ttc",  # range / closing speed, s; TTC_CAP_S when not closing
    "required_decel",  # closing speed^2 / (2 range), m/s^2: the constant
    #                    deceleration that would just avoid contact; 0 when not closing
)
N_TRACK_FIELDS = len(TRACK_FIELDS)
FIELD = {name: i for i, name in enumerate(TRACK_FIELDS)}
EMPTY_RANGE_M = 250.0
TTC_CAP_S = 20.0
REQUIRED_DECEL_CAP_MPS2 = 50.0
DEFAULT_K = 4

#: Lateral half-width of the ego's path for ranking tracks (half a lane), m.
IN_PATH_HALF_WIDTH_M = 1.75
#: How far ahead a track's lateral motion is extrapolated when ranking, s.
RANK_HORIZON_S = 2.0
#: A track is stationary when its range rate is within this of what a stationary
#: object at its azimuth and estimated height shows, m/s (``drivable_overhead``).
STATIONARY_RATE_TOLERANCE_MPS = 1.0

#: Observation bounds: the ego's (speed, deceleration) and each track field's.
EGO_BOUNDS = ((0.0, 100.0), (0.0, 30.0))
TRACK_BOUNDS = {
    "present": (0.0, 1.0),
    "confirmed": (0.0, 1.0),
    "range": (0.0, EMPTY_RANGE_M),
    "range_rate": (-100.0, 100.0),
    "lateral_offset": (-50.0, 50.0),
    "lateral_speed": (-50.0, 50.0),
    "azimuth": (-math.pi, math.pi),
    "dtheta_dr": (-1.0, 1.0),
    "angle_valid": (0.0, 1.0),
    "ttc": (0.0, TTC_CAP_S),
    "required_decel": (0.0, REQUIRED_DECEL_CAP_MPS2),
}


def obs_size(k: int = DEFAULT_K) -> int:
    return N_EGO + k * N_TRACK_FIELDS


def closing_features(range_m: float, range_rate_mps: float) -> tuple[float, float]:
    """(ttc, required_decel) of a track, capped at TTC_CAP_S and REQUIRED_DECEL_CAP_MPS2."""
    closing = -range_rate_mps
    if closing <= 0.0 or range_m <= 0.0:
        return TTC_CAP_S, 0.0
    ttc = min(range_m / closing, TTC_CAP_S)
    required = min(closing * closing / (2.0 * range_m), REQUIRED_DECEL_CAP_MPS2)
    return ttc, required


def observation_bounds(k: int = DEFAULT_K) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation vector with ``k`` track slots (fresh arrays)."""
    if k not in _BOUNDS:
        low = np.zeros(obs_size(k), np.float32)
        high = np.zeros(obs_size(k), np.float32)
        (low[EGO_SPEED], high[EGO_SPEED]), (low[EGO_DECEL], high[EGO_DECEL]) = EGO_BOUNDS
        for name, (lo, hi) in TRACK_BOUNDS.items():
            low[N_EGO + FIELD[name]::N_TRACK_FIELDS] = lo
            high[N_EGO + FIELD[name]::N_TRACK_FIELDS] = hi
        _BOUNDS[k] = (low, high)
    low, high = _BOUNDS[k]
    return low.copy(), high.copy()


_BOUNDS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def drivable_overhead(tracks: Tracks, ego_speed_mps: float) -> np.ndarray:
    """Per track: a structure the ego drives under, i.e. flagged overhead by the
    tracker and stationary.

    Stationary: the range rate lies within ``STATIONARY_RATE_TOLERANCE_MPS`` of
    the span a stationary object shows, from -v cos(az) (on the road) to
    -v cos(az) sqrt(1 - (h / R)^2) (at its estimated height h above the road,
    whose slant range closes more slowly up close). A moving object is never
    drivable, whatever its level did.
    """
    flagged = np.asarray(tracks.overhead, dtype=bool)
    if not flagged.any():
        return flagged
    r = np.maximum(tracks.range_m, 1e-9)
    h = np.nan_to_num(tracks.height_m, nan=0.0)
    on_road = -max(float(ego_speed_mps), 0.0) * np.cos(tracks.azimuth_rad)
    overhead = on_road * np.sqrt(np.clip(1.0 - (h / r) ** 2, 0.0, 1.0))
    rate = tracks.range_rate_mps
    tol = STATIONARY_RATE_TOLERANCE_MPS
    return flagged & (rate >= on_road - tol) & (rate <= overhead + tol)


def threat_order(tracks: Tracks, ego_speed_mps: float | None = None) -> list[int]:
    """Track indices, most threatening first.

    With ``ego_speed_mps``, tracks the ego drives under (``drivable_overhead``)
    are no threat and are left out. In-path first (|y| within ``IN_PATH_HALF_WIDTH_M`` now or after
    ``RANK_HORIZON_S`` of lateral motion, capped at the TTC; a track without
    azimuth counts as in path, its side being unknown), then confirmed before
    tentative, then by time to collision (range / closing speed), then by range.
    """
    rng = tracks.range_m.tolist()
    rate = tracks.range_rate_mps.tolist()
    y = tracks.y.tolist()
    vy = tracks.vy.tolist()
    conf = tracks.confirmed.tolist()
    has_az = tracks.has_azimuth.tolist()
    skip = ([False] * len(rng) if ego_speed_mps is None
            else drivable_overhead(tracks, ego_speed_mps).tolist())
    keys = []
    for i in range(len(rng)):
        if skip[i]:
            continue
        closing = -rate[i]
        ttc = rng[i] / closing if closing > 0.1 else math.inf
        if has_az[i]:
            y_ahead = y[i] + vy[i] * min(ttc, RANK_HORIZON_S)
            in_path = abs(y[i]) <= IN_PATH_HALF_WIDTH_M or abs(y_ahead) <= IN_PATH_HALF_WIDTH_M
        else:
            in_path = True
        keys.append((not in_path, not conf[i], ttc, rng[i], i))
    keys.sort()
    return [k[-1] for k in keys]


def tracks_to_observation(
    tracks: Tracks, ego_speed_mps: float, ego_decel_mps2: float, k: int = DEFAULT_K,
    no_angle_bound_rad: float = math.pi / 2,
) -> np.ndarray:
    """The observation vector from tracks and the ego's own sensors.

    Slots hold the K most threatening tracks (``threat_order``; structures the
    ego drives under, ``drivable_overhead``, are left out); a track
    without azimuth has ``angle_valid`` 0 and, in its angle fields, the bounds
    its radar's beam sets (module docstring): ``no_angle_bound_rad`` is that
    beam's half-angle (default 90 deg: nothing known). The beam bounds only a
    track detected this cycle: one that coasts (missed this cycle) may have
    left the beam sideways, so it gets 90 deg. Values are clipped to the
    observation space's bounds (``observation_bounds``).
    """
    if not 0.0 < no_angle_bound_rad <= math.pi / 2:
        raise ValueError(f"no_angle_bound_rad must be in (0, pi/2], got {no_angle_bound_rad!r}")
    sin_bound = math.sin(no_angle_bound_rad)
    values = [_clamp(ego_speed_mps, *EGO_BOUNDS[0]), _clamp(ego_decel_mps2, *EGO_BOUNDS[1])]
    order = threat_order(tracks, ego_speed_mps)[:k] if len(tracks) else []
    if order:
        cols = (tracks.confirmed, tracks.range_m, tracks.range_rate_mps, tracks.y, tracks.vy,
                tracks.azimuth_rad, tracks.dtheta_dr, tracks.has_azimuth)
        conf, rng, rate, y, vy, az, dtdr, has_az = (c.tolist() for c in cols)
        (r_lo, r_hi), (rr_lo, rr_hi), (y_lo, y_hi), (vy_lo, vy_hi), (a_lo, a_hi), (d_lo, d_hi) = (
            TRACK_BOUNDS[name] for name in ("range", "range_rate", "lateral_offset",
                                             "lateral_speed", "azimuth", "dtheta_dr"))
        for i in order:
            r, rr = _clamp(rng[i], r_lo, r_hi), _clamp(rate[i], rr_lo, rr_hi)
            if has_az[i]:
                values += (1.0, 1.0 if conf[i] else 0.0, r, rr, _clamp(y[i], y_lo, y_hi),
                           _clamp(vy[i], vy_lo, vy_hi), _clamp(az[i], a_lo, a_hi),
                           _clamp(dtdr[i], d_lo, d_hi), 1.0)
            else:
                coasting = tracks.misses[i] > 0  # only range-only tracks pay for this
                bound, sin_b = (math.pi / 2, 1.0) if coasting else (no_angle_bound_rad, sin_bound)
                values += (1.0, 1.0 if conf[i] else 0.0, r, rr,
                           _clamp(r * sin_b, y_lo, y_hi), 0.0,
                           _clamp(bound, a_lo, a_hi), 0.0, 0.0)
            values += closing_features(r, rr)
    values += _EMPTY_SLOT * (k - len(order))
    return np.array(values, dtype=np.float32)


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else float(v)


_EMPTY_SLOT = [0.0] * N_TRACK_FIELDS
_EMPTY_SLOT[FIELD["range"]] = EMPTY_RANGE_M
_EMPTY_SLOT[FIELD["ttc"]] = TTC_CAP_S


def track_index(slot: int, name: str) -> int:
    """Index of field ``name`` of track slot ``slot`` in the flat vector."""
    return N_EGO + slot * N_TRACK_FIELDS + FIELD[name]


@dataclass(frozen=True)
class DecodedObservation:
    """A flat observation split into ego values and per-slot track arrays."""

    ego_speed: float
    ego_decel: float
    tracks: dict[str, np.ndarray]  # field name -> array of length K

    @property
    def k(self) -> int:
        return int(self.tracks["present"].size)


def decode(obs: np.ndarray) -> DecodedObservation:
    """Name the parts of a flat observation vector (any K)."""
    vec = np.asarray(obs, dtype=float).reshape(-1)
    n_tracks, rest = divmod(vec.size - N_EGO, N_TRACK_FIELDS)
    if vec.size < N_EGO or rest:
        raise ValueError(
            f"observation has length {vec.size}; expected {N_EGO} + K * {N_TRACK_FIELDS}"
        )
    table = vec[N_EGO:].reshape(n_tracks, N_TRACK_FIELDS)
    tracks = {name: table[:, i].copy() for i, name in enumerate(TRACK_FIELDS)}
    return DecodedObservation(float(vec[EGO_SPEED]), float(vec[EGO_DECEL]), tracks)
