"""M-of-N persistence: act on a threat only once it has held in M of the last N cycles.

The tracker confirms that a track exists (M-of-N hits), not that its state is
right in every cycle: a track's lateral position or range rate can jump for a
cycle when the radar's detections of a wide car wander across its face, and a
rule evaluated on that one cycle would brake at full force for nothing.
Production AEB confirms the threat decision itself over a few cycles. With
M = 2 of N = 3 a threat that holds continuously is acted on one cycle (50 ms)
later than without; a single-cycle excursion is never acted on.

``Persistence.update(level)`` takes this cycle's level (a bool, or an int such
as a braking stage) and returns the highest level reached in at least M of the
last N cycles, i.e. the M-th largest of the window (0 / False until M cycles
are in).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from radar.validation import integer, require_int, validate_fields


@dataclass(frozen=True)
class PersistenceConfig:
    """A threat level counts once it held in ``m`` of the last ``n`` cycles."""

    m: int = integer(2, 1)
    n: int = integer(3, 1, 100)

    def __post_init__(self) -> None:
        validate_fields(self)
        require_int("PersistenceConfig", "m", self.m, 1, self.n)  # m of the last n


class Persistence:
    """The M-of-N filter over a per-cycle threat level (module docstring)."""

    def __init__(self, config: PersistenceConfig) -> None:
        self.config = config
        self._window: deque[int] = deque(maxlen=config.n)

    def reset(self) -> None:
        self._window.clear()

    def update(self, level: int | bool) -> int:
        """Record this cycle's level; the level held in at least M of the last N cycles."""
        self._window.append(int(level))
        m = self.config.m
        if len(self._window) < m:
            return 0
        return sorted(self._window, reverse=True)[m - 1]
