"""Other road users as agents on a straight road, and the radar's view of them.

Road frame: x along the road (forward, m), y lateral (left positive, m), the ego
lane centred on y = 0, lanes ``LANE_WIDTH_M`` wide (the left adjacent lane is
y = +3.5, the right one y = -3.5). At t = 0 the ego's front bumper (where the
radar sits) is at x = 0, so an agent's initial ``x_m`` is its gap to the ego.

An agent's footprint spans ``[x, x + length]`` lengthwise and ``y +- width / 2``
sideways: ``x`` is always the end nearest the ego (the rear of a car driving
ahead, the front of an oncoming one), which is the face the radar sees.

Behaviours are small frozen dataclasses that set an agent's acceleration and
lateral motion each step; ``Traffic`` holds the mutable state of all agents
(struct of arrays, so the ego-frame scene and the ground truth are vectorised).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from env.traffic_kernels import BEHAVIOUR_CODES, N_PARAMS, brake_accel, integrate, lane_change
from radar.constants import G_MPS2
from radar.scene import Scene, Target
from radar.validation import require_choice, require_range

LANE_WIDTH_M = 3.5
G = G_MPS2  # one home: radar.constants
CAR_LENGTH_M = 4.5
CAR_WIDTH_M = 1.8
CAR_RCS_DBSM = 10.0
POST_RCS_DBSM = -5.0
#: Objects nearer than this to the radar are not put in the scene (Target needs 0.1 m).
MIN_SCENE_RANGE_M = 0.2


# --------------------------------------------------------------------------- behaviours


@dataclass(frozen=True)
class Behaviour:
    """Base of the behaviours; ``type`` names it in YAML."""

    type: ClassVar[str] = ""
    moves: ClassVar[bool] = True
    #: True when the behaviour moves the agent sideways (it may enter or leave the path).
    lateral: ClassVar[bool] = False

    def to_dict(self) -> dict[str, Any]:
        return {"type": self.type, **{f.name: getattr(self, f.name) for f in fields(self)}}

    def _check(self, bounds: dict[str, tuple[float, float, bool]]) -> None:
        """Validate and store each field as a float: name -> (lo, hi, lo_open)."""
        owner = type(self).__name__
        for name, (lo, hi, lo_open) in bounds.items():
            value = require_range(owner, name, getattr(self, name), lo, hi, lo_open=lo_open)
            object.__setattr__(self, name, value)

    def advance(self, s: _AgentState, t: float, dt: float, ego_x: float, ego_v: float) -> None:
        """Move ``s`` from time t to t + dt (ego front bumper at ego_x, speed ego_v)."""
        _integrate(s, 0.0, dt)


@dataclass(frozen=True)
class Stationary(Behaviour):
    """Never moves (stopped cars, parked cars, posts)."""

    type: ClassVar[str] = "stationary"
    moves: ClassVar[bool] = False


@dataclass(frozen=True)
class ConstantSpeed(Behaviour):
    """Keeps its initial velocity (negative for oncoming traffic)."""

    type: ClassVar[str] = "constant_speed"


@dataclass(frozen=True)
class Braking(Behaviour):
    """Drives at its speed, then from ``start_s`` brakes at ``decel_mps2`` to ``until_speed_mps``.

    The deceleration builds up linearly over ``ramp_s`` (0 = a step), as a real
    brake or a Euro NCAP target robot does (the protocol allows up to 1 s).
    """

    type: ClassVar[str] = "braking"
    start_s: float = 0.0
    decel_mps2: float = 6.0
    ramp_s: float = 0.0
    until_speed_mps: float = 0.0

    def __post_init__(self) -> None:
        self._check({"start_s": (0.0, 600.0, False), "decel_mps2": (0.0, 15.0, True),
                     "ramp_s": (0.0, 10.0, False), "until_speed_mps": (0.0, 70.0, False)})

    def advance(self, s: _AgentState, t: float, dt: float, ego_x: float, ego_v: float) -> None:
        accel = brake_accel(s.vx, t + 0.5 * dt - self.start_s, self.decel_mps2, self.ramp_s,
                             self.until_speed_mps)
        _integrate(s, accel, dt, floor=self.until_speed_mps if accel < 0 else None)


@dataclass(frozen=True)
class CutIn(Behaviour):
    """Drives in another lane, moves into ``target_y_m`` once its time headway to the ego
    (gap / ego speed) falls to ``headway_s``, then may brake.

    The lane change follows a half-cosine lateral profile over ``lane_change_s``
    (smooth lateral speed, peak pi/2 times the mean). Braking at
    ``brake_decel_mps2`` (0 = none) starts ``brake_delay_s`` after the lane
    change ends.
    """

    type: ClassVar[str] = "cut_in"
    lateral: ClassVar[bool] = True
    headway_s: float = 1.5
    lane_change_s: float = 2.0
    target_y_m: float = 0.0
    brake_decel_mps2: float = 0.0
    brake_delay_s: float = 0.0
    brake_ramp_s: float = 0.0

    def __post_init__(self) -> None:
        self._check({"headway_s": (0.0, 20.0, True), "lane_change_s": (0.0, 20.0, True),
                     "target_y_m": (-20.0, 20.0, False), "brake_decel_mps2": (0.0, 15.0, False),
                     "brake_delay_s": (0.0, 60.0, False), "brake_ramp_s": (0.0, 10.0, False)})

    def advance(self, s: _AgentState, t: float, dt: float, ego_x: float, ego_v: float) -> None:
        if s.t_trigger is None:
            gap = s.x - ego_x
            if ego_v > 0.1 and 0.0 <= gap <= self.headway_s * ego_v:
                s.t_trigger = t
                s.y_start = s.y
        _merge_in(s, t, dt, self, self.brake_ramp_s)


@dataclass(frozen=True)
class CutOut(Behaviour):
    """Keeps its speed and, from ``start_s``, leaves for ``target_y_m`` (half-cosine
    profile over ``lane_change_s``), revealing whatever was ahead of it."""

    type: ClassVar[str] = "cut_out"
    lateral: ClassVar[bool] = True
    start_s: float = 1.0
    lane_change_s: float = 2.0
    target_y_m: float = LANE_WIDTH_M

    def __post_init__(self) -> None:
        self._check({"start_s": (0.0, 600.0, False), "lane_change_s": (0.0, 20.0, True),
                     "target_y_m": (-20.0, 20.0, False)})

    def advance(self, s: _AgentState, t: float, dt: float, ego_x: float, ego_v: float) -> None:
        _integrate(s, 0.0, dt)
        if t + dt > self.start_s:
            if s.t_trigger is None:
                s.t_trigger = self.start_s
                s.y_start = s.y
            _lane_change(s, t + dt - s.t_trigger, self.lane_change_s, self.target_y_m)


@dataclass(frozen=True)
class OvertakeCutIn(Behaviour):
    """Overtakes the ego in another lane and moves into ``target_y_m`` once its near end
    is ``headway_s`` x the ego's speed ahead of the ego's front bumper, then may brake.

    Unlike ``CutIn`` (which triggers when a car ahead is closed on) this one triggers
    when a faster car has pulled ahead; the lane change and the braking (at
    ``brake_decel_mps2``, 0 = none, ``brake_delay_s`` after the lane change ends)
    are the same.
    """

    type: ClassVar[str] = "overtake_cut_in"
    lateral: ClassVar[bool] = True
    headway_s: float = 0.8
    lane_change_s: float = 2.0
    target_y_m: float = 0.0
    brake_decel_mps2: float = 0.0
    brake_delay_s: float = 0.0

    def __post_init__(self) -> None:
        self._check({"headway_s": (0.0, 20.0, True), "lane_change_s": (0.0, 20.0, True),
                     "target_y_m": (-20.0, 20.0, False), "brake_decel_mps2": (0.0, 15.0, False),
                     "brake_delay_s": (0.0, 60.0, False)})

    def advance(self, s: _AgentState, t: float, dt: float, ego_x: float, ego_v: float) -> None:
        if s.t_trigger is None and s.x - ego_x >= self.headway_s * max(ego_v, 0.1):
            s.t_trigger = t
            s.y_start = s.y
        _merge_in(s, t, dt, self, 0.0)


def _merge_in(s: _AgentState, t: float, dt: float, b: CutIn | OvertakeCutIn,
              brake_ramp_s: float) -> None:
    """One step of a car merging into the ego's lane once triggered (``s.t_trigger``):
    the lane change over ``b.lane_change_s``, then, ``b.brake_delay_s`` after it
    ends, braking at ``b.brake_decel_mps2`` (if any) reached over ``brake_ramp_s``."""
    accel = 0.0
    if s.t_trigger is not None and b.brake_decel_mps2 > 0.0:
        brake_from = s.t_trigger + b.lane_change_s + b.brake_delay_s
        accel = brake_accel(s.vx, t + 0.5 * dt - brake_from, b.brake_decel_mps2,
                             brake_ramp_s, 0.0)
    _integrate(s, accel, dt, floor=0.0 if accel < 0 else None)
    if s.t_trigger is not None:
        _lane_change(s, t + dt - s.t_trigger, b.lane_change_s, b.target_y_m)


BEHAVIOURS: dict[str, type[Behaviour]] = {
    b.type: b for b in (Stationary, ConstantSpeed, Braking, CutIn, CutOut, OvertakeCutIn)
}


def behaviour_from_dict(d: dict[str, Any]) -> Behaviour:
    """Inverse of ``Behaviour.to_dict``."""
    if not isinstance(d, dict) or "type" not in d:
        raise ValueError(f"behaviour must be a mapping with a 'type', got {d!r}")
    kind = require_choice("behaviour", "type", d["type"], BEHAVIOURS)
    args = {k: v for k, v in d.items() if k != "type"}
    cls = BEHAVIOURS[kind]
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(args) - allowed)
    if unknown:
        raise ValueError(f"behaviour {kind!r} has no field(s) {unknown}; fields: {sorted(allowed)}")
    return cls(**args)


def _integrate(s: _AgentState, accel: float, dt: float, floor: float | None = None) -> None:
    """Constant acceleration over dt, stopping exactly at ``floor`` speed when braking
    (``env.traffic_kernels.integrate``, shared with the compiled rollout)."""
    s.x, s.vx, s.ax = integrate(s.x, s.vx, accel, dt, math.nan if floor is None else floor)


def _lane_change(s: _AgentState, tau: float, duration: float, target_y: float) -> None:
    """Half-cosine lateral move from s.y_start to target_y, tau seconds into it
    (``env.traffic_kernels.lane_change``, shared with the compiled rollout)."""
    s.y, s.vy = lane_change(tau, duration, target_y, s.y_start)


class _AgentState:
    """Mutable kinematic state of one moving agent (plain floats: cheap to update)."""

    __slots__ = ("x", "y", "vx", "vy", "ax", "t_trigger", "y_start")

    def __init__(self, x: float, y: float, vx: float) -> None:
        self.x, self.y, self.vx, self.vy, self.ax = x, y, vx, 0.0, 0.0
        self.t_trigger: float | None = None
        self.y_start = y

    def copy(self) -> _AgentState:
        other = _AgentState(self.x, self.y, self.vx)
        other.vy, other.ax = self.vy, self.ax
        other.t_trigger, other.y_start = self.t_trigger, self.y_start
        return other


# --------------------------------------------------------------------------- agents

KINDS = ("vehicle", "post", "plate", "gantry")
#: Radar return height (centre above the road, m) and vertical extent of the kinds
#: the ego does not hit: a steel trench plate on the road (FMVSS 127's
#: false-activation test, 25 mm thick) and an overhead sign gantry (its beam at
#: 5.5 m). Vehicles and posts use the radar's car defaults (``radar.scene``).
RETURN_HEIGHT_M: dict[str, tuple[float, float]] = {"plate": (0.0, 0.025), "gantry": (5.5, 1.0)}
#: The kinds the ego can drive over or under: never contact, never the lead.
DRIVABLE_KINDS = frozenset(RETURN_HEIGHT_M)


@dataclass(frozen=True)
class Agent:
    """One road user or roadside object at t = 0 (road frame, see the module doc).

    ``kind`` "vehicle" shows the radar its whole rear face (``width_m`` spread
    over beams); "post" is a point reflector; "plate" (a steel plate on the
    road) and "gantry" (an overhead sign gantry, up to 30 m wide) show their
    width at their own height (``RETURN_HEIGHT_M``) and are driven over or
    under, never hit.
    """

    x_m: float
    y_m: float = 0.0
    speed_mps: float = 0.0
    length_m: float = CAR_LENGTH_M
    width_m: float = CAR_WIDTH_M
    rcs_dbsm: float = CAR_RCS_DBSM
    kind: str = "vehicle"
    behaviour: Behaviour = ConstantSpeed()
    label: str = ""

    def __post_init__(self) -> None:
        for name, lo, hi, lo_open in (
            ("x_m", -1000.0, 5000.0, False),
            ("y_m", -50.0, 50.0, False),
            ("speed_mps", -70.0, 70.0, False),
            ("length_m", 0.0, 30.0, True),
            ("width_m", 0.0, 30.0 if self.kind == "gantry" else 5.0, True),
            ("rcs_dbsm", -40.0, 50.0, False),
        ):
            value = require_range("Agent", name, getattr(self, name), lo, hi, lo_open=lo_open)
            object.__setattr__(self, name, value)
        require_choice("Agent", "kind", self.kind, KINDS)
        if not isinstance(self.behaviour, Behaviour):
            raise ValueError(f"Agent.behaviour must be a Behaviour, got {self.behaviour!r}")
        if not isinstance(self.label, str):
            raise ValueError(f"Agent.label must be a string, got {self.label!r}")
        if isinstance(self.behaviour, Stationary) and self.speed_mps != 0.0:
            raise ValueError(
                f"Agent.speed_mps must be 0 for a stationary agent, got {self.speed_mps!r}"
            )
        if isinstance(self.behaviour, Braking | CutIn | CutOut | OvertakeCutIn) and (
            self.speed_mps < 0.0
        ):
            raise ValueError(
                f"Agent.speed_mps must be >= 0 for a {self.behaviour.type} agent, "
                f"got {self.speed_mps!r}"
            )

    @property
    def radar_width_m(self) -> float:
        """Width of the face shown to the radar: 0 for posts, the whole width otherwise."""
        return 0.0 if self.kind == "post" else self.width_m

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        out["behaviour"] = self.behaviour.to_dict()
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Agent:
        if not isinstance(d, dict):
            raise ValueError(f"agent must be a mapping, got {d!r}")
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise ValueError(f"agent has no field(s) {unknown}; fields: {sorted(allowed)}")
        args = dict(d)
        if "behaviour" in args:
            args["behaviour"] = behaviour_from_dict(args["behaviour"])
        return cls(**args)


def kph_to_mps(v: float) -> float:
    """A speed in km/h, in m/s."""
    return float(v) / 3.6


def car(
    gap_m: float,
    y_m: float = 0.0,
    speed_kph: float = 0.0,
    behaviour: Behaviour | None = None,
    rcs_dbsm: float = CAR_RCS_DBSM,
    label: str = "car",
    length_m: float = CAR_LENGTH_M,
    width_m: float = CAR_WIDTH_M,
) -> Agent:
    """A car whose near end is ``gap_m`` ahead of the ego's front bumper at t = 0.

    No behaviour means stationary when ``speed_kph`` is 0, constant speed otherwise.
    """
    if behaviour is None:
        behaviour = Stationary() if speed_kph == 0 else ConstantSpeed()
    return Agent(gap_m, y_m, kph_to_mps(speed_kph), length_m, width_m, rcs_dbsm, "vehicle",
                 behaviour, label)


MOTORCYCLE_LENGTH_M = 2.2
MOTORCYCLE_WIDTH_M = 0.8
#: A motorcycle's rear seen by a 77 GHz radar: about 0 dBsm, 10 dB under a car's.
MOTORCYCLE_RCS_DBSM = 0.0


def motorcycle(gap_m: float, y_m: float = 0.0, speed_kph: float = 0.0,
               behaviour: Behaviour | None = None, label: str = "motorcycle") -> Agent:
    """A motorcycle (2.2 m x 0.8 m, 0 dBsm) whose rear is ``gap_m`` ahead at t = 0."""
    return car(gap_m, y_m, speed_kph, behaviour, MOTORCYCLE_RCS_DBSM, label,
               MOTORCYCLE_LENGTH_M, MOTORCYCLE_WIDTH_M)


def oncoming_car(gap_m: float, speed_kph: float, lane: int = 1, rcs_dbsm: float = CAR_RCS_DBSM,
                 label: str = "oncoming") -> Agent:
    """A car driving towards the ego in lane ``lane`` (+1 = left adjacent lane)."""
    return car(gap_m, lane * LANE_WIDTH_M, -abs(speed_kph), ConstantSpeed(), rcs_dbsm, label)


def parked_car(gap_m: float, side: int, clearance_m: float, rcs_dbsm: float = CAR_RCS_DBSM,
               label: str = "parked") -> Agent:
    """A parked car ``clearance_m`` from the ego lane's centre line to its near side.

    ``side`` is +1 (left) or -1 (right).
    """
    if side not in (-1, 1):
        raise ValueError(f"parked_car side must be +1 or -1, got {side!r}")
    y = side * (clearance_m + CAR_WIDTH_M / 2.0)
    return car(gap_m, y, 0.0, Stationary(), rcs_dbsm, label)


def post_row(
    start_m: float,
    end_m: float,
    spacing_m: float,
    y_m: float,
    rcs_dbsm: float = POST_RCS_DBSM,
    label: str = "post",
) -> tuple[Agent, ...]:
    """A guardrail-like row of small posts (0.2 m square) from start_m to end_m."""
    require_range("post_row", "spacing_m", spacing_m, 0.5, 1000.0)
    if end_m < start_m:
        raise ValueError(f"post_row end_m must be >= start_m, got {start_m!r}..{end_m!r}")
    xs = np.arange(start_m, end_m + 1e-9, spacing_m)
    return tuple(
        Agent(float(x), y_m, 0.0, 0.2, 0.2, rcs_dbsm, "post", Stationary(), label) for x in xs
    )


# --------------------------------------------------------------------------- the world


@dataclass(frozen=True)
class LeadTruth:
    """Ground truth about the in-path lead (the nearest agent overlapping the ego's lane
    footprint ahead). ``index`` is -1 when there is none."""

    index: int
    gap_m: float
    closing_speed_mps: float
    ttc_s: float
    lead_speed_mps: float
    lead_accel_mps2: float

    @property
    def present(self) -> bool:
        return self.index >= 0


def _lead_truth(index: int, gap_m: float, closing_speed_mps: float, ttc_s: float,
                lead_speed_mps: float, lead_accel_mps2: float) -> LeadTruth:
    """``LeadTruth(...)`` without the frozen dataclass's six ``object.__setattr__`` calls
    (the env builds one a step; the fields are ``Traffic.lead``'s own floats)."""
    t = object.__new__(LeadTruth)
    d = t.__dict__
    d["index"], d["gap_m"], d["closing_speed_mps"] = index, gap_m, closing_speed_mps
    d["ttc_s"], d["lead_speed_mps"], d["lead_accel_mps2"] = (ttc_s, lead_speed_mps,
                                                             lead_accel_mps2)
    return t


class Traffic:
    """The agents' state over time; ``step`` advances them, ``scene`` shows them to the radar.

    State is kept as plain lists of floats (``x``, ``y``, ``vx``, ``vy``, ``ax``,
    one entry per agent): with a handful of agents, scalar loops cost a few
    microseconds where numpy's per-call overhead would cost tens. Stationary
    agents (rows of posts, parked cars) are indexed by x, so ``scene`` looks only
    at those within range, and ``lead`` / ``contacts`` skip the ones that never
    overlap the ego's width.
    """

    def __init__(self, agents: Sequence[Agent]) -> None:
        self.agents: tuple[Agent, ...] = tuple(agents)
        for i, a in enumerate(self.agents):
            if not isinstance(a, Agent):
                raise ValueError(f"Traffic.agents[{i}] must be an Agent, got {type(a).__name__}")
        self.length = [a.length_m for a in self.agents]
        self.width = [a.width_m for a in self.agents]
        self.rcs_dbsm = [a.rcs_dbsm for a in self.agents]
        self.radar_width = [a.radar_width_m for a in self.agents]
        self.return_height = [RETURN_HEIGHT_M.get(a.kind) for a in self.agents]
        self.drivable = [a.kind in DRIVABLE_KINDS for a in self.agents]
        self._moving = [i for i, a in enumerate(self.agents) if a.behaviour.moves]
        static = sorted((a.x_m, i) for i, a in enumerate(self.agents) if not a.behaviour.moves)
        self._static_x = [x for x, _ in static]
        self._static_i = [i for _, i in static]
        self._in_lane: dict[float, list[int]] = {}
        self._kernel_fixed: dict[float, np.ndarray | None] = {}
        self.reset()

    def __len__(self) -> int:
        return len(self.agents)

    def reset(self) -> None:
        self.time_s = 0.0
        self.x = [a.x_m for a in self.agents]
        self.y = [a.y_m for a in self.agents]
        self.vx = [a.speed_mps for a in self.agents]
        self.vy = [0.0] * len(self.agents)
        self.ax = [0.0] * len(self.agents)
        self._states = {
            i: _AgentState(self.agents[i].x_m, self.agents[i].y_m, self.agents[i].speed_mps)
            for i in self._moving
        }

    def clone(self) -> Traffic:
        """An independent copy of the current state (for "what if" rollouts: the oracle)."""
        other = Traffic.__new__(Traffic)
        other.agents = self.agents
        other.length, other.width = self.length, self.width
        other.rcs_dbsm, other.radar_width = self.rcs_dbsm, self.radar_width
        other.return_height, other.drivable = self.return_height, self.drivable
        other._moving, other._static_x, other._static_i = (
            self._moving, self._static_x, self._static_i)
        other._in_lane = self._in_lane  # caches of facts about the (shared) agents
        other._kernel_fixed = self._kernel_fixed
        other.time_s = self.time_s
        other.x, other.y, other.vx = list(self.x), list(self.y), list(self.vx)
        other.vy, other.ax = list(self.vy), list(self.ax)
        other._states = {i: s.copy() for i, s in self._states.items()}
        return other

    @property
    def moving(self) -> list[int]:
        """Indices of the agents that move (all others are stationary)."""
        return list(self._moving)

    def step(self, dt: float, ego_front_x: float, ego_speed_mps: float) -> None:
        """Advance every agent by dt; the ego's state is what cut-in triggers look at."""
        t = self.time_s
        for i, s in self._states.items():
            self.agents[i].behaviour.advance(s, t, dt, ego_front_x, ego_speed_mps)
            self.x[i], self.y[i], self.vx[i], self.vy[i], self.ax[i] = s.x, s.y, s.vx, s.vy, s.ax
        self.time_s = t + dt

    # ----------------------------------------------------------------- radar's view

    def scene(
        self,
        ego_front_x: float,
        ego_speed_mps: float,
        max_range_m: float,
        fov_half_rad: float = math.radians(30.0),
    ) -> Scene:
        """The ego-frame Scene: agents ahead of the radar within range and field of view.

        Each target is the near face (x relative to the front bumper, y of the
        agent's centre line), velocity relative to the ego; vehicles keep their
        width so the scatterers spread across the face, posts are points. An
        agent counts as in view when the nearer edge of its face is.
        """
        tan_fov = math.tan(fov_half_rad) if fov_half_rad < math.pi / 2 else math.inf
        lo = bisect.bisect_right(self._static_x, ego_front_x + MIN_SCENE_RANGE_M)
        hi = bisect.bisect_right(self._static_x, ego_front_x + max_range_m)
        targets = []
        append, new, hypot = targets.append, object.__new__, math.hypot
        xs, ys, vxs, vys = self.x, self.y, self.vx, self.vy
        radar_width, rcs, height = self.radar_width, self.rcs_dbsm, self.return_height
        for i in (*self._moving, *self._static_i[lo:hi]):
            rel_x = xs[i] - ego_front_x
            if rel_x <= MIN_SCENE_RANGE_M or rel_x > max_range_m:
                continue
            y = ys[i]
            half = 0.5 * radar_width[i]
            if max(abs(y) - half, 0.0) > rel_x * tan_fov or hypot(rel_x, y) > max_range_m:
                continue
            # A Target built without re-running its validation (a cost per target and step):
            # everything here derives from validated Agents (finite floats, RCS within
            # Agent's [-40, 50] dBsm, inside Target's [-60, 60]; width <= 30 m, Target's
            # bound) and only targets at least MIN_SCENE_RANGE_M (> Target's 0.1 m) ahead
            # get here, so it is a valid Target (tests/test_traffic.py rebuilds each one
            # through Target's validation and compares).
            t = new(Target)
            d = t.__dict__
            d["x"], d["y"], d["vx"], d["vy"] = rel_x, y, vxs[i] - ego_speed_mps, vys[i]
            d["rcs_dbsm"], d["width_m"] = rcs[i], 2.0 * half
            h = height[i]
            if h is not None:  # otherwise the Target's car defaults
                d["z_m"], d["height_m"] = h
            append(t)
        return Scene(targets)

    # ----------------------------------------------------------------- ground truth

    def overlaps_laterally(self, i: int, ego_width_m: float) -> bool:
        """Agent i's footprint overlaps the ego's width (ego on y = 0); never for a plate
        or a gantry, which the ego drives over or under."""
        return not self.drivable[i] and abs(self.y[i]) < 0.5 * (self.width[i] + ego_width_m)

    def may_overlap(self, ego_width_m: float) -> list[int]:
        """Agents that can overlap the ego's width: the moving ones and the stationary
        ones that already do."""
        if ego_width_m not in self._in_lane:
            self._in_lane[ego_width_m] = sorted(
                self._moving + [i for i in self._static_i
                                if self.overlaps_laterally(i, ego_width_m)])
        return self._in_lane[ego_width_m]

    def _nearest_ahead(self, ego_front_x: float, ego_length_m: float,
                       ego_width_m: float) -> tuple[int, float]:
        """(index, gap) of the nearest agent ahead overlapping the ego's width; (-1, inf)."""
        rear = ego_front_x - ego_length_m
        best, gap = -1, math.inf
        x, y, length, width, drivable = self.x, self.y, self.length, self.width, self.drivable
        for i in self.may_overlap(ego_width_m):
            g = x[i] - ego_front_x
            # (overlaps_laterally, inlined)
            if (g < gap and x[i] + length[i] > rear and not drivable[i]
                    and abs(y[i]) < 0.5 * (width[i] + ego_width_m)):
                best, gap = i, g
        return best, gap

    def lead_gap(self, ego_front_x: float, ego_length_m: float, ego_width_m: float) -> float:
        """``lead(...).gap_m`` alone (inf without a lead): what a rollout needs per step."""
        return self._nearest_ahead(ego_front_x, ego_length_m, ego_width_m)[1]

    def kernel_fixed(self, ego_width_m: float) -> np.ndarray | None:
        """The fixed table of the compiled rollout (``env.traffic_kernels.FIXED_COLUMNS``),
        one row per ``may_overlap(ego_width_m)`` agent; None when a behaviour has no
        kernel code (a user's subclass: the Python rollout)."""
        if ego_width_m not in self._kernel_fixed:
            rows = []
            for i in self.may_overlap(ego_width_m):
                b = self.agents[i].behaviour
                code = BEHAVIOUR_CODES.get(b.type, -1)
                if code < 0 or type(b) is not BEHAVIOURS[b.type]:
                    rows = None
                    break
                values = [float(getattr(b, f.name)) for f in fields(b)]
                rows.append([self.length[i], self.width[i], float(self.drivable[i]), code,
                             *values, *[0.0] * (N_PARAMS - len(values))])
            self._kernel_fixed[ego_width_m] = (
                None if rows is None else np.array(rows, float).reshape(-1, 4 + N_PARAMS))
        return self._kernel_fixed[ego_width_m]

    def kernel_state(self, ego_width_m: float) -> np.ndarray:
        """The current state table of the compiled rollout
        (``env.traffic_kernels.STATE_COLUMNS``, t_trigger NaN until triggered), rows as
        ``kernel_fixed``'s."""
        states, nan = self._states, math.nan
        rows = []
        for i in self.may_overlap(ego_width_m):
            s = states.get(i)
            if s is None:
                rows.append((self.x[i], self.y[i], self.vx[i], self.vy[i], self.ax[i], nan,
                             self.y[i]))
            else:
                rows.append((s.x, s.y, s.vx, s.vy, s.ax,
                             nan if s.t_trigger is None else s.t_trigger, s.y_start))
        return np.array(rows, float).reshape(-1, 7)

    def lead(self, ego_front_x: float, ego_speed_mps: float, ego_length_m: float,
             ego_width_m: float) -> LeadTruth:
        """The nearest agent ahead overlapping the ego's width, with gap, closing speed, TTC."""
        best, gap = self._nearest_ahead(ego_front_x, ego_length_m, ego_width_m)
        if best < 0:
            return _lead_truth(-1, math.inf, 0.0, math.inf, 0.0, 0.0)
        closing = ego_speed_mps - self.vx[best]
        if gap <= 0.0:
            ttc = 0.0
        else:
            ttc = gap / closing if closing > 0.0 else math.inf
        return _lead_truth(best, gap, closing, ttc, self.vx[best], self.ax[best])

    def contacts(self, ego_front_x: float, ego_length_m: float, ego_width_m: float) -> list[int]:
        """Indices of agents whose footprint overlaps the ego's (a collision)."""
        rear = ego_front_x - ego_length_m
        x, y, length, width, drivable = self.x, self.y, self.length, self.width, self.drivable
        return [  # (overlaps_laterally, inlined)
            i for i in self.may_overlap(ego_width_m)
            if x[i] <= ego_front_x and x[i] + length[i] >= rear and not drivable[i]
            and abs(y[i]) < 0.5 * (width[i] + ego_width_m)
        ]


def require_agents(owner: str, agents: object) -> tuple[Agent, ...]:
    """A tuple of Agents (a list is accepted), else a ValueError naming the bad entry."""
    if isinstance(agents, Agent) or not isinstance(agents, Sequence):
        raise ValueError(f"{owner}.agents must be a sequence of Agent, got {agents!r}")
    out = tuple(agents)
    for i, a in enumerate(out):
        if not isinstance(a, Agent):
            raise ValueError(f"{owner}.agents[{i}] must be an Agent, got {type(a).__name__}")
    return out


__all__ = [
    "LANE_WIDTH_M",
    "G",
    "Agent",
    "Behaviour",
    "Stationary",
    "ConstantSpeed",
    "Braking",
    "CutIn",
    "CutOut",
    "OvertakeCutIn",
    "BEHAVIOURS",
    "behaviour_from_dict",
    "LeadTruth",
    "Traffic",
    "car",
    "motorcycle",
    "oncoming_car",
    "parked_car",
    "post_row",
    "kph_to_mps",
    "require_agents",
]
