"""What the brake really achieves, estimated from the car's own measured deceleration.

A deployable controller knows the car's nominal (dry-road) brake limit and
delay (``env.vehicle.VehicleCapability``), never the road's friction. The env
maps an action a to the demand clip(a, 0, 1) x the *nominal* limit, the same on
every road, and the tyres transmit at most mu g of it (``env/vehicle.py``: the
actuator's output clipped at the road's limit, friction saturation). So a
brake that asks for less than the road gives delivers exactly what it asked
for, on a dry road and on snow alike, and tells nothing about the road but a
lower bound ("it gives at least this"). The road's limit shows only once the
brake asks for more: the measured deceleration then plateaus below what the
nominal actuator would deliver for the commanded demand, and the plateau *is*
the limit.

``BrakeResponseEstimate`` runs the nominal actuator (the car's known dead time
and lag, the env's own discretisation, ``env.vehicle.actuator_step_matrix``)
on the commanded demands; its output e is the deceleration the brake would
give on a road with grip to spare. Each cycle with e >= ``MIN_RESPONSE`` of the
nominal limit and the car faster than ``MIN_SPEED_MPS``, the measured
deceleration d is either

- *saturated*: d < e - max(``SATURATION_REL_TOL`` e, ``SATURATION_ABS_TOL_MPS2``):
  the road gives less than the brake asks; d is a sample of the road's limit.
  The estimate is the mean of the saturated samples, kept between the
  largest unsaturated deceleration seen (the lower bound), ``MIN_SHARE`` of the
  nominal limit and the nominal limit, and ``measured`` turns True;
- or *not saturated*: the road gave what was asked; ``lower_bound_mps2`` rises
  to d and the estimate stays where it was (the nominal limit until a
  saturated sample exists).

Until a saturated sample exists, and after ``reset``, the estimate is the
nominal limit: an optimistic belief, as a designer who knows only the dry road
would hold, and exactly what the car's braking cannot yet contradict. A light
probe brake on a wet road therefore reveals nothing; a hard brake (full
demand on snow saturates 0.2 s after the dead time at the default actuator)
reveals mu g within a cycle of saturating. Both read only the observation's
own deceleration (``EGO_DECEL``, the car's accelerometer) and the
controller's own commands, never the road's friction. In a real car the
plateau is the ABS control point (the wheels held near their peak slip), the
same signal.

The rules (``controller.stopping_distance``, ``controller.ttc``) compute their
stopping distances and times with the same estimator; ``BrakeCapabilityEstimate``
is its name from the previous release, kept for callers of that name.
"""

from __future__ import annotations

import numpy as np

from env.vehicle import VehicleCapability, VehicleParams, actuator_step_matrix
from radar.validation import require_range

#: Below this speed the car may stop inside the cycle (the deceleration drops to 0).
MIN_SPEED_MPS = 1.0
#: The estimate never goes below this share of the nominal limit (mu 0.1: ice).
MIN_SHARE = 0.1
#: The nominal actuator's response (share of the nominal limit) below this says too
#: little to test for saturation.
MIN_RESPONSE = 0.02
#: A deceleration this far (relative, and absolute in m/s^2) under the nominal
#: response counts as saturated: a margin over the float32 observation and the
#: Pade approximation's rounding, small against any road that matters.
SATURATION_REL_TOL = 0.03
SATURATION_ABS_TOL_MPS2 = 0.05


class BrakeResponseEstimate:
    """The road's brake limit from friction saturation of the car's own braking.

    Per cycle: ``observe(decel, speed)`` before choosing the action, then
    ``commanded(fraction)`` with the fraction sent (clip(a, 0, 1), a share of the
    nominal limit, as the env maps it). ``limit_mps2`` is the estimate,
    ``lower_bound_mps2`` the largest deceleration the road has given without
    saturating, ``measured`` whether saturation has been seen (module docstring).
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
        self._sat_sum = 0.0
        self._sat_n = 0
        self.limit_mps2 = float(capability.max_decel_mps2)
        self.lower_bound_mps2 = 0.0
        self.measured = False

    @property
    def share(self) -> float:
        """The estimate as a share of the nominal limit (1 until measured)."""
        return self.limit_mps2 / float(self.capability.max_decel_mps2)

    @property
    def expected_mps2(self) -> float:
        """What the brake delivers now on a road with grip to spare (the nominal
        actuator's response to the commanded demands)."""
        return self._response * float(self.capability.max_decel_mps2)

    def observe(self, decel_mps2: float, speed_mps: float) -> float:
        """This cycle's measured deceleration and speed; returns the limit estimate."""
        nominal = float(self.capability.max_decel_mps2)
        if self._response < MIN_RESPONSE or speed_mps <= MIN_SPEED_MPS:
            return self.limit_mps2
        expected = self._response * nominal
        d = max(float(decel_mps2), 0.0)
        if d < expected - max(SATURATION_REL_TOL * expected, SATURATION_ABS_TOL_MPS2):
            self._sat_sum += d
            self._sat_n += 1
            self.measured = True
        else:
            self.lower_bound_mps2 = max(self.lower_bound_mps2, min(d, nominal))
        if self.measured:
            floor = max(MIN_SHARE * nominal, self.lower_bound_mps2)
            self.limit_mps2 = min(max(self._sat_sum / self._sat_n, floor), nominal)
        return self.limit_mps2

    def commanded(self, fraction: float) -> None:
        """The action fraction (clip(a, 0, 1)) sent this cycle."""
        zu = self._zu
        zu[-1] = min(max(float(fraction), 0.0), 1.0)
        np.dot(self._step, zu, out=self._out)
        zu[:-1] = self._out[:-1]
        self._response = float(self._out[-1])


#: The previous release's name of the estimator (module docstring).
BrakeCapabilityEstimate = BrakeResponseEstimate
