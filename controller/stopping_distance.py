"""The Nissan patent's stopping-distance rule (US 4,110,754, FIG. 8; PATENT_NOTES.md §1).

For each confirmed track, with own speed Va and closing speed Vr = -dR/dt:

- the stopping distance Ra = Va^2 / (2 alpha) when the object is stationary
  (Vr ~= Va), and Ra = Vr (2 Va - Vr) / (2 alpha) when Va > Vr (a moving
  object: own braking distance minus the object's, both braking at alpha; the
  two forms join at Vr = Va);
- the in-path tests |theta| <= l_path / R and |d theta / dR| <= l_path / R^2
  (both say "lateral offset within +-l_path");
- danger when both in-path tests hold and R <= Ra + margin. The OCR of the
  patent reads "R >= Ra"; physically the danger is the range at or inside the
  stopping distance, so this module implements R <= Ra (PATENT_NOTES.md says
  the same).

On danger the controller warns and brakes at ``brake_decel_mps2`` (the car's
full brake by default); a latch (``controller.latch``) holds the brake until
standstill or until the threat is gone, because the memoryless rule would
release as soon as braking harder than alpha made R > Ra again.

Tracks whose angle the radar did not measure (``angle_valid`` = 0, e.g. a
range-only multi-frequency CW radar) count as in path: the radar cannot tell
where they are laterally, and a warning system must not ignore an object it
cannot place. Such a radar therefore also reacts to objects in adjacent lanes.

Objects closing faster than own speed (oncoming, Vr > Va) use the stationary
form Va^2 / (2 alpha), the own braking distance; the patent does not cover
them. Objects that are not closing (Vr <= 0) are never a danger.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.base import Controller, decel_to_action, max_brake_from_info, register_controller
from controller.latch import BrakeLatch, LatchConfig, threat_persists
from env.observation import DecodedObservation, decode
from radar.validation import require_range


def stopping_distance(
    va: np.ndarray | float,
    vr: np.ndarray | float,
    alpha: float,
    stationary_tolerance: float = 0.0,
) -> np.ndarray:
    """Ra (m) for own speed ``va`` and closing speed ``vr`` (m/s), deceleration ``alpha``.

    Stationary form Va^2 / (2 alpha) when vr >= va - stationary_tolerance (and
    for vr > va, see the module docstring); moving form Vr (2 Va - Vr) / (2 alpha)
    otherwise. Vectorised over va and vr.
    """
    va_a = np.asarray(va, dtype=float)
    vr_a = np.asarray(vr, dtype=float)
    alpha = require_range("stopping_distance", "alpha", alpha, 0.0, np.inf, lo_open=True)
    stationary = vr_a >= va_a - stationary_tolerance
    ra_stationary = va_a * va_a / (2.0 * alpha)
    ra_moving = vr_a * (2.0 * va_a - vr_a) / (2.0 * alpha)
    return np.where(stationary, ra_stationary, ra_moving)


def in_path(
    theta: np.ndarray | float,
    dtheta_dr: np.ndarray | float,
    r: np.ndarray | float,
    l_path: float,
) -> np.ndarray:
    """The patent's two in-path tests: |theta| <= l/R and |dtheta/dR| <= l/R^2."""
    th = np.asarray(theta, dtype=float)
    dth = np.asarray(dtheta_dr, dtype=float)
    rr = np.asarray(r, dtype=float)
    with np.errstate(divide="ignore"):
        return (np.abs(th) <= l_path / rr) & (np.abs(dth) <= l_path / (rr * rr))


@dataclass(frozen=True)
class StoppingDistanceConfig:
    """Settings of the patent rule.

    alpha_mps2: the deceleration assumed in Ra (lower = earlier warning).
    l_path_m: the lateral half-width of the path for the in-path tests.
    margin_m: danger when R <= Ra + margin_m (covers actuator lag).
    stationary_tolerance_mps: Vr within this of Va counts as a stationary object.
    brake_decel_mps2: braking applied on danger; None = the car's full brake.
    max_brake_mps2: what action +1 means; None = read from info["ego_vehicle"].
    """

    alpha_mps2: float = 5.0
    l_path_m: float = 1.2
    margin_m: float = 2.0
    stationary_tolerance_mps: float = 1.0
    brake_decel_mps2: float | None = None
    max_brake_mps2: float | None = None
    latch: LatchConfig = field(default_factory=LatchConfig)

    def __post_init__(self) -> None:
        owner = "StoppingDistanceConfig"
        require_range(owner, "alpha_mps2", self.alpha_mps2, 0.0, 15.0, lo_open=True)
        require_range(owner, "l_path_m", self.l_path_m, 0.0, 5.0, lo_open=True)
        require_range(owner, "margin_m", self.margin_m, 0.0, 50.0)
        require_range(owner, "stationary_tolerance_mps", self.stationary_tolerance_mps, 0.0, 10.0)
        if self.brake_decel_mps2 is not None:
            require_range(owner, "brake_decel_mps2", self.brake_decel_mps2, 0.0, 30.0, lo_open=True)
        if self.max_brake_mps2 is not None:
            require_range(owner, "max_brake_mps2", self.max_brake_mps2, 0.0, 30.0, lo_open=True)
        if not isinstance(self.latch, LatchConfig):
            raise ValueError(f"{owner}.latch must be a LatchConfig, got {self.latch!r}")


class StoppingDistanceController(Controller):
    """Warn and brake when an in-path track is inside the stopping distance."""

    name = "stopping_distance"

    def __init__(self, config: StoppingDistanceConfig | None = None) -> None:
        super().__init__()
        self.config = StoppingDistanceConfig() if config is None else config
        self._latch = BrakeLatch(self.config.latch)
        self.danger = False

    def reset(self) -> None:
        self._latch.reset()
        self.warning = False
        self.danger = False

    def assess(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per track slot: (danger, in-path candidate) boolean arrays."""
        return self._assess(decode(obs))

    def _assess(self, o: DecodedObservation) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        t = o.tracks
        confirmed = (t["present"] > 0.5) & (t["confirmed"] > 0.5)
        r = t["range"]
        vr = -t["range_rate"]
        angle_valid = t["angle_valid"] > 0.5
        path = in_path(t["azimuth"], t["dtheta_dr"], r, cfg.l_path_m) | ~angle_valid
        candidate = confirmed & path
        ra = stopping_distance(o.ego_speed, vr, cfg.alpha_mps2, cfg.stationary_tolerance_mps)
        danger = candidate & (vr > 0.0) & (r <= ra + cfg.margin_m)
        return danger, candidate

    def act(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        cfg = self.config
        o = decode(obs)
        danger, _ = self._assess(o)
        self.danger = bool(danger.any())
        threat = threat_persists(o, cfg.latch)
        braking = self._latch.update(self.danger, o.ego_speed, threat)
        self.warning = braking
        max_brake = max_brake_from_info(info, cfg.max_brake_mps2)
        if not braking:
            return decel_to_action(0.0, max_brake)
        decel = max_brake if cfg.brake_decel_mps2 is None else cfg.brake_decel_mps2
        return decel_to_action(decel, max_brake)


register_controller(
    "stopping_distance",
    lambda **kw: StoppingDistanceController(StoppingDistanceConfig(**kw)),
)
