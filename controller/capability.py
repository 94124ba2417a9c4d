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

``BrakeResponseEstimate`` (the learned policy's) needs no held fraction: it
runs the nominal actuator on the commanded fractions and fits the real limit to
the measured deceleration at every cycle, so a light, short probe brake shows
the road within the brake's delay. Both read only the observation and the
controller's own commands, never the road's friction. The env has no tyre slip
or ABS model (``env/vehicle.py``: the deceleration is the actuator's output
clipped at min(brake cap, mu g)), so the ratio of measured to commanded
deceleration is the whole signal; in a real car a light brake shows the road
only through the wheels' slip slope, less exactly.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from env.vehicle import VehicleCapability, VehicleParams, actuator_step_matrix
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


#: The nominal actuator's response to the commanded fractions (0-1) below this carries
#: too little of the road's limit to read it from the deceleration.
MIN_RESPONSE = 0.005


class BrakeResponseEstimate:
    """The real brake limit from the measured deceleration against the commands' response.

    What an ESC/ABS controller knows of the road once the car has braked on it,
    from its own signals only: the fractions it commanded and the car's measured
    deceleration (the observation's ``EGO_DECEL``). The nominal actuator
    (``VehicleCapability``'s dead time and lag, the env's own discretisation,
    ``env.vehicle.actuator_step_matrix``) is driven with the commanded fractions
    at a unit limit; its output r is the share of the real limit L the brake
    should deliver now, so the measured deceleration is d = L r. L is the
    least-squares fit sum(d r) / sum(r^2) over every cycle of the episode with r
    in [``MIN_RESPONSE``, 1] and the car moving faster than ``MIN_SPEED_MPS``,
    kept between ``MIN_SHARE`` of the nominal limit and the nominal limit.

    Unlike ``BrakeCapabilityEstimate`` it needs no held fraction: any brake
    demand, a light probe included, shows the limit within the brake's delay
    (the env maps a fraction to the same share of the real limit, so the ratio
    holds at every level; a real car's light brake shows the road only through
    its wheels' slip). Until a sample exists, and after ``reset``, the estimate
    is the nominal limit and ``measured`` is False.

    Per cycle: ``observe(decel, speed)`` before choosing the action, then
    ``commanded(fraction)`` with the fraction sent.
    """

    def __init__(self, capability: VehicleCapability, cycle_time_s: float = 0.05) -> None:
        self.cycle_time_s = require_range(
            "BrakeResponseEstimate", "cycle_time_s", cycle_time_s, 0.0, 1.0, lo_open=True
        )
        self.reset(capability)

    def reset(self, capability: VehicleCapability) -> None:
        """A new episode (and car): back to the nominal limit, the brake released."""
        self.capability = capability
        params = VehicleParams(actuator_tau_s=max(capability.actuator_tau_s, 0.005),
                               dead_time_s=capability.dead_time_s)
        self._step = actuator_step_matrix(params, self.cycle_time_s)
        self._zu = np.zeros(self._step.shape[0])
        self._out = np.zeros(self._step.shape[0])
        self._response = 0.0
        self._sum_dr = 0.0
        self._sum_rr = 0.0
        self.limit_mps2 = float(capability.max_decel_mps2)
        self.measured = False

    @property
    def share(self) -> float:
        """The estimate as a share of the nominal limit (1 until measured)."""
        return self.limit_mps2 / float(self.capability.max_decel_mps2)

    def observe(self, decel_mps2: float, speed_mps: float) -> float:
        """This cycle's measured deceleration and speed; returns the limit estimate."""
        r = self._response
        if MIN_RESPONSE <= r <= 1.0 and speed_mps > MIN_SPEED_MPS:
            self._sum_dr += max(float(decel_mps2), 0.0) * r
            self._sum_rr += r * r
            nominal = float(self.capability.max_decel_mps2)
            self.limit_mps2 = min(max(self._sum_dr / self._sum_rr, MIN_SHARE * nominal),
                                  nominal)
            self.measured = True
        return self.limit_mps2

    def commanded(self, fraction: float) -> None:
        """The action fraction (clip(a, 0, 1)) sent this cycle."""
        zu = self._zu
        zu[-1] = min(max(float(fraction), 0.0), 1.0)
        np.dot(self._step, zu, out=self._out)
        zu[:-1] = self._out[:-1]
        self._response = float(self._out[-1])
