"""Hold a braking decision until the ego stops or the threat is gone.

A memoryless rule chatters: braking harder than the rule assumed makes the
danger test false on the next cycle, the brake releases, the car (which holds
its speed when not braking) closes in again, and so on. Production AEB latches
instead. ``BrakeLatch`` keeps a decision engaged until either the ego has
stopped, or for ``release_cycles`` consecutive cycles no in-path track is a
threat (``threat_persists``): an in-path track is a threat while it closes
faster than ``release_closing_speed_mps``, or while it is (about) stationary on
the ground and still ahead of a moving ego, so braking for a stopped car always
ends at standstill, and braking for a slower car ends once its speed is matched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radar.validation import require_int, require_range


@dataclass(frozen=True)
class LatchConfig:
    """When a latched brake lets go (see the module docstring)."""

    stop_speed_mps: float = 0.05
    release_closing_speed_mps: float = 0.5
    stationary_speed_mps: float = 1.0
    release_cycles: int = 3

    def __post_init__(self) -> None:
        require_range("LatchConfig", "stop_speed_mps", self.stop_speed_mps, 0.0, 5.0)
        require_range(
            "LatchConfig",
            "release_closing_speed_mps",
            self.release_closing_speed_mps,
            0.0,
            10.0,
            lo_open=True,
        )
        require_range("LatchConfig", "stationary_speed_mps", self.stationary_speed_mps, 0.0, 10.0)
        require_int("LatchConfig", "release_cycles", self.release_cycles, 1, 1000)


def threat_persists(
    ego_speed_mps: float,
    range_rate_mps: np.ndarray,
    candidate: np.ndarray,
    config: LatchConfig,
) -> bool:
    """Whether any candidate (confirmed, in-path) track still needs braking for."""
    rr = np.asarray(range_rate_mps, dtype=float)
    mask = np.asarray(candidate, dtype=bool)
    closing = -rr
    lead_ground_speed = ego_speed_mps + rr
    closing_fast = closing > config.release_closing_speed_mps
    stationary_ahead = (lead_ground_speed < config.stationary_speed_mps) & (closing > 0.0)
    return bool(np.any(mask & (closing_fast | stationary_ahead)))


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
