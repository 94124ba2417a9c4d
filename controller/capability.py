"""What the brake really achieves, estimated from the car's own measured deceleration.

A deployable controller knows the car's nominal (dry-road) brake limit and
delay (``env.vehicle.VehicleCapability``), never the road's friction. On a wet
or snowy road the brake delivers less: the env maps an action a to the demand
clip(a, 0, 1) x the car's *real* limit (min(brake cap, mu g)), so a held
action fraction f settles at f x the real limit. ``BrakeCapabilityEstimate``
watches the observation's own deceleration (``EGO_DECEL``, the car's
accelerometer) while the controller holds one braking fraction: once that
fraction has been held for the brake delay plus three lag constants (95 % of a
step settled), the real limit is estimated as the achieved deceleration over
the fraction, kept between ``MIN_SHARE`` (0.1) of the nominal limit and the
nominal limit. Until such a sample exists, and
after ``reset``, the estimate is the nominal limit: nothing can be learnt
about the road before the car has braked on it.

With full braking (f = 1) the estimate is the achieved deceleration itself,
whatever the env's mapping; the rules use it to cap their stage decelerations
and to compute their stopping distances and times from what the brake gives.
"""

from __future__ import annotations

import math
from collections import deque

from env.vehicle import VehicleCapability
from radar.validation import require_range

#: Fractions below this carry too little signal to estimate the limit from.
MIN_FRACTION = 0.2
#: Below this speed the car may stop inside the window (the deceleration drops to 0).
MIN_SPEED_MPS = 1.0
#: The estimate never goes below this share of the nominal limit (mu 0.1: ice).
MIN_SHARE = 0.1


class BrakeCapabilityEstimate:
    """The car's real brake limit as its own braking shows it (module docstring)."""

    def __init__(self, capability: VehicleCapability, cycle_time_s: float = 0.05) -> None:
        self.cycle_time_s = require_range(
            "BrakeCapabilityEstimate", "cycle_time_s", cycle_time_s, 0.0, 1.0, lo_open=True
        )
        self.reset(capability)

    def reset(self, capability: VehicleCapability) -> None:
        """A new episode (and car): back to the nominal limit."""
        self.capability = capability
        settle = capability.dead_time_s + 3.0 * capability.actuator_tau_s
        self._window: deque[float] = deque(maxlen=max(2, math.ceil(settle / self.cycle_time_s)))
        self.limit_mps2 = float(capability.max_decel_mps2)
        self.measured = False

    def observe(self, decel_mps2: float, speed_mps: float) -> float:
        """This cycle's measured deceleration and speed; returns the limit estimate.

        Call before choosing this cycle's action; ``commanded`` records it after.
        """
        w = self._window
        if (
            len(w) == w.maxlen
            and speed_mps > MIN_SPEED_MPS
            and w[0] >= MIN_FRACTION
            and max(w) - min(w) <= 1e-6
        ):
            achieved = max(float(decel_mps2), 0.0) / w[0]
            nominal = float(self.capability.max_decel_mps2)
            self.limit_mps2 = min(max(achieved, MIN_SHARE * nominal), nominal)
            self.measured = True
        return self.limit_mps2

    def commanded(self, fraction: float) -> None:
        """The action fraction (clip(a, 0, 1)) sent this cycle."""
        self._window.append(min(max(float(fraction), 0.0), 1.0))
