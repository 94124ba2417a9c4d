"""The ground-truth limit: brake at the latest moment that still avoids contact.

REFERENCE ONLY, NOT DEPLOYABLE: this controller reads ``info["truth"]`` (the
true gap and the lead's true speed and acceleration) and a clone of the ego
vehicle with its actuator state. No car has either. It marks the physical
limit that the deployable controllers are measured against.

Each cycle it asks: "if I wait one more cycle without braking and then brake
with full demand, given the lead's current speed and acceleration (held until
it stops), the actuator lag and dead time and the friction limit, do I still
stop (or match the lead's speed) with at least ``margin_m`` of gap?" If not,
it brakes fully now, and keeps braking (latched) until the ego stops, or until
the lead no longer closes and waiting would be safe again.

The rollout is cheap: the ego's response comes from stepping a clone of the
very vehicle model the env uses (so lag, dead time and friction are exact, not
approximated) for the few seconds until it stops, the lead's motion is
analytic and evaluated for all rollout times at once, and an analytic bound
skips the rollout entirely while the gap is far larger than any stop could need.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.base import Controller, decel_to_action, register_controller
from radar.validation import require_range


@dataclass(frozen=True)
class OracleConfig:
    """margin_m: the gap the oracle insists on keeping at the closest point.

    max_rollout_s: horizon of a rollout (a stop from 130 km/h at 0.3 g takes
    about 12 s; longer horizons only cost time).
    """

    margin_m: float = 0.5
    max_rollout_s: float = 20.0

    def __post_init__(self) -> None:
        require_range("OracleConfig", "margin_m", self.margin_m, 0.0, 20.0)
        require_range("OracleConfig", "max_rollout_s", self.max_rollout_s, 0.5, 120.0)


def lead_displacement(t: np.ndarray, speed_mps: float, accel_mps2: float) -> np.ndarray:
    """Distance the lead covers by times ``t`` with its acceleration held until it stops."""
    t = np.asarray(t, dtype=float)
    v0 = max(float(speed_mps), 0.0)
    a = float(accel_mps2)
    if a < 0.0:
        t_stop = v0 / -a
        tc = np.minimum(t, t_stop)
        return v0 * tc + 0.5 * a * tc * tc
    return v0 * t + 0.5 * a * t * t


def min_gap_if_braking(
    vehicle: Any,
    gap_m: float,
    lead_speed_mps: float,
    lead_accel_mps2: float,
    wait_steps: int,
    max_rollout_s: float = 20.0,
) -> float:
    """Closest bumper-to-bumper gap (m) if the ego coasts ``wait_steps`` cycles, then brakes fully.

    ``vehicle`` is cloned, never mutated. Negative means contact. The rollout
    ends when the ego stops, or when it is no faster than the lead while the
    lead is not decelerating (the gap can only grow after that).
    """
    ego = vehicle.clone()
    full = float(ego.params.brake_limit_mps2)
    dt = float(ego.dt)
    n_max = int(math.ceil(max_rollout_s / dt))
    start = ego.position_m
    times = [0.0]
    pos = [0.0]
    for k in range(n_max):
        ego.step(0.0 if k < wait_steps else full)
        t = (k + 1) * dt
        times.append(t)
        pos.append(ego.position_m - start)
        if ego.speed_mps <= 0.0:
            break
        if k >= wait_steps:
            lead_v = lead_speed_mps + lead_accel_mps2 * t
            if lead_accel_mps2 >= 0.0 and ego.speed_mps <= lead_v:
                break
            if lead_accel_mps2 < 0.0 and lead_v <= 0.0 and ego.speed_mps <= 0.0:
                break
    t_arr = np.asarray(times)
    gaps = gap_m + lead_displacement(t_arr, lead_speed_mps, lead_accel_mps2) - np.asarray(pos)
    return float(gaps.min())


def clearly_safe(vehicle: Any, gap_m: float, wait_steps: int, margin_m: float) -> bool:
    """A cheap sufficient test: safe even if the lead stopped dead right now.

    Bounds the ego's travel by own speed times (the wait, twice the dead time
    and twice the lag) plus v^2 / (2 limit); the lead cannot move backwards.
    """
    p = vehicle.params
    v = float(vehicle.speed_mps)
    delay = wait_steps * float(vehicle.dt) + 2.0 * (p.dead_time_s + p.actuator_tau_s)
    bound = v * delay + v * v / (2.0 * float(p.brake_limit_mps2))
    return gap_m > bound + margin_m


class OracleController(Controller):
    """REFERENCE ONLY, NOT DEPLOYABLE: reads ground truth (see the module docstring)."""

    name = "oracle"
    deployable = False
    reads_ground_truth = True

    def __init__(self, config: OracleConfig | None = None) -> None:
        super().__init__()
        self.config = OracleConfig() if config is None else config
        self.engaged = False
        self.rollouts = 0

    def reset(self) -> None:
        self.engaged = False
        self.warning = False
        self.rollouts = 0

    def _wait_is_safe(self, vehicle: Any, truth: Mapping[str, Any]) -> bool:
        gap = float(truth["gap_m"])
        if not truth.get("lead_present", True) or not math.isfinite(gap):
            return True
        if clearly_safe(vehicle, gap, 1, self.config.margin_m):
            return True
        self.rollouts += 1
        closest = min_gap_if_braking(
            vehicle,
            gap,
            float(truth["lead_speed_mps"]),
            float(truth["lead_accel_mps2"]),
            wait_steps=1,
            max_rollout_s=self.config.max_rollout_s,
        )
        return closest >= self.config.margin_m

    def act(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        vehicle = info["ego_vehicle"]
        truth = info["truth"]
        full = float(vehicle.params.brake_limit_mps2)
        closing = float(truth["closing_speed_mps"]) > 0.0
        if vehicle.speed_mps <= 0.0:
            self.engaged = False
        if not (self.engaged and closing):  # while latched and closing, just hold
            if not self._wait_is_safe(vehicle, truth):
                self.engaged = True
            elif self.engaged:
                self.engaged = False  # not closing and waiting is safe again: release
        self.warning = self.engaged
        return decel_to_action(full if self.engaged else 0.0, full)


register_controller("oracle", lambda **kw: OracleController(OracleConfig(**kw)))
