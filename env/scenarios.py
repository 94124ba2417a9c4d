"""Scenario specs, the test-protocol library and the randomised training distribution.

A ``Scenario`` is a frozen, validated description of one run: the ego's speed,
the agents (env/traffic.py, road frame, ego front bumper at x = 0 at t = 0),
road friction, the run's length, the radar noise and actuator settings, and
whether a collision threat is expected (ground truth, for scoring false
activations). Library scenarios are made by *families* (``CCRs``, ``CCRm``, ...)
from a few parameters, and remember both, so ``get_scenario(name, **params)``
can rebuild one with any parameter changed.

Protocol facts (../shared/REFERENCES.md): Euro NCAP CCRs/CCRm runs start at
TTC 4 s; CCRb starts with both cars at 50 km/h and a 12 or 40 m gap; FMVSS 127
stopped, slower and braking leads; the false-activation scenes are where
braking is wrong (``threat_expected`` False).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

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
    car,
    kph_to_mps,
    oncoming_car,
    parked_car,
    post_row,
    require_agents,
)
from env.vehicle import VehicleCapability, VehicleParams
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


def dump_scenarios(scenarios: Iterable[Scenario]) -> str:
    """YAML text of full specs (``load_scenarios`` reads it back to equal Scenarios)."""
    docs = [s.to_dict() for s in scenarios]
    return yaml.safe_dump({"scenarios": docs}, sort_keys=False)


def load_scenarios(source: str | Path) -> list[Scenario]:
    """Scenarios from a YAML file or YAML text.

    The document is a list, or a mapping with a ``scenarios`` list, or one
    scenario mapping. Each entry is a full spec, ``{family, params}``,
    ``{name}`` of a library scenario, or ``{suite: name}`` for a whole suite.
    """
    if isinstance(source, Path) or (
        isinstance(source, str) and "\n" not in source and source.endswith((".yaml", ".yml"))
    ):
        text = Path(source).read_text()
    else:
        text = str(source)
    doc = yaml.safe_load(text)
    if isinstance(doc, Mapping) and "scenarios" in doc:
        doc = doc["scenarios"]
    entries = doc if isinstance(doc, list) else [doc]
    out: list[Scenario] = []
    for i, entry in enumerate(entries):
        if isinstance(entry, Mapping) and set(entry) == {"suite"}:
            out.extend(suite(entry["suite"]))
            continue
        try:
            out.append(Scenario.from_dict(entry))
        except ValueError as exc:
            raise ValueError(f"scenarios[{i}]: {exc}") from None
    return out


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
        parts = [self.name] + [f"{_g(p[k])}{unit}" for k, unit in self.name_keys]
        named = {k for k, _ in self.name_keys}
        defaults = {**COMMON_DEFAULTS, **self.defaults}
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
    lead = car(p["gap_m"], 0.0, p["ego_speed_kph"],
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
                "overlap_pct": (-100.0, 100.0), "start_ttc_s": (1.0, 20.0)}),
        Family("CCRb", _build_braking_lead,
               {"ego_speed_kph": 50.0, "gap_m": 12.0, "decel_mps2": 6.0, "brake_start_s": 1.0,
                "ramp_s": 0.5, **_CAR},
               (("ego_speed_kph", "kph"), ("gap_m", "m"), ("decel_mps2", "mps2")),
               "Euro NCAP car-to-car rear, braking target: both at 50 km/h, the target "
               "brakes after 1 s (ramped over 0.5 s; the protocol allows 1 s).",
               {"ego_speed_kph": (5.0, 150.0), "gap_m": (2.0, 200.0),
                "decel_mps2": (0.5, 12.0), "brake_start_s": (0.0, 30.0)}),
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


def _euroncap() -> list[Scenario]:
    out = [FAMILIES["CCRs"].make(ego_speed_kph=v, overlap_pct=ov)
           for v in range(10, 85, 5) for ov in (50, 75, 100)]
    out += [FAMILIES["CCRm"].make(ego_speed_kph=v) for v in range(30, 85, 5)]
    out += [FAMILIES["CCRb"].make(gap_m=g, decel_mps2=d) for g in (12, 40) for d in (2, 6)]
    return out


def _fmvss127() -> list[Scenario]:
    out = [FAMILIES["FMVSS127_stopped"].make(ego_speed_kph=v) for v in range(10, 110, 10)]
    out += [FAMILIES["FMVSS127_slower"].make(ego_speed_kph=v) for v in range(40, 110, 10)]
    out += [FAMILIES["FMVSS127_braking"].make(ego_speed_kph=v, gap_m=g, decel_g=a)
            for v in (50, 80) for g in (12, 40) for a in (0.3, 0.5)]
    return out


def _false_activation() -> list[Scenario]:
    return [
        FAMILIES["FA_adjacent_stopped"].make(ego_speed_kph=50),
        FAMILIES["FA_adjacent_stopped"].make(ego_speed_kph=80),
        FAMILIES["FA_parked_cars"].make(ego_speed_kph=80),
        FAMILIES["FA_roadside_posts"].make(ego_speed_kph=80),
        FAMILIES["FA_oncoming"].make(ego_speed_kph=50),
        FAMILIES["FA_abreast"].make(ego_speed_kph=60),
        FAMILIES["CutIn"].make(name="CutIn_60kph_faster_80kph", ego_speed_kph=60,
                               cut_in_speed_kph=80, headway_s=1.0),
    ]


def _cut_in_out() -> list[Scenario]:
    return [
        FAMILIES["CutIn"].make(ego_speed_kph=80, cut_in_speed_kph=50),
        FAMILIES["CutIn"].make(name="CutIn_70kph_70kph_brake_4mps2", ego_speed_kph=70,
                               cut_in_speed_kph=70, headway_s=1.2, brake_decel_mps2=4.0),
        FAMILIES["CutOut"].make(ego_speed_kph=80),
        FAMILIES["CutOut"].make(name="CutOut_50kph", ego_speed_kph=50, lead_gap_m=15.0),
    ]


_SUITES: dict[str, Callable[[], list[Scenario]]] = {
    "euroncap": _euroncap,
    "fmvss127": _fmvss127,
    "false_activation": _false_activation,
    "cut_in_out": _cut_in_out,
}
SUITE_NAMES = (*_SUITES, "all")


@cache
def _suite_cached(name: str) -> tuple[Scenario, ...]:
    if name == "all":
        return tuple(s for n in _SUITES for s in _suite_cached(n))
    return tuple(_SUITES[name]())


def suite(name: str) -> list[Scenario]:
    """The scenarios of a suite: "euroncap", "fmvss127", "false_activation", "cut_in_out", "all"."""
    if name not in SUITE_NAMES:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(SUITE_NAMES)}")
    return list(_suite_cached(name))


@cache
def _library() -> dict[str, Scenario]:
    return {s.name: s for s in _suite_cached("all")}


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

#: Families the training distribution draws from, equally likely.
RANDOM_FAMILIES: tuple[str, ...] = tuple(FAMILIES)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _sample_family_params(family: str, rng: np.random.Generator) -> dict[str, float]:
    """Protocol-like parameters with some spread around the test points."""
    ttc = _u(rng, 3.5, 6.0)
    overlap = float(rng.choice([-50.0, -75.0, 50.0, 75.0, 100.0, 100.0]))
    if family in ("CCRs", "FMVSS127_stopped"):
        p = {"ego_speed_kph": _u(rng, 10.0, 100.0), "start_ttc_s": ttc}
        if family == "CCRs":
            p["overlap_pct"] = overlap
        return p
    if family in ("CCRm", "FMVSS127_slower"):
        target = _u(rng, 10.0, 40.0)
        p = {"ego_speed_kph": _u(rng, target + 15.0, 100.0), "target_speed_kph": target,
             "start_ttc_s": ttc}
        if family == "CCRm":
            p["overlap_pct"] = overlap
        return p
    if family == "CCRb":
        return {"ego_speed_kph": _u(rng, 30.0, 90.0), "gap_m": _u(rng, 12.0, 40.0),
                "decel_mps2": _u(rng, 2.0, 7.0), "brake_start_s": _u(rng, 0.5, 3.0)}
    if family == "FMVSS127_braking":
        return {"ego_speed_kph": _u(rng, 40.0, 100.0), "gap_m": _u(rng, 12.0, 40.0),
                "decel_g": _u(rng, 0.3, 0.5), "brake_start_s": _u(rng, 0.5, 3.0)}
    if family == "FA_adjacent_stopped":
        return {"ego_speed_kph": _u(rng, 30.0, 100.0), "start_ttc_s": ttc,
                "lane": float(rng.choice([-1.0, 1.0]))}
    if family == "FA_parked_cars":
        return {"ego_speed_kph": _u(rng, 30.0, 100.0), "start_ttc_s": ttc,
                "clearance_m": _u(rng, 4.0, 6.0)}
    if family == "FA_roadside_posts":
        return {"ego_speed_kph": _u(rng, 30.0, 100.0), "spacing_m": _u(rng, 6.0, 15.0),
                "offset_m": _u(rng, 3.5, 6.0), "sides": float(rng.choice([1.0, 2.0])),
                "rcs_dbsm": _u(rng, -10.0, 5.0)}
    if family == "FA_oncoming":
        return {"ego_speed_kph": _u(rng, 30.0, 100.0), "oncoming_speed_kph": _u(rng, 30.0, 100.0),
                "start_ttc_s": ttc}
    if family == "FA_abreast":
        return {"ego_speed_kph": _u(rng, 30.0, 100.0), "gap_m": _u(rng, 25.0, 60.0),
                "adjacent_decel_mps2": _u(rng, 2.0, 7.0)}
    if family == "CutIn":
        ego = _u(rng, 40.0, 100.0)
        return {"ego_speed_kph": ego, "cut_in_speed_kph": _u(rng, 0.5 * ego, 1.2 * ego),
                "headway_s": _u(rng, 0.8, 2.5), "lane_change_s": _u(rng, 1.5, 3.0),
                "brake_decel_mps2": float(rng.choice([0.0, _u(rng, 2.0, 6.0)])),
                "side": float(rng.choice([-1.0, 1.0]))}
    if family == "CutOut":
        return {"ego_speed_kph": _u(rng, 40.0, 100.0), "lead_gap_m": _u(rng, 15.0, 40.0),
                "stopped_ttc_s": _u(rng, 2.5, 4.0), "lane_change_s": _u(rng, 1.5, 2.5)}
    raise ValueError(f"no sampler for family {family!r}")


def random_scenario(rng: np.random.Generator, families: Iterable[str] | None = None) -> Scenario:
    """One draw of the training distribution (all families, equally likely).

    Besides each family's own parameters: friction mu ~ U(0.3, 1.0), actuator
    lag tau in 0.15-0.45 s and dead time in 0.05-0.25 s (production cars
    0.05-0.5 s), the main objects' RCS ~ U(0, 20) dBsm (posts keep their own
    draw) and a radar noise figure offset of -3, 0, +3 or +6 dB.

    The actuator and noise settings are drawn from short lists (``ACTUATOR_TAUS_S``,
    ``DEAD_TIMES_S``, ``NOISE_OFFSETS_DB``) rather than intervals so the
    discretised actuators are cached and the environments of a batch share a
    few radar instances (one per noise level) for batched synthesis.
    """
    require_generator(rng)
    pool = tuple(RANDOM_FAMILIES if families is None else families)
    for f in pool:
        if f not in FAMILIES:
            raise ValueError(f"unknown scenario family {f!r}; valid: {', '.join(FAMILIES)}")
    if not pool:
        raise ValueError("random_scenario needs at least one family")
    family = pool[int(rng.integers(len(pool)))]
    params = _sample_family_params(family, rng)
    params.setdefault("rcs_dbsm", _u(rng, 0.0, 20.0))
    params.update(
        mu=_u(rng, 0.3, 1.0),
        actuator_tau_s=float(rng.choice(ACTUATOR_TAUS_S)),
        dead_time_s=float(rng.choice(DEAD_TIMES_S)),
        noise_figure_offset_db=float(rng.choice(NOISE_OFFSETS_DB)),
    )
    return FAMILIES[family].make(name=f"random:{family}", **params)


__all__ = [
    "Scenario",
    "Family",
    "FAMILIES",
    "COMMON_DEFAULTS",
    "SUITE_NAMES",
    "RANDOM_FAMILIES",
    "suite",
    "get_scenario",
    "scenarios_for",
    "scenario_names",
    "family_names",
    "random_scenario",
    "with_ego_speed",
    "load_scenarios",
    "dump_scenarios",
]
