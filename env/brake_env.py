"""RadarBrake-v0: a longitudinal braking environment that sees the world only by radar.

One step (``dt``, the radar cycle, default 50 ms):

1. the agents advance (env/traffic.py; cut-ins look at the ego's state),
2. the ego steps with the brake demand through its actuator (env/vehicle.py),
3. contact is checked on the ground truth (impact speed interpolated to the
   instant of contact inside the step),
4. the ego-frame Scene goes through the radar (synthesize + process), the
   detections through the Kalman tracker, and the tracks become the observation.

The observation (env/observation.py layout) holds only the ego's own speed and
deceleration and the K most threatening tracks; ground truth is in ``info``
(for the reward, the scoring and the oracle's runner; DESIGN.md's public API)
and never in the observation.

Reward, per step (``RewardConfig``; every term listed in ``info["reward_terms"]``).
The design closes the loopholes of a speed-per-step reward: a run can end only
in a priced outcome, and the truth used to price it never reaches the observation.

- ``speed``: + speed_weight * (v / v_start) * dt: a small reward for keeping speed
  (at most speed_weight per simulated second), which prices speed lost for nothing;
- ``decel``: - decel_weight * (decel / g)^2 * dt and ``jerk``: - jerk_weight *
  (jerk / jerk_scale)^2 * dt: comfort;
- ``early_brake``: - early_brake_weight * (decel / g) * dt on each cycle the ego
  brakes (decel >= early_brake_min_mps2) although coasting ``early_grace_s`` more
  and then braking fully would still keep ``early_margin_m`` to every object:
  braking before the last safe onset (computed from truth for the reward only,
  by the rollout of ``controller.oracle``) minus the grace. Once a brake
  application has been needed, its remaining cycles are not judged (the lag of
  a released brake would make the slowing ego look early). A scene with no
  threat is always "early", so this prices false activations too;
- ``collision``: - (collision_base + collision_per_kph * impact speed in km/h),
  once, at contact; with the defaults it outweighs every other term's worst case
  over an episode, so no collision ever pays;
- ``stop``: the outcome of a stop (at standstill, or at truncation still moving
  with a stopped object in the path ahead, so that never stopping is no way out):
  + stop_bonus for a gap in [stop_gap_min_m, stop_gap_max_m] to a stopped in-path
  object (a lead still braking to a stop counts with the gap it will leave once it
  stands); - too_close_per_m per metre under the minimum; - short_stop_per_m per
  metre beyond the maximum, capped at short_stop_cap (the cap also for a
  standstill with nothing to stop for);
- ``creep``: - creep_weight * dt per cycle moving slower than creep_speed_mps
  without a stopped object within stop_gap_max_m ahead: creeping is priced by
  the second.

Episodes terminate on contact, on standstill, or (``end_when_slower_than_lead``
scenarios, Euro NCAP CCRm) when the ego drops below the lead's speed; they are
truncated at the scenario's duration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np

from env.observation import (
    DEFAULT_K,
    IN_PATH_HALF_WIDTH_M,
    RANK_HORIZON_S,
    observation_bounds,
    threat_order,
    tracks_to_observation,
)
from env.radar_pool import RadarPool
from env.scenarios import (
    SUITE_NAMES,
    Scenario,
    get_scenario,
    random_scenario,
    suite,
    with_ego_speed,
)
from env.traffic import LeadTruth, Traffic
from env.vehicle import EgoVehicle, VehicleParams
from radar.base import RadarFrontEnd
from radar.constants import G_MPS2
from radar.detections import Detections
from radar.faults import RadarFaults
from radar.scene import Scene
from radar.tracking import KalmanTracker, TrackerConfig, Tracks
from radar.validation import require_int, require_range

__all__ = [
    "IN_PATH_HALF_WIDTH_M",
    "RANK_HORIZON_S",
    "RadarBrakeEnv",
    "RadarPool",
    "RewardConfig",
    "threat_order",
    "tracks_to_observation",
]

#: Below this speed the ego counts as stopped, m/s.
STOPPED_MPS = 1e-6
#: A lead slower than this counts as a stopped obstacle (the stop outcome), m/s.
STOPPED_LEAD_MPS = 0.5
#: A lead braking harder than this counts as stopping: the stop outcome prices the gap
#: it will leave once it stands, m/s^2.
STOPPING_LEAD_MPS2 = 0.5
_REWARD_TERMS = ("speed", "decel", "jerk", "early_brake", "collision", "stop", "creep")


# --------------------------------------------------------------------------- reward


@dataclass(frozen=True)
class RewardConfig:
    """Weights and thresholds of the reward terms (module docstring)."""

    speed_weight: float = 0.5
    decel_weight: float = 0.5
    jerk_weight: float = 0.05
    jerk_scale_mps3: float = 10.0
    early_brake_weight: float = 5.0
    early_brake_min_mps2: float = 0.3
    early_grace_s: float = 1.0
    early_margin_m: float = 0.5
    collision_base: float = 100.0
    collision_per_kph: float = 2.0
    stop_bonus: float = 10.0
    stop_gap_min_m: float = 0.5
    stop_gap_max_m: float = 3.0
    too_close_per_m: float = 10.0
    short_stop_per_m: float = 1.0
    short_stop_cap: float = 30.0
    creep_weight: float = 2.0
    creep_speed_mps: float = 2.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = require_range("RewardConfig", f.name, getattr(self, f.name), 0.0, 1e6)
            object.__setattr__(self, f.name, value)
        require_range("RewardConfig", "jerk_scale_mps3", self.jerk_scale_mps3, 0.0, 1e6,
                      lo_open=True)
        if self.stop_gap_max_m <= self.stop_gap_min_m:
            raise ValueError(
                f"RewardConfig.stop_gap_max_m ({self.stop_gap_max_m}) must exceed "
                f"stop_gap_min_m ({self.stop_gap_min_m})"
            )


# --------------------------------------------------------------------------- info values


def _same(a: Any, b: Any) -> bool:
    """Equality by value through dicts, sequences and arrays (NaN equals NaN)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and bool(
            np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)
    return bool(a == b)


class _ValueEquality:
    """Equality by the values of the instance's attributes.

    The info dict's Detections, Tracks and EgoVehicle are returned as these
    subclasses so two info dicts compare by value (gymnasium's determinism
    checks and users' reproducibility tests compare them with ``==``).
    """

    __hash__ = None  # type: ignore[assignment]

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and _same(vars(self), vars(other))


class InfoDetections(_ValueEquality, Detections):
    """Detections that compare equal by value."""


class InfoTracks(_ValueEquality, Tracks):
    """Tracks that compare equal by value."""


class EgoSnapshot(_ValueEquality, EgoVehicle):
    """A copy of the ego (actuator state included) that compares equal by value;
    ``clone()`` gives a plain EgoVehicle to roll out."""


def _as(cls: type, obj: object) -> Any:
    out = object.__new__(cls)
    out.__dict__.update(obj.__dict__)
    return out


# --------------------------------------------------------------------------- the env


ScenarioSpec = str | Scenario | Sequence[str | Scenario]


class RadarBrakeEnv(gym.Env):
    """Brake (or not) on what the radar and the tracker see.

    Keyword arguments:

    - ``scenario``: a family or library name (env/scenarios.py), a suite name
      ("euroncap", ...; one scenario drawn per reset), "random" (the training
      distribution, one draw per reset), a Scenario, or a sequence of these.
      ``reset(options={"scenario": ...})`` overrides it for one episode.
    - ``ego_speed_kph``: rebuild the scenario(s) at this ego speed.
    - ``radar``: a registered radar name ("fmcw_dbf", ...) or a RadarFrontEnd;
      ``radar_overrides``: config fields for a named radar; ``radar_faults``:
      a ``radar.RadarFaults`` the named radar suffers (a scenario's own
      ``radar_faults`` take precedence for its episodes).
    - ``dt``: the radar cycle and simulation step, s.
    - ``k_tracks``: track slots in the observation; ``tracker_config`` (default:
      ``TrackerConfig.for_radar`` with the radar's ``measurement_noise()``),
      ``reward_config``; ``random_families``: restrict "random" to these families.
    - ``with_reward``: False skips the reward (0, no terms), for runs that are
      scored otherwise, such as the benchmark's; nothing else changes.

    The step has a public two-phase form, so a batched environment can run
    many worlds up to their scenes, make one ``observe_batch`` call, and
    finish each step (like stable-baselines3's ``step_async`` / ``step_wait``):

    - ``advance_world(action) -> Scene``: the brake demand, traffic, ego and
      contact (``_simulate``), then the ego-frame scene the radar sees;
    - ``finish_step(detections) -> (obs, reward, terminated, truncated, info)``:
      the tracker, then the hooks ``_observe``, ``_is_terminated``,
      ``_is_truncated``, ``_reward_terms`` and ``_info``, each short and
      overridable (highway-env's ``AbstractEnv.step`` shape);
    - ``begin_reset(options) -> Scene`` and ``finish_reset(detections) -> (obs,
      info)`` likewise for ``reset`` (seed first with ``gymnasium.Env.reset``).

    ``step(a)`` is ``finish_step(radar.observe(advance_world(a), np_random))``.

    Action: Box(-1, 1, (1,)); brake demand = clip(a, 0, 1) * the car's nominal
    brake limit (``VehicleParams.nominal_brake_limit_mps2``, min(max_brake, 1 g),
    the same on every road); the road caps what is realised at mu g
    (env/vehicle.py), so an action tells the policy nothing about the road until
    it asks for more than the road gives. Non-finite actions raise ValueError.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: ScenarioSpec = "CCRs",
        ego_speed_kph: float | None = None,
        radar: str | RadarFrontEnd = "fmcw_dbf",
        dt: float = 0.05,
        render_mode: str | None = None,
        k_tracks: int = DEFAULT_K,
        radar_overrides: dict[str, Any] | None = None,
        tracker_config: TrackerConfig | None = None,
        reward_config: RewardConfig | None = None,
        random_families: Sequence[str] | None = None,
        radar_faults: RadarFaults | None = None,
        with_reward: bool = True,
    ) -> None:
        super().__init__()
        if not isinstance(with_reward, bool):
            raise ValueError(f"RadarBrakeEnv.with_reward must be True or False, "
                             f"got {with_reward!r}")
        #: False: the reward is 0 and ``info["reward_terms"]`` empty, its terms (one of
        #: them a truth rollout) not computed: for runs scored otherwise (the benchmark).
        self.with_reward = with_reward
        self.dt = require_range("RadarBrakeEnv", "dt", dt, 1e-3, 0.5)
        self.k_tracks = require_int("RadarBrakeEnv", "k_tracks", k_tracks, 1, 64)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"RadarBrakeEnv.render_mode must be None or one of "
                f"{self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.dt))}
        self.ego_speed_kph = (
            None if ego_speed_kph is None
            else require_range("RadarBrakeEnv", "ego_speed_kph", ego_speed_kph, 0.0, 200.0,
                               lo_open=True)
        )
        self.random_families = None if random_families is None else tuple(random_families)
        self._choices = self._resolve_many(scenario)
        self.reward_config = RewardConfig() if reward_config is None else reward_config
        if not isinstance(self.reward_config, RewardConfig):
            raise ValueError(f"reward_config must be a RewardConfig, got {reward_config!r}")
        #: The radars this env uses (shared between envs by BatchedRadarBrakeEnv).
        self.radar_pool = RadarPool(radar, radar_overrides, radar_faults)
        if tracker_config is None:  # the radar's own measurement noise
            tracker_config = TrackerConfig.for_radar(self.radar_pool.measurement_noise)
        self.tracker = KalmanTracker(dt=self.dt, config=tracker_config)
        low, high = observation_bounds(self.k_tracks)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._figure = None
        self._episode_ready = False

    # ----------------------------------------------------------------- scenarios

    def _resolve_one(self, spec: str | Scenario) -> Scenario | str:
        if isinstance(spec, Scenario):
            sc = spec
        elif spec == "random":
            get_scenario("random", rng=np.random.default_rng(0), families=self.random_families)
            return "random"
        elif isinstance(spec, str):
            params = {} if self.ego_speed_kph is None else {"ego_speed_kph": self.ego_speed_kph}
            return get_scenario(spec, **params)
        else:
            raise ValueError(f"scenario must be a name or a Scenario, got {spec!r}")
        return sc if self.ego_speed_kph is None else with_ego_speed(sc, self.ego_speed_kph)

    def _resolve_many(self, spec: ScenarioSpec) -> list[Scenario | str]:
        if isinstance(spec, str) and spec in SUITE_NAMES:
            pool = suite(spec)
            if self.ego_speed_kph is not None:
                pool = [with_ego_speed(s, self.ego_speed_kph) for s in pool]
            return list(pool)
        if isinstance(spec, str | Scenario):
            return [self._resolve_one(spec)]
        if isinstance(spec, Sequence) and len(spec) > 0:
            return [self._resolve_one(s) for s in spec]
        raise ValueError(f"scenario must be a name, a Scenario or a non-empty sequence: {spec!r}")

    def _draw_scenario(self, options: dict[str, Any] | None) -> Scenario:
        choice: Scenario | str
        if options and "scenario" in options:
            choice = self._resolve_one(options["scenario"])
        elif len(self._choices) == 1:
            choice = self._choices[0]
        else:
            choice = self._choices[int(self.np_random.integers(len(self._choices)))]
        if choice == "random":
            sc = random_scenario(self.np_random, self.random_families)
            return sc if self.ego_speed_kph is None else with_ego_speed(sc, self.ego_speed_kph)
        assert isinstance(choice, Scenario)
        return choice

    @property
    def scenario(self) -> Scenario:
        """The current episode's scenario."""
        return self._sc

    @property
    def elapsed_steps(self) -> int:
        """Steps taken in the current episode."""
        return self._steps

    @property
    def radar(self) -> RadarFrontEnd:
        """The radar used in the current episode."""
        return self._radar

    # ----------------------------------------------------------------- gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        scene = self.begin_reset(options)
        return self.finish_reset(self._radar.observe(scene, self.np_random))

    def step(self, action):
        scene = self.advance_world(action)
        return self.finish_step(self._radar.observe(scene, self.np_random))

    # ----------------------------------------------------------------- two-phase protocol

    def begin_reset(self, options: dict[str, Any] | None = None) -> Scene:
        """First half of ``reset`` (after seeding): draw the scenario, build the world,
        return the first scene for the radar."""
        sc = self._sc = self._draw_scenario(options)
        self._traffic = Traffic(sc.agents)
        params = VehicleParams(mu=sc.mu, actuator_tau_s=sc.actuator_tau_s,
                               dead_time_s=sc.dead_time_s, max_brake_mps2=sc.max_brake_mps2)
        self._ego = EgoVehicle(params, self.dt, sc.ego_speed_mps)
        self._brake_limit = params.nominal_brake_limit_mps2  # the demand range, not mu g
        self._radar = self.radar_pool.get(sc.noise_figure_offset_db, sc.radar_faults)
        self._radar.reset()
        self.tracker.reset()
        self._v_start = sc.ego_speed_mps
        self._steps = 0
        self._max_steps = max(1, math.ceil(sc.duration_s / self.dt - 1e-9))
        self._collision = False
        self._impact_kph = 0.0
        self._jerk = 0.0
        self._brake_justified = False
        self._lead = self._traffic.lead(0.0, self._v_start, sc.ego_length_m, sc.ego_width_m)
        self._episode_ready = True
        self._done = False
        return self._scene()

    def finish_reset(self, dets: Detections) -> tuple[np.ndarray, dict[str, Any]]:
        """Second half of ``reset``: the radar's detections of the first scene in,
        (obs, info) out."""
        tracks = self.tracker.update(dets)
        self._last = (dets, tracks)
        terms = dict.fromkeys(_REWARD_TERMS, 0.0) if self.with_reward else {}
        return self._observe(tracks), self._info(dets, tracks, terms)

    def advance_world(self, action) -> Scene:
        """First half of ``step``: apply ``action``, advance traffic and ego one ``dt``,
        check contact; return the scene for the radar."""
        if not self._episode_ready:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended; call reset()")
        self._simulate(self._brake_demand(action))
        return self._scene()

    def finish_step(self, dets: Detections):
        """Second half of ``step``: the radar's detections in; (obs, reward, terminated,
        truncated, info) out."""
        tracks = self.tracker.update(dets)
        self._last = (dets, tracks)
        obs = self._observe(tracks)
        terminated = self._is_terminated()
        truncated = not terminated and self._is_truncated()
        self._done = terminated or truncated
        terms = self._reward_terms() if self.with_reward else {}
        reward = float(sum(terms.values()))
        return obs, reward, terminated, truncated, self._info(dets, tracks, terms)

    # ----------------------------------------------------------------- step hooks

    def _brake_demand(self, action) -> float:
        """Brake demand (m/s^2) from an action: clip(a, 0, 1) x the nominal brake limit.

        A share of the car's nominal (dry-road) limit, never of the road's: a brake
        command asks for a deceleration, and the tyres deliver at most mu g of it.
        """
        if type(action) is np.ndarray and action.shape == (1,):
            a = float(action[0])
        else:
            arr = np.asarray(action, dtype=float)
            if arr.size != 1:
                raise ValueError(f"action must have shape (1,), got shape {arr.shape}")
            a = float(arr.reshape(-1)[0])
        if not math.isfinite(a):
            raise ValueError(f"action must be finite, got {a!r}")
        return min(max(a, 0.0), 1.0) * self._brake_limit

    def _simulate(self, demand_mps2: float) -> None:
        """Advance agents and ego one step; record contact, impact speed and jerk."""
        sc, ego, tr = self._sc, self._ego, self._traffic
        prev_lead, accel_before = self._lead, ego.accel_mps2
        tr.step(self.dt, ego.position_m, ego.speed_mps)
        ego.step(demand_mps2)
        self._steps += 1
        x, v = ego.position_m, ego.speed_mps
        self._lead = tr.lead(x, v, sc.ego_length_m, sc.ego_width_m)
        hit = tr.contacts(x, sc.ego_length_m, sc.ego_width_m)
        if hit:
            self._collision = True
            self._impact_kph = 3.6 * self._impact_speed(hit, prev_lead, x, v)
        self._jerk = (ego.accel_mps2 - accel_before) / self.dt

    def _observe(self, tracks: Tracks) -> np.ndarray:
        """The observation: the ego's own speed and deceleration and the K most
        threatening tracks (env/observation.py)."""
        return tracks_to_observation(tracks, self._ego.speed_mps, self._ego.decel_mps2,
                                     self.k_tracks,
                                     no_angle_bound_rad=self.radar.half_field_of_view_rad)

    def _is_terminated(self) -> bool:
        """Contact, standstill, or (CCRm) the ego slower than its lead."""
        sc, lead, v = self._sc, self._lead, self._ego.speed_mps
        slower = (sc.end_when_slower_than_lead and lead.present and lead.gap_m > 0.0
                  and v < lead.lead_speed_mps)
        return bool(self._collision or v <= STOPPED_MPS or slower)

    def _is_truncated(self) -> bool:
        """The scenario's duration is over."""
        return self.elapsed_steps >= self._max_steps

    def _reward_terms(self) -> dict[str, float]:
        """This step's reward terms (module docstring); the reward is their sum."""
        ego, cfg = self._ego, self.reward_config
        v = ego.speed_mps
        dt, decel_g = self.dt, ego.decel_mps2 / G_MPS2
        stopped_gap = self._stopped_gap()
        terms = dict.fromkeys(_REWARD_TERMS, 0.0)
        terms["speed"] = cfg.speed_weight * v / max(self._v_start, 0.1) * dt
        terms["decel"] = -cfg.decel_weight * decel_g * decel_g * dt
        terms["jerk"] = -cfg.jerk_weight * (self._jerk / cfg.jerk_scale_mps3) ** 2 * dt
        if self._collision:
            terms["collision"] = -(cfg.collision_base + cfg.collision_per_kph * self._impact_kph)
            return terms
        if ego.decel_mps2 < cfg.early_brake_min_mps2:
            self._brake_justified = False  # released: the next application is judged afresh
        elif v > STOPPED_MPS and not self._brake_justified:
            if self._brakes_early():
                terms["early_brake"] = -cfg.early_brake_weight * decel_g * dt
            else:
                self._brake_justified = True  # needed: the rest of this application too
        if v <= STOPPED_MPS or (self._done and math.isfinite(stopped_gap)):
            terms["stop"] = self._stop_outcome(stopped_gap)
        elif v < cfg.creep_speed_mps and not stopped_gap <= cfg.stop_gap_max_m:
            terms["creep"] = -cfg.creep_weight * dt
        return terms

    def _stopped_gap(self) -> float:
        """The gap to the in-path object the ego stops for (inf: none): a stopped lead's
        gap, or a braking lead's gap once it stands (gap + v^2 / (2 |a|), truth, for the
        reward only). Without the second, a stop behind a lead still braking to its own
        stop (FMVSS 127, CCRb) was priced as a standstill for nothing (-short_stop_cap)
        and the reward taught rolling on close behind a braking lead until it stood."""
        lead = self._lead
        if not lead.present:
            return math.inf
        v, a = lead.lead_speed_mps, lead.lead_accel_mps2
        if abs(v) < STOPPED_LEAD_MPS:
            return lead.gap_m
        if v > 0.0 and a < -STOPPING_LEAD_MPS2:
            return lead.gap_m + v * v / (2.0 * -a)
        return math.inf

    def _stop_outcome(self, gap_m: float) -> float:
        """The ``stop`` term for ending at ``gap_m`` from a stopped in-path object (inf: none)."""
        cfg = self.reward_config
        if gap_m < cfg.stop_gap_min_m:
            return -cfg.too_close_per_m * (cfg.stop_gap_min_m - gap_m)
        if gap_m <= cfg.stop_gap_max_m:
            return cfg.stop_bonus
        return -min(cfg.short_stop_cap, cfg.short_stop_per_m * (gap_m - cfg.stop_gap_max_m))

    def _brakes_early(self) -> bool:
        """Truth, for the reward only: would coasting ``early_grace_s`` more, then braking
        fully, still keep ``early_margin_m`` to every object? (The oracle's rollout.)"""
        from controller.oracle import GroundTruth, clearly_safe, rollout_min_gap

        cfg, sc = self.reward_config, self._sc
        truth = GroundTruth(self._ego, self._traffic, sc.ego_length_m, sc.ego_width_m)
        wait = max(1, round(cfg.early_grace_s / self.dt))
        if clearly_safe(truth, wait, cfg.early_margin_m):
            return True
        return rollout_min_gap(truth, wait) >= cfg.early_margin_m

    # ----------------------------------------------------------------- pieces

    def _scene(self) -> Scene:
        pool = self.radar_pool
        return self._traffic.scene(self._ego.position_m, self._ego.speed_mps,
                                   pool.max_range_m + 5.0, pool.fov_half_rad + 0.05)

    def _impact_speed(self, hit: list[int], prev: LeadTruth, x: float, v: float) -> float:
        """Relative speed at contact; for the previous lead, interpolated to the contact
        instant inside the step (its gap crossed zero during the step)."""
        tr = self._traffic
        j = prev.index if prev.index in hit else hit[0]
        closing = v - tr.vx[j]
        if j == prev.index and prev.gap_m > 0.0:
            gap_now = tr.x[j] - x
            frac = prev.gap_m / (prev.gap_m - gap_now) if gap_now < prev.gap_m else 1.0
            closing = prev.closing_speed_mps + frac * (closing - prev.closing_speed_mps)
        return math.hypot(closing, tr.vy[j])

    def _info(self, dets: Detections, tracks: Tracks, terms: dict[str, float]) -> dict[str, Any]:
        ego, lead = self._ego, self._lead
        return {
            "time_s": self._steps * self.dt,
            "scenario": self._sc.name,
            "brake_demand_mps2": float(ego.brake_demand_mps2),
            "truth": {
                "gap_m": lead.gap_m,
                "closing_speed_mps": lead.closing_speed_mps,
                "ttc_s": lead.ttc_s,
                "lead_speed_mps": lead.lead_speed_mps,
                "lead_accel_mps2": lead.lead_accel_mps2,
                "ego_speed_mps": float(ego.speed_mps),
                "ego_accel_mps2": float(ego.accel_mps2),
                "lead_present": lead.present,
            },
            "collision": self._collision,
            "impact_speed_kph": self._impact_kph,
            "ego_vehicle": ego.copy_as(EgoSnapshot),
            "detections": _as(InfoDetections, dets),
            "tracks": _as(InfoTracks, tracks),
            "threat_expected": self._sc.threat_expected,
            "reward_terms": terms,
        }

    # ----------------------------------------------------------------- render

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from env.render import birds_eye

        if self._figure is None:
            from matplotlib.figure import Figure

            self._figure = Figure(figsize=(8.0, 3.0), dpi=100)
        dets, tracks = self._last
        return birds_eye(self._figure, self._traffic, self._ego, self._sc, dets, tracks,
                         self.radar_pool.max_range_m, self._steps * self.dt)

    def close(self) -> None:
        self._figure = None
        super().close()
