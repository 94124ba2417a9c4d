"""Staged time-to-collision AEB: warning, two partial braking stages, full braking.

This follows the widely copied MATLAB "Autonomous Emergency Braking with
Sensor Fusion" example (REFERENCES.md, "Rule-based AEB practice"). With own
speed v, each stage has a stopping time, the time to stop from v at that
stage's deceleration, and a stage triggers when the time to collision of an
in-path track falls below its stopping time plus a margin (0.1 s):

    stage      deceleration             trigger: TTC <
    FCW        (warning only)           t_react + v / a_driver + margin
    PB1        3.8 m/s^2                v / 3.8 + margin
    PB2        5.3 m/s^2                v / 5.3 + margin
    FB         9.8 m/s^2 (car's limit)  v / min(9.8, limit) + margin

The forward collision warning leaves the driver a reaction time (1.2 s) plus
the time to stop braking at a driver's deceleration a_driver (4 m/s^2 in the
example; a setting). Each stage's deceleration, and so its stopping time, is
capped at the car's brake limit (on a slippery road full braking is weaker and
must start earlier). As in the example, the stopping times use own speed, not
closing speed, so a slower lead triggers the stages earlier than strictly
needed.

TTC = R / (-dR/dt) of a confirmed track that closes faster than
``min_closing_speed_mps`` and is in path: lateral offset |y| <= ``half_width_m``;
a track without a measured angle (``angle_valid`` = 0) counts as in path, the
radar cannot place it. ``half_width_m`` = 1.2 m: Euro NCAP's least overlap,
50 %, puts the target's centre line half the ego's width (0.9 m) off the
ego's, plus 0.3 m for the track's lateral error (0.1-0.3 m RMS, fmcw_dbf); a
car in the next lane (3.5 m) keeps its track beyond 1.8 m.

A stage counts once it held in 2 of the last 3 cycles (``persistence``,
``controller.persistence``): the highest stage reached in at least M of the
last N cycles. A threat that holds is acted on one cycle (50 ms) later; a
single-cycle excursion of a track (a wide car's detections wandering across
its face) never is. Braking stages latch (``controller.latch``): the stage
only escalates, and the brake holds until standstill or the threat is gone.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.base import Controller, decel_to_action, max_brake_from_info, register_controller
from controller.latch import BrakeLatch, LatchConfig, threat_persists
from controller.persistence import Persistence, PersistenceConfig
from env.observation import DecodedObservation, decode
from radar.validation import require_range

#: Stage numbers, in escalating order.
NONE, FCW, PB1, PB2, FB = 0, 1, 2, 3, 4
STAGE_NAMES = ("none", "fcw", "pb1", "pb2", "fb")


@dataclass(frozen=True)
class TtcAebConfig:
    """Settings of the staged AEB (defaults: the MATLAB example)."""

    reaction_time_s: float = 1.2
    driver_decel_mps2: float = 4.0
    pb1_decel_mps2: float = 3.8
    pb2_decel_mps2: float = 5.3
    fb_decel_mps2: float = 9.8
    time_margin_s: float = 0.1
    half_width_m: float = 1.2
    min_closing_speed_mps: float = 0.1
    max_brake_mps2: float | None = None
    latch: LatchConfig = field(default_factory=LatchConfig)
    persistence: PersistenceConfig = field(default_factory=PersistenceConfig)

    def __post_init__(self) -> None:
        owner = "TtcAebConfig"
        require_range(owner, "reaction_time_s", self.reaction_time_s, 0.0, 5.0)
        require_range(owner, "driver_decel_mps2", self.driver_decel_mps2, 0.0, 15.0, lo_open=True)
        require_range(owner, "pb1_decel_mps2", self.pb1_decel_mps2, 0.0, 15.0, lo_open=True)
        require_range(owner, "pb2_decel_mps2", self.pb2_decel_mps2, self.pb1_decel_mps2, 15.0)
        require_range(owner, "fb_decel_mps2", self.fb_decel_mps2, self.pb2_decel_mps2, 30.0)
        require_range(owner, "time_margin_s", self.time_margin_s, 0.0, 2.0)
        require_range(owner, "half_width_m", self.half_width_m, 0.0, 5.0, lo_open=True)
        require_range(owner, "min_closing_speed_mps", self.min_closing_speed_mps, 0.0, 10.0)
        if self.max_brake_mps2 is not None:
            require_range(owner, "max_brake_mps2", self.max_brake_mps2, 0.0, 30.0, lo_open=True)
        if not isinstance(self.latch, LatchConfig):
            raise ValueError(f"{owner}.latch must be a LatchConfig, got {self.latch!r}")
        if not isinstance(self.persistence, PersistenceConfig):
            raise ValueError(
                f"{owner}.persistence must be a PersistenceConfig, got {self.persistence!r}"
            )

    def stage_decels(self, max_brake_mps2: float) -> np.ndarray:
        """Deceleration per braking stage (PB1, PB2, FB), capped by the car."""
        decels = np.array([self.pb1_decel_mps2, self.pb2_decel_mps2, self.fb_decel_mps2])
        return np.minimum(decels, max_brake_mps2)


def stage_thresholds(
    ego_speed_mps: float, config: TtcAebConfig, max_brake_mps2: float
) -> np.ndarray:
    """TTC thresholds (s) of FCW, PB1, PB2, FB at own speed ``ego_speed_mps``."""
    v = max(float(ego_speed_mps), 0.0)
    fcw = config.reaction_time_s + v / config.driver_decel_mps2
    braking = v / config.stage_decels(max_brake_mps2)
    return np.concatenate(([fcw], braking)) + config.time_margin_s


def time_to_collision(
    range_m: np.ndarray, range_rate_mps: np.ndarray, min_closing_speed_mps: float = 0.0
) -> np.ndarray:
    """R / closing speed; inf where the closing speed is at most the minimum."""
    r = np.asarray(range_m, dtype=float)
    closing = -np.asarray(range_rate_mps, dtype=float)
    out = np.full(np.broadcast(r, closing).shape, np.inf)
    ok = closing > max(min_closing_speed_mps, 0.0)
    np.divide(r, closing, out=out, where=ok)
    return out


def stage_for_ttc(ttc_s: float, thresholds: np.ndarray) -> int:
    """The highest stage whose threshold the TTC is below (0 when none)."""
    below = np.flatnonzero(ttc_s < np.asarray(thresholds))
    return int(below[-1]) + 1 if below.size else NONE


class TtcAebController(Controller):
    """Staged AEB on the smallest TTC among confirmed in-path tracks."""

    name = "ttc"

    def __init__(self, config: TtcAebConfig | None = None) -> None:
        super().__init__()
        self.config = TtcAebConfig() if config is None else config
        self._latch = BrakeLatch(self.config.latch)
        self._persistence = Persistence(self.config.persistence)
        self.stage = NONE
        self.min_ttc_s = np.inf

    def reset(self) -> None:
        self._latch.reset()
        self._persistence.reset()
        self.stage = NONE
        self.warning = False
        self.min_ttc_s = np.inf

    def candidates(self, o: DecodedObservation) -> np.ndarray:
        """Confirmed tracks in path (|y| <= half-width, or angle unknown)."""
        t = o.tracks
        confirmed = (t["present"] > 0.5) & (t["confirmed"] > 0.5)
        lateral_ok = np.abs(t["lateral_offset"]) <= self.config.half_width_m
        return confirmed & (lateral_ok | (t["angle_valid"] <= 0.5))

    def act(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        cfg = self.config
        o = decode(obs)
        max_brake = max_brake_from_info(info, cfg.max_brake_mps2)
        candidate = self.candidates(o)
        ttc = time_to_collision(
            o.tracks["range"], o.tracks["range_rate"], cfg.min_closing_speed_mps
        )
        ttc = np.where(candidate, ttc, np.inf)
        self.min_ttc_s = float(ttc.min()) if ttc.size else np.inf
        now = self._persistence.update(
            stage_for_ttc(self.min_ttc_s, stage_thresholds(o.ego_speed, cfg, max_brake))
        )

        threat = threat_persists(o, cfg.latch)
        latched_before = self._latch.engaged
        braking = self._latch.update(now >= PB1, o.ego_speed, threat)
        if braking:
            self.stage = max(now, self.stage if latched_before else NONE, PB1)
        else:
            self.stage = now if now == FCW else NONE
        self.warning = self.stage >= FCW
        if self.stage < PB1:
            return decel_to_action(0.0, max_brake)
        return decel_to_action(float(cfg.stage_decels(max_brake)[self.stage - PB1]), max_brake)


register_controller("ttc", lambda **kw: TtcAebController(TtcAebConfig(**kw)))
