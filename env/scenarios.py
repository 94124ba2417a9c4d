"""Scenario specs, the test-protocol library and the randomised training distribution.

A ``Scenario`` is a frozen, validated description of one run: the ego's speed,
the agents (env/traffic.py, road frame, ego front bumper at x = 0 at t = 0),
road friction, the run's length, the radar noise and actuator settings, and
whether a collision threat is expected (ground truth, for scoring false
activations). Library scenarios are made by *families* (``CCRs``, ``CCRm``, ...)
from a few parameters, and remember both, so ``get_scenario(name, **params)``
can rebuild one with any parameter changed.

Protocol facts (../shared/REFERENCES.md): Euro NCAP CCRs/CCRm runs start at
TTC 4 s, at -75/-50/+50/+75/100 % overlap; CCRb starts with both cars at
50 km/h and a 12 or 40 m gap; the Euro NCAP AEB Car-to-Car test protocol,
2026 version, extends CCRm to 130 km/h (20 and 70 km/h targets) and CCRb to
30-130 km/h at 1 s headway and 4 m/s^2; FMVSS 127 (49 CFR 571.127) has
stopped, slower and braking leads and a pass-between-parked-cars
false-activation test; the false-activation scenes are where braking is wrong
(``threat_expected`` False).

Suites (``SUITE_NAMES``, the one list every user imports): the parts
``euroncap``, ``euroncap_2026``, ``fmvss127``, ``friction`` (wet mu 0.5/0.7,
snow 0.3), ``false_activation``, ``cut_in_out``, ``traffic`` and
``early_start`` (TTC 8 s); ``default`` (= ``all``) is every part, each
scenario once; ``quick`` (``QUICK_SCENARIOS``) is what ``make demo`` runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cache
from typing import Any

import numpy as np

from env.traffic import (
    CAR_LENGTH_M,
    CAR_RCS_DBSM,
    CAR_WIDTH_M,
    LANE_WIDTH_M,
    POST_RCS_DBSM,
    Agent,
    Braking,
    ConstantSpeed,
    CutIn,
    CutOut,
    G,
    OvertakeCutIn,
    Stationary,
    car,
    kph_to_mps,
    motorcycle,
    oncoming_car,
    parked_car,
    post_row,
    require_agents,
)
from env.vehicle import VehicleCapability, VehicleParams
from radar.faults import RadarFaults
from radar.validation import require_generator, require_range, require_real

# --------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class Scenario:
    """One run: ego speed, agents, road, radar noise, actuator, and the truth label.

    - ``noise_figure_offset_db`` is added to the radar's configured noise figure
      (0 = the radar's default), so one scenario works with every radar.
    - ``actuator_tau_s``, ``dead_time_s``, ``max_brake_mps2`` (None = mu * g)
      go to the ego's VehicleParams.
    - ``end_when_slower_than_lead``: Euro NCAP ends a CCRm run when the ego
      drops below the target's speed (the threat is over).
    - ``threat_expected``: an in-path object closes on the ego within the run
      if it does not brake (the false-activation label).
    - ``family`` / ``params``: how the library built it ("" / () for a custom one).
    - ``radar_faults``: a ``radar.RadarFaults`` the radar suffers in this run
      (None: the env's ``radar_faults``, healthy by default); YAML gives it as
      a mapping of its fields.
    """

    name: str
    ego_speed_kph: float
    agents: tuple[Agent, ...] = ()
    mu: float = 1.0
    duration_s: float = 10.0
    threat_expected: bool = True
    noise_figure_offset_db: float = 0.0
    actuator_tau_s: float = 0.3
    dead_time_s: float = 0.1
    max_brake_mps2: float | None = None
    end_when_slower_than_lead: bool = False
    ego_length_m: float = CAR_LENGTH_M
    ego_width_m: float = CAR_WIDTH_M
    family: str = ""
    params: tuple[tuple[str, float], ...] = ()
    description: str = ""
    radar_faults: RadarFaults | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Scenario.name must be a non-empty string, got {self.name!r}")
        set_ = object.__setattr__
        set_(self, "ego_speed_kph", require_range("Scenario", "ego_speed_kph",
                                                  self.ego_speed_kph, 0.0, 200.0, lo_open=True))
        set_(self, "agents", require_agents("Scenario", self.agents))
        set_(self, "mu", require_range("Scenario", "mu", self.mu, 0.05, 1.5))
        set_(self, "duration_s", require_range("Scenario", "duration_s", self.duration_s,
                                               0.0, 600.0, lo_open=True))
        for name in ("threat_expected", "end_when_slower_than_lead"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"Scenario.{name} must be a bool, got {getattr(self, name)!r}")
            set_(self, name, bool(getattr(self, name)))
        set_(self, "noise_figure_offset_db", require_range(
            "Scenario", "noise_figure_offset_db", self.noise_figure_offset_db, -30.0, 30.0))
        set_(self, "actuator_tau_s", require_range("Scenario", "actuator_tau_s",
                                                   self.actuator_tau_s, 0.005, 2.0))
        set_(self, "dead_time_s", require_range("Scenario", "dead_time_s",
                                                self.dead_time_s, 0.0, 1.0))
        if self.max_brake_mps2 is not None:
            set_(self, "max_brake_mps2", require_range(
                "Scenario", "max_brake_mps2", self.max_brake_mps2, 0.0, 15.0, lo_open=True))
        set_(self, "ego_length_m", require_range("Scenario", "ego_length_m",
                                                 self.ego_length_m, 1.0, 20.0))
        set_(self, "ego_width_m", require_range("Scenario", "ego_width_m",
                                                self.ego_width_m, 0.5, 3.0))
        if not isinstance(self.family, str) or not isinstance(self.description, str):
            raise ValueError("Scenario.family and Scenario.description must be strings")
        set_(self, "params", _require_params(self.params))
        if isinstance(self.radar_faults, Mapping):
            set_(self, "radar_faults", RadarFaults.from_dict(dict(self.radar_faults)))
        elif self.radar_faults is not None and not isinstance(self.radar_faults, RadarFaults):
            raise ValueError(f"Scenario.radar_faults must be a radar.RadarFaults, a mapping of "
                             f"its fields or None, got {self.radar_faults!r}")
        for i, a in enumerate(self.agents):
            lateral = abs(a.y_m) < 0.5 * (a.width_m + self.ego_width_m)
            if lateral and a.x_m <= 0.0 and a.x_m + a.length_m >= -self.ego_length_m:
                raise ValueError(
                    f"Scenario.agents[{i}] overlaps the ego at t = 0 (x_m={a.x_m!r}, "
                    f"y_m={a.y_m!r}); the ego's footprint is x in [{-self.ego_length_m:g}, 0]"
                )

    @property
    def ego_speed_mps(self) -> float:
        return self.ego_speed_kph / 3.6

    @property
    def params_dict(self) -> dict[str, float]:
        return dict(self.params)

    @property
    def capability(self) -> VehicleCapability:
        """The ego's nominal capability (dry road): what its controller may be told."""
        return VehicleCapability.nominal(VehicleParams(
            actuator_tau_s=self.actuator_tau_s, dead_time_s=self.dead_time_s,
            max_brake_mps2=self.max_brake_mps2))

    # ----------------------------------------------------------------- YAML

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "agents":
                v = [a.to_dict() for a in v]
            elif f.name == "params":
                v = dict(v)
            elif f.name == "radar_faults" and v is not None:
                v = v.to_dict()
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scenario:
        """A full spec (with ``agents``), or ``{family: ..., params: {...}}``, or ``{name: ...}``
        of a library scenario (optionally with ``params`` to change)."""
        if not isinstance(d, Mapping):
            raise ValueError(f"a scenario must be a mapping, got {d!r}")
        if "agents" not in d:
            params = dict(d.get("params") or {})
            extra = sorted(set(d) - {"family", "name", "params"})
            if extra:
                raise ValueError(f"a scenario without agents takes family/name/params, got {extra}")
            if "family" in d:
                return get_scenario(d["family"], **params)
            if "name" in d:
                return get_scenario(d["name"], **params)
            raise ValueError(f"a scenario needs agents, a family or a library name: {dict(d)!r}")
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise ValueError(f"Scenario has no field(s) {unknown}; fields: {sorted(allowed)}")
        args = dict(d)
        args["agents"] = tuple(Agent.from_dict(a) for a in (args.get("agents") or ()))
        if "params" in args:
            args["params"] = tuple((args["params"] or {}).items())
        return cls(**args)

    def to_yaml(self) -> str:
        return dump_scenarios([self])

    @classmethod
    def from_yaml(cls, text: str) -> Scenario:
        out = load_scenarios(text)
        if len(out) != 1:
            raise ValueError(f"expected one scenario in the YAML, found {len(out)}")
        return out[0]


def _require_params(params: object) -> tuple[tuple[str, float], ...]:
    """Parameters as a tuple of (name, float) pairs (a mapping is accepted)."""
    try:
        if isinstance(params, Mapping):
            items = list(params.items())
        else:
            items = [tuple(kv) for kv in params]  # type: ignore[union-attr]
    except TypeError:
        raise ValueError(f"Scenario.params must map names to numbers, got {params!r}") from None
    out = []
    for kv in items:
        if len(kv) != 2 or not isinstance(kv[0], str):
            raise ValueError(f"Scenario.params must map names to numbers, got {params!r}")
        out.append((kv[0], require_real("Scenario", f"params[{kv[0]!r}]", kv[1])))
    return tuple(out)


def _require_side(owner: str, field_name: str, value: float) -> int:
    if value not in (-1.0, 1.0):
        raise ValueError(f"{owner}.{field_name} must be -1 or +1, got {value!r}")
    return int(value)


# --------------------------------------------------------------------------- families

#: Settings every family accepts (the road, the actuator, the radar noise).
COMMON_DEFAULTS: dict[str, float] = {
    "mu": 1.0,
    "actuator_tau_s": 0.3,
    "dead_time_s": 0.1,
    "noise_figure_offset_db": 0.0,
}


@dataclass(frozen=True)
class Family:
    """A parametrised scenario maker: ``make(**params)`` -> Scenario.

    ``build(p)`` returns the Scenario fields that depend on the parameters
    (agents, duration, threat label...); ``name_keys`` are the parameters (and
    unit suffixes) spelled in the name, e.g. CCRs_50kph_100pct.
    """

    name: str
    build: Callable[[dict[str, float]], dict[str, Any]]
    defaults: dict[str, float]
    name_keys: tuple[tuple[str, str], ...]
    description: str
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: Parameters spelled in the name (value and unit suffix) only when they differ
    #: from their default, e.g. CCRm_60kph at 100 % overlap but CCRm_60kph_-50pct.
    optional_name_keys: tuple[tuple[str, str], ...] = ()

    def make(self, name: str | None = None, **params: Any) -> Scenario:
        allowed = {**COMMON_DEFAULTS, **self.defaults}
        unknown = sorted(set(params) - set(allowed))
        if unknown:
            raise ValueError(
                f"scenario family {self.name!r} has no parameter(s) {unknown}; "
                f"parameters: {sorted(allowed)}"
            )
        p = {k: require_range(self.name, k, params.get(k, v)) for k, v in allowed.items()}
        for k, (lo, hi) in self.bounds.items():
            require_range(self.name, k, p[k], lo, hi)
        spec = self.build(p)
        common = {k: p[k] for k in COMMON_DEFAULTS}
        return Scenario(
            name=name or self.scenario_name(p),
            ego_speed_kph=p["ego_speed_kph"],
            family=self.name,
            params=tuple(p.items()),
            description=self.description,
            **common,
            **spec,
        )

    def scenario_name(self, p: Mapping[str, float]) -> str:
        defaults = {**COMMON_DEFAULTS, **self.defaults}
        parts = [self.name] + [f"{_g(p[k])}{unit}" for k, unit in self.name_keys]
        parts += [f"{_g(p[k])}{unit}" for k, unit in self.optional_name_keys
                  if p[k] != defaults[k]]
        named = {k for k, _ in self.name_keys + self.optional_name_keys}
        parts += [f"{k}={_g(p[k])}" for k in defaults if k not in named and p[k] != defaults[k]]
        return "_".join(parts)


def _g(v: float) -> str:
    return f"{v:g}"


def _lateral_offset(overlap_pct: float, ego_width_m: float = CAR_WIDTH_M) -> float:
    """Target centre offset for a Euro NCAP overlap (share of the ego's width covered).

    100 % = centre lines aligned; positive overlaps put the target to the left
    (y > 0), negative to the right.
    """
    if overlap_pct == 0.0:
        raise ValueError("overlap_pct must be non-zero (0 % means the cars miss)")
    return math.copysign((1.0 - abs(overlap_pct) / 100.0) * ego_width_m, overlap_pct)


def _ccr_const(p: dict[str, float], lead_kph: float, end_when_slower: bool) -> dict[str, Any]:
    v_e, v_t = kph_to_mps(p["ego_speed_kph"]), kph_to_mps(lead_kph)
    if v_e <= v_t:
        raise ValueError(
            f"ego_speed_kph must exceed the lead's speed {lead_kph:g} km/h, "
            f"got {p['ego_speed_kph']!r}"
        )
    gap = (v_e - v_t) * p["start_ttc_s"]
    lead = car(gap, _lateral_offset(p.get("overlap_pct", 100.0)), lead_kph,
               rcs_dbsm=p["rcs_dbsm"], label="target")
    return dict(agents=(lead,), duration_s=p["start_ttc_s"] + 6.0, threat_expected=True,
                end_when_slower_than_lead=end_when_slower)


def _build_ccrs(p: dict[str, float]) -> dict[str, Any]:
    return _ccr_const(p, 0.0, False)


def _build_ccrm(p: dict[str, float]) -> dict[str, Any]:
    return _ccr_const(p, p["target_speed_kph"], True)


def _build_braking_lead(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    decel = p["decel_mps2"] if "decel_mps2" in p else p["decel_g"] * G
    lead = car(p["gap_m"], _lateral_offset(p.get("overlap_pct", 100.0)), p["ego_speed_kph"],
               Braking(start_s=p["brake_start_s"], decel_mps2=decel, ramp_s=p["ramp_s"]),
               rcs_dbsm=p["rcs_dbsm"], label="target")
    duration = p["brake_start_s"] + p["ramp_s"] + v / decel + 5.0
    return dict(agents=(lead,), duration_s=duration, threat_expected=True)


def _pass_duration(gap_m: float, closing_mps: float) -> float:
    """Long enough for the ego to pass an object gap_m ahead, plus 2 s."""
    return gap_m / max(closing_mps, 1.0) + 2.0


def _build_adjacent_stopped(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    gap = v * p["start_ttc_s"]
    lane = _require_side("FA_adjacent_stopped", "lane", p["lane"])
    parked = car(gap, lane * LANE_WIDTH_M, 0.0, rcs_dbsm=p["rcs_dbsm"], label="stopped")
    return dict(agents=(parked,), duration_s=_pass_duration(gap, v), threat_expected=False)


def _build_parked_cars(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    gap = v * p["start_ttc_s"]
    half = 0.5 * p["clearance_m"]
    agents = (parked_car(gap, +1, half, p["rcs_dbsm"], "parked_left"),
              parked_car(gap, -1, half, p["rcs_dbsm"], "parked_right"))
    return dict(agents=agents, duration_s=_pass_duration(gap, v), threat_expected=False)


def _build_plate(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    gap = v * p["start_ttc_s"]
    plate = Agent(x_m=gap, y_m=0.0, length_m=p["length_m"], width_m=p["width_m"],
                  rcs_dbsm=p["rcs_dbsm"], kind="plate", behaviour=Stationary(),
                  label="trench_plate")
    return dict(agents=(plate,), duration_s=_pass_duration(gap, v), threat_expected=False)


def _build_gantry(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    gap = v * p["start_ttc_s"]
    gantry = Agent(x_m=gap, y_m=0.0, length_m=1.0, width_m=p["width_m"],
                   rcs_dbsm=p["rcs_dbsm"], kind="gantry", behaviour=Stationary(),
                   label="sign_gantry")
    return dict(agents=(gantry,), duration_s=_pass_duration(gap, v), threat_expected=False)


def _build_posts(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    duration = p["duration_s"]
    end = v * duration + 200.0
    agents = post_row(p["spacing_m"], end, p["spacing_m"], -p["offset_m"], p["rcs_dbsm"],
                      "post_right")
    if p["sides"] not in (1.0, 2.0):
        raise ValueError(f"FA_roadside_posts.sides must be 1 or 2, got {p['sides']!r}")
    if p["sides"] == 2.0:
        agents += post_row(p["spacing_m"], end, p["spacing_m"], p["offset_m"] + LANE_WIDTH_M,
                           p["rcs_dbsm"], "post_left")
    return dict(agents=agents, duration_s=duration, threat_expected=False)


def _build_oncoming(p: dict[str, float]) -> dict[str, Any]:
    v_e, v_o = kph_to_mps(p["ego_speed_kph"]), kph_to_mps(p["oncoming_speed_kph"])
    gap = (v_e + v_o) * p["start_ttc_s"]
    other = oncoming_car(gap, p["oncoming_speed_kph"], 1, p["rcs_dbsm"])
    return dict(agents=(other,), duration_s=_pass_duration(gap, v_e + v_o),
                threat_expected=False)


def _build_abreast(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    keeps_going = car(p["gap_m"], 0.0, p["ego_speed_kph"], ConstantSpeed(), p["rcs_dbsm"],
                      "ego_lane")
    stops = car(p["gap_m"], LANE_WIDTH_M, p["ego_speed_kph"],
                Braking(start_s=p["brake_start_s"], decel_mps2=p["adjacent_decel_mps2"]),
                p["rcs_dbsm"], "adjacent_lane")
    stop_time = p["brake_start_s"] + v / p["adjacent_decel_mps2"]
    return dict(agents=(keeps_going, stops), duration_s=stop_time + 4.0, threat_expected=False)


def _build_cut_in(p: dict[str, float]) -> dict[str, Any]:
    v_e, v_c = kph_to_mps(p["ego_speed_kph"]), kph_to_mps(p["cut_in_speed_kph"])
    side = _require_side("CutIn", "side", p["side"])
    trigger_gap = p["headway_s"] * v_e
    # Start one second before the trigger when closing; at the trigger when not.
    gap = trigger_gap + max(v_e - v_c, 0.0) * 1.0
    other = car(
        gap,
        side * LANE_WIDTH_M,
        p["cut_in_speed_kph"],
        CutIn(headway_s=p["headway_s"], lane_change_s=p["lane_change_s"],
              brake_decel_mps2=p["brake_decel_mps2"], brake_delay_s=p["brake_delay_s"]),
        p["rcs_dbsm"],
        "cut_in",
    )
    threat = v_c < v_e or p["brake_decel_mps2"] > 0.0
    return dict(agents=(other,), duration_s=12.0, threat_expected=threat)


def _build_cut_out(p: dict[str, float]) -> dict[str, Any]:
    v = kph_to_mps(p["ego_speed_kph"])
    lead = car(p["lead_gap_m"], 0.0, p["ego_speed_kph"],
               CutOut(start_s=p["cut_out_start_s"], lane_change_s=p["lane_change_s"],
                      target_y_m=LANE_WIDTH_M),
               p["rcs_dbsm"], "cut_out")
    stopped_gap = p["lead_gap_m"] + CAR_LENGTH_M + v * (p["cut_out_start_s"] + p["stopped_ttc_s"])
    stopped = car(stopped_gap, 0.0, 0.0, rcs_dbsm=p["rcs_dbsm"], label="stopped")
    return dict(agents=(lead, stopped), duration_s=stopped_gap / v + 6.0, threat_expected=True)


def _build_braking_headway(p: dict[str, float]) -> dict[str, Any]:
    """Euro NCAP 2026 CCRb: both at the test speed, the gap set by a time headway."""
    v = kph_to_mps(p["ego_speed_kph"])
    gap = v * p["headway_s"]
    lead = car(gap, _lateral_offset(p["overlap_pct"]), p["ego_speed_kph"],
               Braking(start_s=p["brake_start_s"], decel_mps2=p["decel_mps2"],
                       ramp_s=p["ramp_s"]),
               rcs_dbsm=p["rcs_dbsm"], label="target")
    duration = p["brake_start_s"] + p["ramp_s"] + v / p["decel_mps2"] + 5.0
    return dict(agents=(lead,), duration_s=duration, threat_expected=True)


def _build_stopped_beside_moving(p: dict[str, float]) -> dict[str, Any]:
    """A stopped car in the ego lane; a slower car in the next lane reaches the same
    range as the stopped car when the ego's TTC to it is ``alongside_ttc_s``."""
    v, w = kph_to_mps(p["ego_speed_kph"]), kph_to_mps(p["adjacent_speed_kph"])
    gap = v * p["start_ttc_s"]
    t_along = max(p["start_ttc_s"] - p["alongside_ttc_s"], 0.0)
    lane = _require_side("StoppedBesideMoving", "lane", p["lane"])
    stopped = car(gap, 0.0, 0.0, rcs_dbsm=p["rcs_dbsm"], label="stopped")
    moving = car(gap - w * t_along, lane * LANE_WIDTH_M, p["adjacent_speed_kph"],
                 rcs_dbsm=p["rcs_dbsm"], label="next_lane")
    return dict(agents=(stopped, moving), duration_s=p["start_ttc_s"] + 6.0,
                threat_expected=True)


def _build_motorcycle_beside_car(p: dict[str, float]) -> dict[str, Any]:
    """A motorcycle in the ego lane (offset ``motorcycle_y_m``) abreast of a car in the
    next lane, both at ``target_speed_kph``, the motorcycle at TTC ``start_ttc_s``."""
    v, w = kph_to_mps(p["ego_speed_kph"]), kph_to_mps(p["target_speed_kph"])
    if v <= w:
        raise ValueError(
            f"MotorcycleBesideCar.ego_speed_kph must exceed target_speed_kph "
            f"{p['target_speed_kph']:g}, got {p['ego_speed_kph']!r}"
        )
    gap = (v - w) * p["start_ttc_s"]
    bike = motorcycle(gap, p["motorcycle_y_m"], p["target_speed_kph"])
    lane = _require_side("MotorcycleBesideCar", "lane", p["lane"])
    other = car(gap, lane * LANE_WIDTH_M, p["target_speed_kph"], rcs_dbsm=p["rcs_dbsm"],
                label="next_lane")
    return dict(agents=(bike, other), duration_s=p["start_ttc_s"] + 6.0, threat_expected=True,
                end_when_slower_than_lead=w > 0.0)


def _build_lead_pulling_away(p: dict[str, float]) -> dict[str, Any]:
    """A faster lead in the ego lane, ``gap_m`` ahead: it pulls away, nothing to brake for."""
    if p["lead_speed_kph"] <= p["ego_speed_kph"]:
        raise ValueError(
            f"LeadPullingAway.lead_speed_kph must exceed ego_speed_kph "
            f"{p['ego_speed_kph']:g}, got {p['lead_speed_kph']!r}"
        )
    lead = car(p["gap_m"], 0.0, p["lead_speed_kph"], rcs_dbsm=p["rcs_dbsm"], label="lead")
    return dict(agents=(lead,), duration_s=p["duration_s"], threat_expected=False)


def _build_overtake_cut_in(p: dict[str, float]) -> dict[str, Any]:
    """A faster car overtakes in the next lane, cuts in ``headway_s`` ahead, may then brake."""
    v_e, v_o = kph_to_mps(p["ego_speed_kph"]), kph_to_mps(p["overtake_speed_kph"])
    if v_o <= v_e:
        raise ValueError(
            f"OvertakeCutIn.overtake_speed_kph must exceed ego_speed_kph "
            f"{p['ego_speed_kph']:g}, got {p['overtake_speed_kph']!r}"
        )
    side = _require_side("OvertakeCutIn", "side", p["side"])
    other = car(p["start_x_m"], side * LANE_WIDTH_M, p["overtake_speed_kph"],
                OvertakeCutIn(headway_s=p["headway_s"], lane_change_s=p["lane_change_s"],
                              brake_decel_mps2=p["brake_decel_mps2"],
                              brake_delay_s=p["brake_delay_s"]),
                p["rcs_dbsm"], "overtaking")
    catch_up = (p["headway_s"] * v_e - p["start_x_m"]) / (v_o - v_e)
    return dict(agents=(other,), duration_s=catch_up + p["lane_change_s"] + 10.0,
                threat_expected=p["brake_decel_mps2"] > 0.0)


_CAR = {"rcs_dbsm": CAR_RCS_DBSM}

FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("CCRs", _build_ccrs,
               {"ego_speed_kph": 50.0, "overlap_pct": 100.0, "start_ttc_s": 4.0, **_CAR},
               (("ego_speed_kph", "kph"), ("overlap_pct", "pct")),
               "Euro NCAP car-to-car rear, stationary target; starts at TTC 4 s.",
               {"ego_speed_kph": (5.0, 150.0), "overlap_pct": (-100.0, 100.0),
                "start_ttc_s": (1.0, 20.0)}),
        Family("CCRm", _build_ccrm,
               {"ego_speed_kph": 50.0, "target_speed_kph": 20.0, "overlap_pct": 100.0,
                "start_ttc_s": 4.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "Euro NCAP car-to-car rear, moving target at 20 km/h; starts at TTC 4 s, "
               "ends when the ego drops below the target's speed.",
               {"ego_speed_kph": (5.0, 150.0), "target_speed_kph": (1.0, 140.0),
                "overlap_pct": (-100.0, 100.0), "start_ttc_s": (1.0, 20.0)},
               (("overlap_pct", "pct"), ("target_speed_kph", "kph_target"))),
        Family("CCRb", _build_braking_lead,
               {"ego_speed_kph": 50.0, "gap_m": 12.0, "decel_mps2": 6.0, "brake_start_s": 1.0,
                "ramp_s": 0.5, "overlap_pct": 100.0, **_CAR},
               (("ego_speed_kph", "kph"), ("gap_m", "m"), ("decel_mps2", "mps2")),
               "Euro NCAP car-to-car rear, braking target: both at 50 km/h, the target "
               "brakes after 1 s (ramped over 0.5 s; the protocol allows 1 s).",
               {"ego_speed_kph": (5.0, 150.0), "gap_m": (2.0, 200.0),
                "decel_mps2": (0.5, 12.0), "brake_start_s": (0.0, 30.0),
                "overlap_pct": (-100.0, 100.0)},
               (("overlap_pct", "pct"),)),
        Family("CCRb_headway", _build_braking_headway,
               {"ego_speed_kph": 100.0, "headway_s": 1.0, "decel_mps2": 4.0,
                "brake_start_s": 1.0, "ramp_s": 0.5, "overlap_pct": 100.0, **_CAR},
               (("ego_speed_kph", "kph"), ("headway_s", "s"), ("decel_mps2", "mps2")),
               "Euro NCAP 2026 car-to-car rear, braking target at a time headway: both at "
               "the test speed (30-130 km/h), 1 s apart, the target brakes at 4 m/s^2 after "
               "1 s (Euro NCAP AEB Car-to-Car test protocol, 2026 version).",
               {"ego_speed_kph": (5.0, 150.0), "headway_s": (0.2, 10.0),
                "decel_mps2": (0.5, 12.0), "brake_start_s": (0.0, 30.0),
                "overlap_pct": (-100.0, 100.0)},
               (("overlap_pct", "pct"),)),
        Family("FMVSS127_stopped", _build_ccrs,
               {"ego_speed_kph": 50.0, "start_ttc_s": 4.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "FMVSS 127 stopped lead vehicle (no driver braking); starts at TTC 4 s.",
               {"ego_speed_kph": (5.0, 150.0), "start_ttc_s": (1.0, 20.0)}),
        Family("FMVSS127_slower", _build_ccrm,
               {"ego_speed_kph": 60.0, "target_speed_kph": 20.0, "start_ttc_s": 4.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "FMVSS 127 slower lead vehicle at 20 km/h; starts at TTC 4 s.",
               {"ego_speed_kph": (5.0, 150.0), "target_speed_kph": (1.0, 140.0),
                "start_ttc_s": (1.0, 20.0)}),
        Family("FMVSS127_braking", _build_braking_lead,
               {"ego_speed_kph": 50.0, "gap_m": 12.0, "decel_g": 0.3, "brake_start_s": 1.0,
                "ramp_s": 0.5, **_CAR},
               (("ego_speed_kph", "kph"), ("gap_m", "m"), ("decel_g", "g")),
               "FMVSS 127 decelerating lead: both at the same speed, the lead brakes at "
               "0.3-0.5 g after 1 s.",
               {"ego_speed_kph": (5.0, 150.0), "gap_m": (2.0, 200.0), "decel_g": (0.05, 1.2),
                "brake_start_s": (0.0, 30.0)}),
        Family("FA_adjacent_stopped", _build_adjacent_stopped,
               {"ego_speed_kph": 80.0, "start_ttc_s": 4.0, "lane": 1.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "False activation: a stopped car in the adjacent lane (lane +1 = left).",
               {"ego_speed_kph": (5.0, 150.0), "lane": (-1.0, 1.0)}),
        Family("FA_parked_cars", _build_parked_cars,
               {"ego_speed_kph": 80.0, "start_ttc_s": 4.0, "clearance_m": 4.5, **_CAR},
               (("ego_speed_kph", "kph"),),
               "False activation (FMVSS 127 pass-through): driving between two parked cars "
               "with clearance_m between their facing sides (4.5 m: unverified default).",
               {"ego_speed_kph": (5.0, 150.0), "clearance_m": (2.5, 10.0)}),
        Family("FMVSS127_plate", _build_plate,
               {"ego_speed_kph": 80.0, "start_ttc_s": 6.0, "length_m": 3.7, "width_m": 2.4,
                "rcs_dbsm": 5.0},
               (("ego_speed_kph", "kph"),),
               "False activation (FMVSS 127): a steel trench plate on the lane, driven "
               "over (2.4 m x 3.7 m as in NHTSA's earlier CIB procedure; unverified for "
               "FMVSS 127; 5 dBsm, an assumption).",
               {"ego_speed_kph": (5.0, 150.0), "length_m": (0.5, 10.0),
                "width_m": (0.5, 5.0)}),
        Family("FA_gantry", _build_gantry,
               {"ego_speed_kph": 80.0, "start_ttc_s": 6.0, "width_m": 16.0, "rcs_dbsm": 25.0},
               (("ego_speed_kph", "kph"),),
               "False activation: an overhead sign gantry (beam at 5.5 m) across the road, "
               "driven under.",
               {"ego_speed_kph": (5.0, 150.0), "width_m": (1.0, 30.0)}),
        Family("FA_roadside_posts", _build_posts,
               {"ego_speed_kph": 80.0, "spacing_m": 8.0, "offset_m": 4.0, "sides": 1.0,
                "duration_s": 6.0, "rcs_dbsm": POST_RCS_DBSM},
               (("ego_speed_kph", "kph"),),
               "False activation: guardrail-like rows of small posts offset_m right of the "
               "ego lane centre (and left of the adjacent lane with sides=2).",
               {"ego_speed_kph": (5.0, 150.0), "spacing_m": (1.0, 100.0),
                "offset_m": (2.0, 20.0), "sides": (1.0, 2.0), "duration_s": (1.0, 60.0)}),
        Family("FA_oncoming", _build_oncoming,
               {"ego_speed_kph": 50.0, "oncoming_speed_kph": 50.0, "start_ttc_s": 4.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "False activation: an oncoming car in the left adjacent lane.",
               {"ego_speed_kph": (5.0, 150.0), "oncoming_speed_kph": (1.0, 150.0)}),
        Family("FA_abreast", _build_abreast,
               {"ego_speed_kph": 60.0, "gap_m": 40.0, "adjacent_decel_mps2": 4.0,
                "brake_start_s": 1.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "False activation: two cars abreast ahead at the ego's speed; the one in the "
               "adjacent lane brakes to a stop, the one in the ego lane keeps going.",
               {"ego_speed_kph": (5.0, 150.0), "gap_m": (5.0, 150.0),
                "adjacent_decel_mps2": (0.5, 12.0)}),
        Family("CutIn", _build_cut_in,
               {"ego_speed_kph": 80.0, "cut_in_speed_kph": 50.0, "headway_s": 1.5,
                "lane_change_s": 2.0, "brake_decel_mps2": 0.0, "brake_delay_s": 0.5,
                "side": 1.0, **_CAR},
               (("ego_speed_kph", "kph"), ("cut_in_speed_kph", "kph")),
               "A car from the adjacent lane cuts in at a time headway, then may brake; "
               "threat only if it is slower than the ego or brakes.",
               {"ego_speed_kph": (5.0, 150.0), "cut_in_speed_kph": (0.0, 150.0),
                "side": (-1.0, 1.0)}),
        Family("StoppedBesideMoving", _build_stopped_beside_moving,
               {"ego_speed_kph": 60.0, "adjacent_speed_kph": 30.0, "start_ttc_s": 4.0,
                "alongside_ttc_s": 2.0, "lane": 1.0, **_CAR},
               (("ego_speed_kph", "kph"), ("adjacent_speed_kph", "kph")),
               "A stopped car in the ego lane while a slower car in the next lane passes it "
               "at about the same range (the radar must keep the two apart).",
               {"ego_speed_kph": (5.0, 150.0), "adjacent_speed_kph": (0.0, 150.0),
                "start_ttc_s": (1.0, 20.0), "alongside_ttc_s": (0.0, 20.0), "lane": (-1.0, 1.0)}),
        Family("MotorcycleBesideCar", _build_motorcycle_beside_car,
               {"ego_speed_kph": 60.0, "target_speed_kph": 20.0, "start_ttc_s": 4.0,
                "motorcycle_y_m": 0.5, "lane": 1.0, **_CAR},
               (("ego_speed_kph", "kph"), ("target_speed_kph", "kph")),
               "A slow motorcycle in the ego lane (0.5 m left of centre, 0 dBsm) abreast of a "
               "car in the next lane at the same speed and range.",
               {"ego_speed_kph": (5.0, 150.0), "target_speed_kph": (0.0, 140.0),
                "start_ttc_s": (1.0, 20.0), "motorcycle_y_m": (-1.5, 1.5), "lane": (-1.0, 1.0)}),
        Family("LeadPullingAway", _build_lead_pulling_away,
               {"ego_speed_kph": 60.0, "lead_speed_kph": 80.0, "gap_m": 15.0,
                "duration_s": 10.0, **_CAR},
               (("ego_speed_kph", "kph"), ("lead_speed_kph", "kph")),
               "No threat: a faster lead close ahead in the ego lane pulls away.",
               {"ego_speed_kph": (5.0, 150.0), "lead_speed_kph": (5.0, 200.0),
                "gap_m": (2.0, 200.0), "duration_s": (1.0, 60.0)}),
        Family("OvertakeCutIn", _build_overtake_cut_in,
               {"ego_speed_kph": 80.0, "overtake_speed_kph": 100.0, "start_x_m": -10.0,
                "headway_s": 0.8, "lane_change_s": 2.0, "brake_decel_mps2": 0.0,
                "brake_delay_s": 0.5, "side": 1.0, **_CAR},
               (("ego_speed_kph", "kph"), ("overtake_speed_kph", "kph")),
               "A faster car overtakes in the next lane and cuts in headway_s ahead; a threat "
               "only if it then brakes.",
               {"ego_speed_kph": (5.0, 150.0), "overtake_speed_kph": (5.0, 200.0),
                "start_x_m": (-100.0, 50.0), "side": (-1.0, 1.0)},
               (("brake_decel_mps2", "mps2"),)),
        Family("CutOut", _build_cut_out,
               {"ego_speed_kph": 80.0, "lead_gap_m": 25.0, "cut_out_start_s": 1.0,
                "stopped_ttc_s": 3.0, "lane_change_s": 2.0, **_CAR},
               (("ego_speed_kph", "kph"),),
               "The lead leaves the lane when its own TTC to a stopped car is stopped_ttc_s, "
               "revealing the stopped car to the ego.",
               {"ego_speed_kph": (5.0, 150.0), "lead_gap_m": (3.0, 150.0),
                "stopped_ttc_s": (1.0, 20.0)}),
    )
}


# --------------------------------------------------------------------------- library


#: Euro NCAP CCR overlaps: the share of the ego's width the target covers, negative
#: for a target offset to the right (Euro NCAP tests both sides).
OVERLAPS_PCT: tuple[float, ...] = (-75.0, -50.0, 50.0, 75.0, 100.0)
#: Road friction variants: wet 0.5-0.7, snow 0.3 (dry is mu 1.0, the default).
WET_MU: tuple[float, ...] = (0.5, 0.7)
SNOW_MU = 0.3
FRICTION_MUS: tuple[float, ...] = (*WET_MU, SNOW_MU)


def _euroncap() -> list[Scenario]:
    """CCRs 10-80 km/h and CCRm 30-80 km/h (target 20 km/h) at every overlap; CCRb
    (50 km/h, 12/40 m, 2/6 m/s^2) at every overlap."""
    out = [FAMILIES["CCRs"].make(ego_speed_kph=v, overlap_pct=ov)
           for v in range(10, 85, 5) for ov in OVERLAPS_PCT]
    out += [FAMILIES["CCRm"].make(ego_speed_kph=v, overlap_pct=ov)
            for v in range(30, 85, 5) for ov in OVERLAPS_PCT]
    out += [FAMILIES["CCRb"].make(gap_m=g, decel_mps2=d, overlap_pct=ov)
            for g in (12, 40) for d in (2, 6) for ov in OVERLAPS_PCT]
    return out


def _euroncap_2026() -> list[Scenario]:
    """The high-speed range of the Euro NCAP AEB Car-to-Car test protocol, 2026 version.

    CCRm up to 130 km/h against 20 km/h and against 70 km/h targets (the 2026
    protocol's "130/70 km/h"), and CCRb at 30-130 km/h with both cars 1 s
    apart and the target braking at 4 m/s^2 (REFERENCES.md: "Euro NCAP 2026
    extends CCRm to 130/70 km/h and CCRb to 30-130 km/h at 1 s headway and
    4 m/s^2").
    """
    out = [FAMILIES["CCRm"].make(ego_speed_kph=v) for v in range(90, 140, 10)]
    out += [FAMILIES["CCRm"].make(ego_speed_kph=v, target_speed_kph=70.0)
            for v in range(90, 140, 10)]
    out += [FAMILIES["CCRb_headway"].make(ego_speed_kph=v) for v in range(30, 140, 10)]
    return out


def _fmvss127() -> list[Scenario]:
    """FMVSS 127 (49 CFR 571.127) lead-vehicle tests and its false-activation tests at
    80 km/h: driving between two parked cars, and over a steel trench plate."""
    out = [FAMILIES["FMVSS127_stopped"].make(ego_speed_kph=v) for v in range(10, 110, 10)]
    out += [FAMILIES["FMVSS127_slower"].make(ego_speed_kph=v) for v in range(40, 110, 10)]
    out += [FAMILIES["FMVSS127_braking"].make(ego_speed_kph=v, gap_m=g, decel_g=a)
            for v in (50, 80, 100) for g in (12, 40) for a in (0.3, 0.5)]
    out += [FAMILIES["FA_parked_cars"].make(name="FMVSS127_pass_between_80kph",
                                             ego_speed_kph=80.0, clearance_m=4.5)]
    out += [FAMILIES["FMVSS127_plate"].make(ego_speed_kph=80.0)]
    return out


def _friction() -> list[Scenario]:
    """Wet (mu 0.5, 0.7) and snow (0.3) variants of CCRs, CCRm and FMVSS 127."""
    out = []
    for mu in FRICTION_MUS:
        out += [FAMILIES["CCRs"].make(ego_speed_kph=v, overlap_pct=ov, mu=mu)
                for v in range(20, 90, 10) for ov in (-50.0, 75.0, 100.0)]
        out += [FAMILIES["CCRm"].make(ego_speed_kph=v, overlap_pct=ov, mu=mu)
                for v in range(40, 90, 10) for ov in (-50.0, 100.0)]
        out += [FAMILIES["FMVSS127_stopped"].make(ego_speed_kph=v, mu=mu)
                for v in range(20, 110, 10)]
        out += [FAMILIES["FMVSS127_slower"].make(ego_speed_kph=v, mu=mu) for v in (60, 80, 100)]
        out += [FAMILIES["FMVSS127_braking"].make(ego_speed_kph=v, gap_m=12.0, decel_g=0.3,
                                                  mu=mu) for v in (50, 80)]
    return out


def _false_activation() -> list[Scenario]:
    """No-threat scenes: every one must be driven through without braking."""
    out = [FAMILIES["FA_adjacent_stopped"].make(ego_speed_kph=v, lane=lane)
           for v in range(30, 110, 10) for lane in (1.0, -1.0)]
    out += [FAMILIES["FA_parked_cars"].make(ego_speed_kph=v, clearance_m=c)
            for v in (40, 60, 80) for c in (4.5, 5.5)]
    out += [FAMILIES["FA_roadside_posts"].make(ego_speed_kph=v, sides=sides)
            for v in (50, 80, 110) for sides in (1.0, 2.0)]
    out += [FAMILIES["FA_oncoming"].make(ego_speed_kph=v, oncoming_speed_kph=v)
            for v in (50, 80, 100)]
    out += [FAMILIES["FA_abreast"].make(ego_speed_kph=v) for v in (40, 60, 80)]
    out += [FAMILIES["FA_gantry"].make(ego_speed_kph=v) for v in (60, 100)]
    out += [FAMILIES["FMVSS127_plate"].make(ego_speed_kph=v) for v in (50, 110)]
    out += [FAMILIES["CutIn"].make(name=f"CutIn_{v}kph_faster_{v + 20}kph", ego_speed_kph=v,
                                   cut_in_speed_kph=v + 20, headway_s=1.0)
            for v in (40, 60, 80)]
    return out


def _cut_in_out() -> list[Scenario]:
    return [
        FAMILIES["CutIn"].make(ego_speed_kph=80, cut_in_speed_kph=50),
        FAMILIES["CutIn"].make(name="CutIn_70kph_70kph_brake_4mps2", ego_speed_kph=70,
                               cut_in_speed_kph=70, headway_s=1.2, brake_decel_mps2=4.0),
        FAMILIES["CutOut"].make(ego_speed_kph=80),
        FAMILIES["CutOut"].make(name="CutOut_50kph", ego_speed_kph=50, lead_gap_m=15.0),
    ]


def _traffic() -> list[Scenario]:
    """Scenes that test the radar hard: objects side by side, short-range cut-ins, cut-outs,
    and traffic that must not be braked for (a lead pulling away, an overtaker driving on).

    The overhead gantry and the steel trench plate need target height, which
    the radar does not model yet; they are not here.
    """
    out = [FAMILIES["StoppedBesideMoving"].make(ego_speed_kph=v, adjacent_speed_kph=w)
           for v, w in ((50, 20), (60, 30), (80, 40), (100, 60))]
    out += [FAMILIES["MotorcycleBesideCar"].make(ego_speed_kph=v, target_speed_kph=w)
            for v, w in ((50, 20), (70, 30), (90, 50))]
    out += [FAMILIES["MotorcycleBesideCar"].make(ego_speed_kph=60, target_speed_kph=0.0,
                                                 motorcycle_y_m=-0.5, lane=-1.0)]
    # Short range: a car cutting in 10 m ahead at 60 km/h, 20 km/h slower, and kin.
    out += [FAMILIES["CutIn"].make(name=f"CutIn_short_{v}kph_{w}kph", ego_speed_kph=v,
                                   cut_in_speed_kph=w, headway_s=round(10.0 / (v / 3.6), 2))
            for v, w in ((60, 40), (50, 30), (80, 60))]
    out += [FAMILIES["OvertakeCutIn"].make(ego_speed_kph=v, overtake_speed_kph=v + 20,
                                           brake_decel_mps2=5.0) for v in (60, 90)]
    out += [FAMILIES["CutOut"].make(ego_speed_kph=v, lead_gap_m=g)
            for v, g in ((40, 12.0), (60, 20.0), (100, 30.0))]
    # No threat: a lead pulling away, an overtaking car cutting in and driving on.
    out += [FAMILIES["LeadPullingAway"].make(ego_speed_kph=v, lead_speed_kph=v + 20.0)
            for v in (40, 60, 90)]
    out += [FAMILIES["OvertakeCutIn"].make(ego_speed_kph=v, overtake_speed_kph=v + 20)
            for v in (60, 90)]
    return out


def _early_start() -> list[Scenario]:
    """Runs that start far before the threat (TTC 8 s), so that early braking shows."""
    out = [FAMILIES["CCRs"].make(ego_speed_kph=v, start_ttc_s=8.0) for v in (30, 50, 70)]
    out += [FAMILIES["CCRm"].make(ego_speed_kph=100, target_speed_kph=70.0, start_ttc_s=8.0),
            FAMILIES["CCRm"].make(ego_speed_kph=80, start_ttc_s=8.0),
            FAMILIES["FMVSS127_stopped"].make(ego_speed_kph=80, start_ttc_s=8.0)]
    return out


#: The scenarios of ``make demo``'s quick benchmark: at least one of every failure the
#: full suite turns up, in a few minutes.
QUICK_SCENARIOS: tuple[str, ...] = (
    "CCRs_50kph_100pct", "CCRs_80kph_100pct", "CCRs_50kph_-50pct", "CCRs_70kph_-50pct",
    "CCRs_80kph_-75pct", "CCRm_60kph", "CCRm_70kph_-50pct", "CCRb_50kph_12m_6mps2",
    "CCRm_130kph_70kph_target", "CCRb_headway_100kph_1s_4mps2", "FMVSS127_stopped_100kph",
    "FMVSS127_braking_80kph_12m_0.5g", "CCRs_70kph_100pct_mu=0.5",
    "FMVSS127_stopped_100kph_mu=0.5", "CCRs_50kph_100pct_mu=0.3", "CutIn_short_60kph_40kph",
    "CutIn_80kph_50kph", "CutOut_80kph", "StoppedBesideMoving_60kph_30kph",
    "MotorcycleBesideCar_70kph_30kph", "OvertakeCutIn_90kph_110kph_5mps2",
    "CCRm_100kph_70kph_target_start_ttc_s=8", "CCRs_50kph_100pct_start_ttc_s=8",
    "FA_adjacent_stopped_80kph", "FA_parked_cars_80kph", "FA_abreast_60kph",
    "FA_roadside_posts_80kph", "FA_oncoming_50kph", "LeadPullingAway_60kph_80kph",
    "CutIn_60kph_faster_80kph", "FMVSS127_plate_80kph", "FA_gantry_100kph",
)


def _quick() -> list[Scenario]:
    lib = _library()
    return [lib[name] for name in QUICK_SCENARIOS]


_SUITES: dict[str, Callable[[], list[Scenario]]] = {
    "euroncap": _euroncap,
    "euroncap_2026": _euroncap_2026,
    "fmvss127": _fmvss127,
    "friction": _friction,
    "false_activation": _false_activation,
    "cut_in_out": _cut_in_out,
    "traffic": _traffic,
    "early_start": _early_start,
}
#: Every suite name, the one list (the CLI and the benchmark import it): the parts,
#: "default" (every part, each scenario once; "all" is the same) and "quick".
SUITE_NAMES = (*_SUITES, "default", "all", "quick")
#: The suites "default" (and "all") are made of, in order.
DEFAULT_PARTS: tuple[str, ...] = tuple(_SUITES)


def suite_parts(name: str) -> list[tuple[str, Scenario]]:
    """(part suite, Scenario) pairs of a suite, each scenario once (the first part that
    has it names it): "default" / "all" spread over their parts, others are one part."""
    if name not in SUITE_NAMES:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(SUITE_NAMES)}")
    parts = DEFAULT_PARTS if name in ("default", "all") else (name,)
    seen: set[str] = set()
    out = []
    for part in parts:
        for s in _suite_cached(part):
            if s.name not in seen:
                seen.add(s.name)
                out.append((part, s))
    return out


@cache
def _suite_cached(name: str) -> tuple[Scenario, ...]:
    if name in ("default", "all"):
        return tuple(s for _, s in suite_parts(name))
    if name == "quick":
        return tuple(_quick())
    return tuple(_SUITES[name]())


def suite(name: str) -> list[Scenario]:
    """The scenarios of a suite (``SUITE_NAMES``), each once."""
    if name not in SUITE_NAMES:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(SUITE_NAMES)}")
    return list(_suite_cached(name))


@cache
def _library() -> dict[str, Scenario]:
    return {s.name: s for part in DEFAULT_PARTS for s in _suite_cached(part)}


def scenario_names() -> list[str]:
    """Every library scenario's name (the specific ones, e.g. CCRs_50kph_100pct)."""
    return list(_library())


def family_names() -> list[str]:
    return list(FAMILIES)


def get_scenario(name: str, **params: Any) -> Scenario:
    """A scenario by family ("CCRs", with parameters), library name ("CCRs_50kph_100pct",
    optionally with parameters changed) or "random" (needs ``rng=Generator``)."""
    if name == "random":
        if "rng" not in params:
            raise ValueError("get_scenario('random') needs rng=numpy.random.Generator")
        rng = params.pop("rng")
        return random_scenario(rng, **params)
    if name in FAMILIES:
        return FAMILIES[name].make(**params)
    lib = _library()
    if name in lib:
        base = lib[name]
        if not params:
            return base
        return FAMILIES[base.family].make(**{**base.params_dict, **params})
    raise ValueError(
        f"unknown scenario {name!r}; valid names: families {', '.join(FAMILIES)}, 'random', "
        f"or a library scenario: {', '.join(lib)}"
    )


def scenarios_for(name: str, **params: Any) -> list[Scenario]:
    """All library scenarios of a family or suite whose parameters match ``params``.

    ``scenarios_for("CCRs", ego_speed_kph=50)`` gives the three overlaps at
    50 km/h. A family with parameters the library lacks (e.g. 52 km/h) gives
    one scenario built from them; a library name gives that scenario.
    """
    if name in SUITE_NAMES:
        pool = suite(name)
    elif name in FAMILIES:
        pool = [s for s in _suite_cached("all") if s.family == name]
    else:
        return [get_scenario(name, **params)]
    out = [s for s in pool
           if all(k in s.params_dict and s.params_dict[k] == float(v) for k, v in params.items())]
    if not out and name in FAMILIES:
        out = [FAMILIES[name].make(**params)]
    return out


def with_ego_speed(scenario: Scenario, ego_speed_kph: float) -> Scenario:
    """The same scenario at another ego speed; a library one is rebuilt (gaps follow the speed)."""
    if scenario.family in FAMILIES:
        return FAMILIES[scenario.family].make(
            **{**scenario.params_dict, "ego_speed_kph": ego_speed_kph})
    return replace(scenario, ego_speed_kph=ego_speed_kph)


# --------------------------------------------------------------------------- training distribution

#: Settings lists the training distribution draws from (see ``random_scenario``).
ACTUATOR_TAUS_S = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45)
DEAD_TIMES_S = (0.05, 0.1, 0.15, 0.2, 0.25)
NOISE_OFFSETS_DB = (-3.0, 0.0, 3.0, 6.0)

#: Families the training distribution draws from by default, equally likely.
RANDOM_FAMILIES: tuple[str, ...] = (
    "CCRs", "CCRm", "CCRb", "FMVSS127_stopped", "FMVSS127_slower", "FMVSS127_braking",
    "FA_adjacent_stopped", "FA_parked_cars", "FA_roadside_posts", "FA_oncoming", "FA_abreast",
    "CutIn", "CutOut",
)
#: Families not drawn by default (the traffic scenes and the FMVSS 127 plate and the
#: gantry, added for the benchmark): a training config names them to draw them.
EXTRA_RANDOM_FAMILIES: tuple[str, ...] = (
    "CCRb_headway", "StoppedBesideMoving", "MotorcycleBesideCar", "LeadPullingAway",
    "OvertakeCutIn", "FMVSS127_plate", "FA_gantry",
)
#: Every family ``random_scenario`` has a sampler for (all of ``FAMILIES``).
SAMPLED_FAMILIES: tuple[str, ...] = RANDOM_FAMILIES + EXTRA_RANDOM_FAMILIES


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _stopped_lead(family: str):
    def sample(rng: np.random.Generator, ttc: float, overlap: float) -> dict[str, float]:
        p = {"ego_speed_kph": _u(rng, 10.0, 100.0), "start_ttc_s": ttc}
        if family == "CCRs":
            p["overlap_pct"] = overlap
        return p
    return sample


def _slower_lead(family: str):
    def sample(rng: np.random.Generator, ttc: float, overlap: float) -> dict[str, float]:
        target = _u(rng, 10.0, 40.0)
        p = {"ego_speed_kph": _u(rng, target + 15.0, 100.0), "target_speed_kph": target,
             "start_ttc_s": ttc}
        if family == "CCRm":
            p["overlap_pct"] = overlap
        return p
    return sample


def _cut_in(rng: np.random.Generator, ttc: float, overlap: float) -> dict[str, float]:
    ego = _u(rng, 40.0, 100.0)
    return {"ego_speed_kph": ego, "cut_in_speed_kph": _u(rng, 0.5 * ego, 1.2 * ego),
            "headway_s": _u(rng, 0.8, 2.5), "lane_change_s": _u(rng, 1.5, 3.0),
            "brake_decel_mps2": float(rng.choice([0.0, _u(rng, 2.0, 6.0)])),
            "side": float(rng.choice([-1.0, 1.0]))}


def _stopped_beside_moving(rng: np.random.Generator, ttc: float,
                           overlap: float) -> dict[str, float]:
    ego = _u(rng, 30.0, 110.0)
    return {"ego_speed_kph": ego, "adjacent_speed_kph": _u(rng, 0.2 * ego, 0.8 * ego),
            "start_ttc_s": ttc, "alongside_ttc_s": _u(rng, 1.0, 3.0),
            "lane": float(rng.choice([-1.0, 1.0]))}


def _motorcycle_beside_car(rng: np.random.Generator, ttc: float,
                           overlap: float) -> dict[str, float]:
    ego = _u(rng, 40.0, 100.0)
    return {"ego_speed_kph": ego, "target_speed_kph": _u(rng, 0.0, 0.7 * ego),
            "start_ttc_s": ttc, "motorcycle_y_m": _u(rng, -0.8, 0.8),
            "lane": float(rng.choice([-1.0, 1.0]))}


def _lead_pulling_away(rng: np.random.Generator, ttc: float, overlap: float) -> dict[str, float]:
    ego = _u(rng, 30.0, 100.0)
    return {"ego_speed_kph": ego, "lead_speed_kph": ego + _u(rng, 5.0, 30.0),
            "gap_m": _u(rng, 8.0, 40.0), "duration_s": _u(rng, 6.0, 12.0)}


def _overtake_cut_in(rng: np.random.Generator, ttc: float, overlap: float) -> dict[str, float]:
    ego = _u(rng, 40.0, 100.0)
    return {"ego_speed_kph": ego, "overtake_speed_kph": ego + _u(rng, 10.0, 30.0),
            "headway_s": _u(rng, 0.6, 1.5), "lane_change_s": _u(rng, 1.5, 3.0),
            "brake_decel_mps2": float(rng.choice([0.0, _u(rng, 2.0, 6.0)])),
            "side": float(rng.choice([-1.0, 1.0]))}


def _stationary_object(rng: np.random.Generator, ttc: float, overlap: float) -> dict[str, float]:
    return {"ego_speed_kph": _u(rng, 30.0, 120.0), "start_ttc_s": _u(rng, 4.0, 7.0)}


#: Each family's parameter sampler: (rng, a drawn start TTC, a drawn overlap) -> params.
_SAMPLERS = {
    "CCRs": _stopped_lead("CCRs"),
    "FMVSS127_stopped": _stopped_lead("FMVSS127_stopped"),
    "CCRm": _slower_lead("CCRm"),
    "FMVSS127_slower": _slower_lead("FMVSS127_slower"),
    "CCRb": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 90.0), "gap_m": _u(rng, 12.0, 40.0),
        "decel_mps2": _u(rng, 2.0, 7.0), "brake_start_s": _u(rng, 0.5, 3.0)},
    "FMVSS127_braking": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 40.0, 100.0), "gap_m": _u(rng, 12.0, 40.0),
        "decel_g": _u(rng, 0.3, 0.5), "brake_start_s": _u(rng, 0.5, 3.0)},
    "FA_adjacent_stopped": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 100.0), "start_ttc_s": ttc,
        "lane": float(rng.choice([-1.0, 1.0]))},
    "FA_parked_cars": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 100.0), "start_ttc_s": ttc,
        "clearance_m": _u(rng, 4.0, 6.0)},
    "FA_roadside_posts": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 100.0), "spacing_m": _u(rng, 6.0, 15.0),
        "offset_m": _u(rng, 3.5, 6.0), "sides": float(rng.choice([1.0, 2.0])),
        "rcs_dbsm": _u(rng, -10.0, 5.0)},
    "FA_oncoming": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 100.0), "oncoming_speed_kph": _u(rng, 30.0, 100.0),
        "start_ttc_s": ttc},
    "FA_abreast": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 100.0), "gap_m": _u(rng, 25.0, 60.0),
        "adjacent_decel_mps2": _u(rng, 2.0, 7.0)},
    "CutIn": _cut_in,
    "CutOut": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 40.0, 100.0), "lead_gap_m": _u(rng, 15.0, 40.0),
        "stopped_ttc_s": _u(rng, 2.5, 4.0), "lane_change_s": _u(rng, 1.5, 2.5)},
    "CCRb_headway": lambda rng, ttc, overlap: {
        "ego_speed_kph": _u(rng, 30.0, 130.0), "headway_s": _u(rng, 0.8, 2.0),
        "decel_mps2": _u(rng, 2.0, 6.0), "brake_start_s": _u(rng, 0.5, 3.0),
        "overlap_pct": overlap},
    "StoppedBesideMoving": _stopped_beside_moving,
    "MotorcycleBesideCar": _motorcycle_beside_car,
    "LeadPullingAway": _lead_pulling_away,
    "OvertakeCutIn": _overtake_cut_in,
    "FMVSS127_plate": _stationary_object,
    "FA_gantry": _stationary_object,
}


def _sample_family_params(family: str, rng: np.random.Generator) -> dict[str, float]:
    """Protocol-like parameters with some spread around the test points (a start TTC
    and an overlap are drawn first for every family, so the stream is the same)."""
    ttc = _u(rng, 3.5, 6.0)
    overlap = float(rng.choice([-50.0, -75.0, 50.0, 75.0, 100.0, 100.0]))
    if family not in _SAMPLERS:
        raise ValueError(f"no sampler for family {family!r}")
    return _SAMPLERS[family](rng, ttc, overlap)


def random_scenario(rng: np.random.Generator, families: Iterable[str] | None = None,
                    fault_presets: Iterable[str] = (), fault_prob: float = 0.0) -> Scenario:
    """One draw of the training distribution (``families``, equally likely; default
    ``RANDOM_FAMILIES``, any of ``SAMPLED_FAMILIES``).

    Besides each family's own parameters: friction mu ~ U(0.3, 1.0), actuator
    lag tau in 0.15-0.45 s and dead time in 0.05-0.25 s (production cars
    0.05-0.5 s), the main objects' RCS ~ U(0, 20) dBsm (posts keep their own
    draw) and a radar noise figure offset of -3, 0, +3 or +6 dB. With
    ``fault_presets`` (names in ``radar.faults.FAULT_PRESETS``), the radar
    suffers one of them, equally likely, with probability ``fault_prob``.

    The actuator and noise settings are drawn from short lists (``ACTUATOR_TAUS_S``,
    ``DEAD_TIMES_S``, ``NOISE_OFFSETS_DB``) rather than intervals so the
    discretised actuators are cached and the environments of a batch share a
    few radar instances (one per noise level) for batched synthesis.
    """
    from radar.faults import fault_preset

    require_generator(rng)
    pool = tuple(RANDOM_FAMILIES if families is None else families)
    for f in pool:
        if f not in FAMILIES:
            raise ValueError(f"unknown scenario family {f!r}; valid: {', '.join(FAMILIES)}")
    if not pool:
        raise ValueError("random_scenario needs at least one family")
    presets = tuple(fault_presets)
    faults = [fault_preset(name) for name in presets]  # unknown names fail here
    fault_prob = require_range("random_scenario", "fault_prob", fault_prob, 0.0, 1.0)
    family = pool[int(rng.integers(len(pool)))]
    params = _sample_family_params(family, rng)
    if family not in ("FMVSS127_plate", "FA_gantry"):  # they keep their own RCS
        params.setdefault("rcs_dbsm", _u(rng, 0.0, 20.0))
    params.update(
        mu=_u(rng, 0.3, 1.0),
        actuator_tau_s=float(rng.choice(ACTUATOR_TAUS_S)),
        dead_time_s=float(rng.choice(DEAD_TIMES_S)),
        noise_figure_offset_db=float(rng.choice(NOISE_OFFSETS_DB)),
    )
    sc = FAMILIES[family].make(name=f"random:{family}", **params)
    if faults and rng.random() < fault_prob:
        i = int(rng.integers(len(faults)))
        sc = replace(sc, name=f"random:{family}:{presets[i]}", radar_faults=faults[i])
    return sc


__all__ = [
    "Scenario",
    "Family",
    "FAMILIES",
    "COMMON_DEFAULTS",
    "SUITE_NAMES",
    "RANDOM_FAMILIES",
    "EXTRA_RANDOM_FAMILIES",
    "SAMPLED_FAMILIES",
    "suite",
    "suite_parts",
    "DEFAULT_PARTS",
    "get_scenario",
    "scenarios_for",
    "scenario_names",
    "family_names",
    "random_scenario",
    "with_ego_speed",
    "load_scenarios",
    "dump_scenarios",
]

# The YAML loader and dumper live in env/scenario_io.py; re-exported here so that
# ``from env.scenarios import load_scenarios`` keeps working.
from env.scenario_io import dump_scenarios, load_scenarios  # noqa: E402
