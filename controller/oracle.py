"""The ground-truth limit: brake at the last cycle that still avoids contact with every object.

REFERENCE ONLY, NOT DEPLOYABLE: this controller reads ground truth (``GroundTruth``:
the ego with its actuator state and real brake limit, and every other road
user's full state and behaviour, occluded or not, in path or not). No car has
either. It marks the physical limit that the deployable controllers are
measured against, and it acts through ``act_with_truth(obs, truth)``, never
``act(obs)``: the benchmark hands truth to it alone.

Each cycle it asks: "if I coast one more cycle and then brake with full demand,
do I keep at least ``margin_m`` of gap to every object, all the way to
standstill?" The question is answered exactly, by stepping clones of the very
ego vehicle model the env uses (lag, dead time, friction) and of the whole
traffic (each agent's behaviour, cut-ins that react to the ego included),
cycle by cycle as the env does. If the answer is no, it brakes fully now. Once
braking it holds the brake (latched) until the ego stops, or until it no
longer closes on anything in its path and coasting on without braking for
``coast_horizon_s`` is safe (the lead pulled away, the cut-in car moved on, a
slower lead's speed is matched).

An analytic bound skips the rollout while every object that is or may come
into the ego's path is farther away than any stop could need (objects that
never move sideways and are outside the path are ignored; objects beside or
behind the ego that may move sideways always get a rollout).

``physically_unavoidable(truth)``: full braking from this very cycle still
touches an object. The benchmark evaluates it at the start of each run: such
a run is one no controller could have avoided.

``WorldMirror`` builds the ``GroundTruth`` beside the env: the traffic is
deterministic given the ego's motion, so a copy of the scenario's agents
stepped with the ego's states (from the env's ``info["ego_vehicle"]``) is the
env's world; every cycle it checks that its in-path gap equals the env's
``info["truth"]["gap_m"]`` and raises if they part.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.base import Controller, decel_to_action, register_controller
from env import traffic_kernels
from env.traffic import Traffic
from env.vehicle import EgoVehicle, VehicleCapability
from radar.validation import bounded, require_range, validate_fields

#: How closely the mirror's in-path gap must follow the env's (m).
MIRROR_TOLERANCE_M = 1e-6


@dataclass(frozen=True)
class OracleConfig:
    """margin_m: the gap the oracle insists on keeping at the closest point.

    max_rollout_s: horizon of a braking rollout (a stop from 130 km/h at 0.3 g
    takes about 12 s); coast_horizon_s: how far ahead coasting must be safe
    before a latched brake is released.
    """

    margin_m: float = bounded(0.5, 0.0, 20.0)
    max_rollout_s: float = bounded(20.0, 0.5, 120.0)
    coast_horizon_s: float = bounded(8.0, 0.1, 120.0)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class GroundTruth:
    """What the oracle reads: the ego (actuator state, the road's real limit) and every agent.

    Both are the caller's; the oracle only clones them.
    """

    ego: EgoVehicle
    traffic: Traffic
    ego_length_m: float
    ego_width_m: float

    def closing(self) -> bool:
        """Whether the ego closes on the nearest object in its path now."""
        e = self.ego
        lead = self.traffic.lead(e.position_m, e.speed_mps, self.ego_length_m, self.ego_width_m)
        return lead.present and lead.closing_speed_mps > 0.0

    def gap_m(self) -> float:
        """Bumper-to-bumper gap to the nearest object overlapping the ego's path now."""
        e = self.ego
        return self.traffic.lead(e.position_m, e.speed_mps, self.ego_length_m,
                                 self.ego_width_m).gap_m


def rollout_gap(truth: GroundTruth, demand_mps2: float, wait_steps: int = 0,
                ego: EgoVehicle | None = None, horizon_s: float = 20.0) -> float:
    """Closest in-path gap (m) if the ego coasts ``wait_steps`` cycles, then holds a brake
    demand of ``demand_mps2`` (saturating at its limit) to standstill or the horizon.

    ``ego`` replaces the truth's ego (a nominal twin); the traffic is stepped
    exactly as the env steps it (cut-ins react to the ego). One compiled call
    (``env.traffic_kernels``) where every behaviour has a kernel code, else the
    cycle-by-cycle Python rollout (``rollout_gap_python``); the same bits.
    """
    car = truth.ego if ego is None else ego
    tr = truth.traffic
    fixed = tr.kernel_fixed(truth.ego_width_m)
    if fixed is None:
        return rollout_gap_python(truth, demand_mps2, wait_steps, ego, horizon_s)
    demand = demand_mps2
    if not (type(demand) is float and 0.0 <= demand < math.inf):
        demand = EgoVehicle._checked_demand(demand_mps2)
    demand = min(demand, car._command_cap)
    dt = car.dt
    return traffic_kernels.rollout_gap(
        tr.kernel_state(truth.ego_width_m), fixed, tr.time_s, car._step_matrix, car._zu,
        car.speed_mps, car.position_m, car.accel_mps2, car._limit, dt, demand, wait_steps,
        int(math.ceil(horizon_s / dt)), truth.ego_length_m, truth.ego_width_m)


def rollout_gap_python(truth: GroundTruth, demand_mps2: float, wait_steps: int = 0,
                       ego: EgoVehicle | None = None, horizon_s: float = 20.0) -> float:
    """``rollout_gap`` stepping clones of the ego and the traffic in Python: the reference
    the compiled rollout is tested against, and the rollout of behaviours without a
    kernel code."""
    car = (truth.ego if ego is None else ego).clone()
    tr = truth.traffic.clone()
    length, width = truth.ego_length_m, truth.ego_width_m
    closest = math.inf
    dt = car.dt
    traffic_step, car_step, lead_gap = tr.step, car.step, tr.lead_gap
    for k in range(int(math.ceil(horizon_s / dt))):
        traffic_step(dt, car.position_m, car.speed_mps)
        car_step(demand_mps2 if k >= wait_steps else 0.0)
        gap = float(lead_gap(car.position_m, length, width))
        if gap < closest:
            closest = gap
            if closest <= 0.0:
                return closest
        if car.speed_mps <= 0.0:
            break
    return closest


def rollout_min_gap(
    truth: GroundTruth, wait_steps: int, max_rollout_s: float = 20.0, brake: bool = True
) -> float:
    """Closest in-path gap (m) over a rollout: coast ``wait_steps`` cycles, then brake fully
    (``rollout_gap`` at full demand, the nominal limit, as the env maps an action of 1;
    the road caps what is realised); ``brake=False`` coasts for the whole horizon. Zero
    or negative means contact."""
    demand = float(truth.ego.params.nominal_brake_limit_mps2) if brake else 0.0
    return rollout_gap(truth, demand, wait_steps, horizon_s=max_rollout_s)


def clearly_safe(truth: GroundTruth, wait_steps: int, margin_m: float) -> bool:
    """A cheap sufficient test: safe whatever any object does that it can do.

    The ego's travel until it could stop is bounded by its speed times (the
    wait, twice the dead time and twice the lag) plus v^2 / (2 limit); an
    object ahead can at worst stop dead (none drives backwards) or, oncoming,
    keep closing at its speed for that long. Objects outside the path that
    never move sideways cannot enter it; a sideways mover beside or behind the
    ego defeats the bound.
    """
    ego, tr = truth.ego, truth.traffic
    p = ego.params
    v = float(ego.speed_mps)
    limit = float(p.brake_limit_mps2)  # what full demand realises on this road
    delay = wait_steps * float(ego.dt) + 2.0 * (p.dead_time_s + p.actuator_tau_s)
    travel = v * delay + v * v / (2.0 * limit)
    moving_time = delay + v / limit
    front = ego.position_m
    width = truth.ego_width_m
    for i in tr.may_overlap(width):
        lateral = tr.agents[i].behaviour.lateral
        if not lateral and not tr.overlaps_laterally(i, width):
            continue
        gap = tr.x[i] - front
        if gap <= 0.0:
            if lateral or tr.x[i] + tr.length[i] > front - truth.ego_length_m:
                return False
            continue  # behind the ego in its lane, never moving sideways
        approach = max(-tr.vx[i], 0.0) * moving_time
        if gap <= travel + approach + margin_m:
            return False
    return True


def physically_unavoidable(truth: GroundTruth, max_rollout_s: float = 20.0) -> bool:
    """Full braking from this cycle on still touches an object: no controller avoids it."""
    return bool(rollout_min_gap(truth, 0, max_rollout_s) <= 0.0)


class OracleController(Controller):
    """REFERENCE ONLY, NOT DEPLOYABLE: reads ground truth (see the module docstring)."""

    name = "oracle"
    deployable = False
    reads_ground_truth = True

    def __init__(self, config: OracleConfig | None = None) -> None:
        super().__init__()
        self.config = OracleConfig() if config is None else config
        self.engaged = False
        self.rollouts = 0  # "wait one cycle, then brake" rollouts (the bound skips the rest)
        self.coast_rollouts = 0  # "keep coasting" rollouts while latched

    def reset(self, capability: VehicleCapability | None = None) -> None:
        super().reset(capability)
        self.engaged = False
        self.rollouts = 0
        self.coast_rollouts = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        raise TypeError(
            "OracleController reads ground truth: call act_with_truth(obs, truth) "
            "with a controller.oracle.GroundTruth (the benchmark does)"
        )

    def _safe(self, truth: GroundTruth, wait_steps: int, brake: bool, horizon_s: float) -> bool:
        now = truth.gap_m()
        need = min(self.config.margin_m, now) if math.isfinite(now) else self.config.margin_m
        if brake:
            self.rollouts += 1
        else:
            self.coast_rollouts += 1
        return rollout_min_gap(truth, wait_steps, horizon_s, brake) >= need

    def act_with_truth(self, obs: np.ndarray, truth: GroundTruth) -> np.ndarray:
        """Full brake when waiting one more cycle would cost the margin (module docstring)."""
        if not isinstance(truth, GroundTruth):
            raise ValueError(f"OracleController.truth must be a GroundTruth, got {truth!r}")
        cfg = self.config
        ego = truth.ego
        full = float(ego.params.nominal_brake_limit_mps2)  # an action of 1, as the env maps it
        if ego.speed_mps <= 0.0:
            self.engaged = False
        elif self.engaged and not truth.closing() and self._safe(
            truth, 0, False, cfg.coast_horizon_s
        ):
            self.engaged = False  # nothing in path closes and coasting on is safe: release
        if not self.engaged and not clearly_safe(truth, 1, cfg.margin_m):
            if not self._safe(truth, 1, True, cfg.max_rollout_s):
                self.engaged = ego.speed_mps > 0.0
        self.warning = self.engaged
        return decel_to_action(full if self.engaged else 0.0, full)


class WorldMirror:
    """The ground truth beside an env run (module docstring): reset, then one step per env step.

    ``scenario`` is the run's ``env.scenarios.Scenario`` and ``dt`` the env's
    step; ``reset(info)`` / ``step(info)`` take the env's info dicts and
    return the ``GroundTruth`` of that moment.
    """

    def __init__(self, scenario: Any, dt: float) -> None:
        self.scenario = scenario
        self.dt = require_range("WorldMirror", "dt", dt, 1e-4, 1.0)
        self.traffic = Traffic(scenario.agents)
        self._ego: EgoVehicle | None = None

    def reset(self, info: Mapping[str, Any]) -> GroundTruth:
        self.traffic.reset()
        return self._truth(info)

    def step(self, info: Mapping[str, Any]) -> GroundTruth:
        if self._ego is None:
            raise RuntimeError("WorldMirror.step before reset")
        self.traffic.step(self.dt, self._ego.position_m, self._ego.speed_mps)
        return self._truth(info)

    def _truth(self, info: Mapping[str, Any]) -> GroundTruth:
        self._ego = info["ego_vehicle"].clone()
        sc = self.scenario
        truth = GroundTruth(self._ego, self.traffic, sc.ego_length_m, sc.ego_width_m)
        env_gap = float(info["truth"]["gap_m"])
        gap = truth.gap_m()
        same = (math.isinf(gap) and math.isinf(env_gap)) or abs(gap - env_gap) <= (
            MIRROR_TOLERANCE_M
        )
        if not same:
            raise RuntimeError(
                f"WorldMirror: the mirrored in-path gap {gap!r} m differs from the env's "
                f"{env_gap!r} m at t = {info.get('time_s')!r} s in {sc.name}; the env's "
                "traffic step no longer matches Traffic.step(dt, ego x, ego v) before the ego's"
            )
        return truth


register_controller("oracle", lambda capability=None, **kw: OracleController(OracleConfig(**kw)))
