"""The observation vector's layout, by name, shared by the env and every controller.

Layout (float32, length ``obs_size(k)``)::

    [EGO_SPEED, EGO_DECEL, track_0 fields..., track_1 fields..., ...]

Each of the K track slots holds ``TRACK_FIELDS`` in order; slots are sorted by
threat (most threatening first). An empty slot has ``present`` = 0, range
``EMPTY_RANGE_M``, ttc ``TTC_CAP_S`` and zeros elsewhere. A track from a radar that measures no
angle has ``angle_valid`` = 0 and azimuth, lateral offset, lateral speed and
d(theta)/dR set to 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
