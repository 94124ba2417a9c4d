"""Hold a braking decision until the ego stops or the threat is gone.

A memoryless rule chatters: braking harder than the rule assumed makes the
danger test false on the next cycle, the brake releases, the car (which holds
its speed when not braking) closes in again, and so on. Production AEB latches
instead. ``BrakeLatch`` keeps a decision engaged until either the ego has
stopped, or for ``release_cycles`` consecutive cycles no held track is a threat
(``threat_persists``).

A held track is a confirmed track inside the hold corridor |y| <=
``hold_half_width_m`` (for a track without a measured angle, the bound of |y|
its radar's beam sets, ``env.observation``). The hold corridor is wider
than the trigger corridors (hysteresis): close in, a wide car's track wanders
laterally by a metre or more as the radar resolves different parts of its rear
face, and a brake that released on every wander would chatter; a car in the
adjacent lane (|y| ~ 3.5 m) stays outside it. A held track is a threat while it
closes faster than ``release_closing_speed_mps``, or while it is (about)
stationary on the ground and still ahead of a moving ego: braking for a
stopped car ends at standstill, braking for a slower car once its speed is
matched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from env.observation import DecodedObservation
from radar.validation import bounded, integer, validate_fields


@dataclass(frozen=True)
class LatchConfig:
    """When a latched brake lets go (see the module docstring)."""

    stop_speed_mps: float = bounded(0.05, 0.0, 5.0)
    release_closing_speed_mps: float = bounded(0.5, 0.0, 10.0, lo_open=True)
    stationary_speed_mps: float = bounded(1.0, 0.0, 10.0)
    release_cycles: int = integer(3, 1, 1000)
    hold_half_width_m: float = bounded(2.5, 0.0, 10.0)

    def __post_init__(self) -> None:
        validate_fields(self)


def threat_persists(obs: DecodedObservation, config: LatchConfig) -> bool:
    """Whether any held track (see the module docstring) still needs braking for."""
    t = obs.tracks
    held = (
        (t["present"] > 0.5)
        & (t["confirmed"] > 0.5)
        & (np.abs(t["lateral_offset"]) <= config.hold_half_width_m)
    )
    rr = t["range_rate"]
    closing = -rr
    lead_ground_speed = obs.ego_speed + rr
    closing_fast = closing > config.release_closing_speed_mps
    stationary_ahead = (lead_ground_speed < config.stationary_speed_mps) & (closing > 0.0)
    return bool(np.any(held & (closing_fast | stationary_ahead)))


class BrakeLatch:
    """Engaged from the first triggering cycle until stop or threat gone."""

    def __init__(self, config: LatchConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.engaged = False
        self._clear_cycles = 0

    def update(self, trigger: bool, ego_speed_mps: float, threat: bool) -> bool:
        """Advance one cycle; returns whether braking is engaged now."""
        if trigger:
            self.engaged = True
            self._clear_cycles = 0
        elif self.engaged:
            if ego_speed_mps <= self.config.stop_speed_mps:
                self.reset()
            elif threat:
                self._clear_cycles = 0
            else:
                self._clear_cycles += 1
                if self._clear_cycles >= self.config.release_cycles:
                    self.reset()
        return self.engaged
