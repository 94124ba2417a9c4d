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
(INTERFACES.md) and never in the observation.

Reward, per step (``RewardConfig``; every term listed in ``info["reward_terms"]``):

- ``speed``: + speed_weight * (v / v_start) * dt: a small reward for keeping speed
  (at most speed_weight per simulated second);
- ``decel``: - decel_weight * (decel / g)^2 * dt: comfort;
- ``jerk``: - jerk_weight * (jerk / jerk_scale)^2 * dt: comfort;
- ``false_brake``: - false_brake_weight * (decel / g) * dt while there is no threat
  (truth): no in-path object closing on the ego with a gap under
  closing speed * ``threat_ttc_s`` + ``threat_gap_m`` (the margin keeps the last
  metres of a stop behind an obstacle a threat): braking for nothing;
- ``collision``: - (collision_base + collision_per_kph * impact speed in km/h),
  once, at contact (-60 at 50 km/h);
- ``short_stop``: at standstill, - short_stop_per_m per metre of gap beyond
  ``short_stop_gap_m`` to a stopped in-path object, capped at short_stop_cap (the
  cap also when there is nothing to stop for).

With the defaults a run returns about +0.5..+5 when it drives through or stops
well (e.g. CCRs 50 km/h, full braking from TTC 2 s: +1.2; a false-activation
scene driven through: +3) and -15..-110 when it collides (-58 for CCRs at
50 km/h without braking).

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

import radar as _radar_pkg  # noqa: F401  (importing the package registers its radars)
from env.observation import (
    DEFAULT_K,
    EGO_DECEL,
    EGO_SPEED,
    EMPTY_RANGE_M,
    FIELD,
    N_EGO,
    N_TRACK_FIELDS,
    REQUIRED_DECEL_CAP_MPS2,
    TTC_CAP_S,
    closing_features,
    obs_size,
)
from env.scenarios import (
    SUITE_NAMES,
    Scenario,
    get_scenario,
    random_scenario,
    suite,
    with_ego_speed,
)
from env.traffic import G, LeadTruth, Traffic
from env.vehicle import EgoVehicle, VehicleParams
from radar.base import RadarFrontEnd
from radar.detections import Detections
from radar.registry import make_radar
from radar.scene import Scene
from radar.tracking import KalmanTracker, TrackerConfig, Tracks
from radar.validation import require_int, require_range

#: Lateral half-width of the ego's path for ranking tracks (half a lane), m.
IN_PATH_HALF_WIDTH_M = 1.75
#: How far ahead a track's lateral motion is extrapolated when ranking, s.
RANK_HORIZON_S = 2.0
#: Below this speed the ego counts as stopped, m/s.
STOPPED_MPS = 1e-6
#: A lead slower than this counts as a stopped obstacle (short-stop penalty), m/s.
STOPPED_LEAD_MPS = 0.5


# --------------------------------------------------------------------------- reward


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms (module docstring); per-episode returns are O(1-100)."""

    speed_weight: float = 0.5
    decel_weight: float = 0.5
    jerk_weight: float = 0.05
    jerk_scale_mps3: float = 10.0
    false_brake_weight: float = 5.0
    threat_ttc_s: float = 6.0
    threat_gap_m: float = 10.0
    collision_base: float = 10.0
    collision_per_kph: float = 1.0
    short_stop_gap_m: float = 5.0
    short_stop_per_m: float = 0.2
    short_stop_cap: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = require_range("RewardConfig", f.name, getattr(self, f.name), 0.0, 1e6)
            object.__setattr__(self, f.name, value)
        require_range("RewardConfig", "jerk_scale_mps3", self.jerk_scale_mps3, 0.0, 1e6,
                      lo_open=True)


# --------------------------------------------------------------------------- observation


#: Observation bounds: the ego's (speed, deceleration) and each track field's.
_EGO_BOUNDS = ((0.0, 100.0), (0.0, 30.0))
_TRACK_BOUNDS = {
    "present": (0.0, 1.0),
    "confirmed": (0.0, 1.0),
    "range": (0.0, EMPTY_RANGE_M),
    "range_rate": (-100.0, 100.0),
    "lateral_offset": (-50.0, 50.0),
    "lateral_speed": (-50.0, 50.0),
    "azimuth": (-math.pi, math.pi),
    "dtheta_dr": (-1.0, 1.0),
    "angle_valid": (0.0, 1.0),
    "ttc": (0.0, TTC_CAP_S),
    "required_decel": (0.0, REQUIRED_DECEL_CAP_MPS2),
}


def _bounds(k: int) -> tuple[np.ndarray, np.ndarray]:
    low = np.zeros(obs_size(k), np.float32)
    high = np.zeros(obs_size(k), np.float32)
    (low[EGO_SPEED], high[EGO_SPEED]), (low[EGO_DECEL], high[EGO_DECEL]) = _EGO_BOUNDS
    for name, (lo, hi) in _TRACK_BOUNDS.items():
        low[N_EGO + FIELD[name]::N_TRACK_FIELDS] = lo
        high[N_EGO + FIELD[name]::N_TRACK_FIELDS] = hi
    return low, high


def threat_order(tracks: Tracks) -> list[int]:
    """Track indices, most threatening first.

    In-path first (|y| within ``IN_PATH_HALF_WIDTH_M`` now or after
    ``RANK_HORIZON_S`` of lateral motion, capped at the TTC; a track without
    azimuth counts as in path, its side being unknown), then confirmed before
    tentative, then by time to collision (range / closing speed), then by range.
    """
    rng = tracks.range_m.tolist()
    rate = tracks.range_rate_mps.tolist()
    y = tracks.y.tolist()
    vy = tracks.vy.tolist()
    conf = tracks.confirmed.tolist()
    has_az = tracks.has_azimuth.tolist()
    keys = []
    for i in range(len(rng)):
        closing = -rate[i]
        ttc = rng[i] / closing if closing > 0.1 else math.inf
        if has_az[i]:
            y_ahead = y[i] + vy[i] * min(ttc, RANK_HORIZON_S)
            in_path = abs(y[i]) <= IN_PATH_HALF_WIDTH_M or abs(y_ahead) <= IN_PATH_HALF_WIDTH_M
        else:
            in_path = True
        keys.append((not in_path, not conf[i], ttc, rng[i], i))
    keys.sort()
    return [k[-1] for k in keys]


def tracks_to_observation(
    tracks: Tracks, ego_speed_mps: float, ego_decel_mps2: float, k: int = DEFAULT_K
) -> np.ndarray:
    """The observation vector (env/observation.py) from tracks and the ego's own sensors.

    Slots hold the K most threatening tracks (``threat_order``); a track
    without azimuth has its angle fields 0 and ``angle_valid`` 0. Values are
    clipped to the observation space's bounds.
    """
    values = [_clamp(ego_speed_mps, *_EGO_BOUNDS[0]), _clamp(ego_decel_mps2, *_EGO_BOUNDS[1])]
    order = threat_order(tracks)[:k] if len(tracks) else []
    if order:
        cols = (tracks.confirmed, tracks.range_m, tracks.range_rate_mps, tracks.y, tracks.vy,
                tracks.azimuth_rad, tracks.dtheta_dr, tracks.has_azimuth)
        conf, rng, rate, y, vy, az, dtdr, has_az = (c.tolist() for c in cols)
        (r_lo, r_hi), (rr_lo, rr_hi), (y_lo, y_hi), (vy_lo, vy_hi), (a_lo, a_hi), (d_lo, d_hi) = (
            _TRACK_BOUNDS[name] for name in ("range", "range_rate", "lateral_offset",
                                              "lateral_speed", "azimuth", "dtheta_dr"))
        for i in order:
            r, rr = _clamp(rng[i], r_lo, r_hi), _clamp(rate[i], rr_lo, rr_hi)
            if has_az[i]:
                values += (1.0, 1.0 if conf[i] else 0.0, r, rr, _clamp(y[i], y_lo, y_hi),
                           _clamp(vy[i], vy_lo, vy_hi), _clamp(az[i], a_lo, a_hi),
                           _clamp(dtdr[i], d_lo, d_hi), 1.0)
            else:
                values += (1.0, 1.0 if conf[i] else 0.0, r, rr, 0.0, 0.0, 0.0, 0.0, 0.0)
            values += closing_features(r, rr)
    values += _EMPTY_SLOT * (k - len(order))
    return np.array(values, dtype=np.float32)


def _clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else float(v)


_EMPTY_SLOT = [0.0] * N_TRACK_FIELDS
_EMPTY_SLOT[FIELD["range"]] = EMPTY_RANGE_M
_EMPTY_SLOT[FIELD["ttc"]] = TTC_CAP_S


_BOUNDS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _bounds_cached(k: int) -> tuple[np.ndarray, np.ndarray]:
    if k not in _BOUNDS:
        _BOUNDS[k] = _bounds(k)
    return _BOUNDS[k]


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


# --------------------------------------------------------------------------- radars


class RadarPool:
    """Radar instances by noise-figure offset, built on demand from a registered name.

    A scenario's ``noise_figure_offset_db`` is added to the radar's configured
    ``noise_figure_db``; environments that share a pool share the instances,
    which lets a batched environment synthesise all their scenes in one call.
    A pool made from an instance uses it as is (noise offsets are not applied).
    """

    def __init__(self, radar: str | RadarFrontEnd = "fmcw_dbf",
                 overrides: dict[str, Any] | None = None) -> None:
        self.overrides = dict(overrides or {})
        self._by_offset: dict[float, RadarFrontEnd] = {}
        if isinstance(radar, RadarFrontEnd):
            self.name = type(radar).__name__
            self._fixed: RadarFrontEnd | None = radar
            base = radar
        elif isinstance(radar, str):
            self.name = radar
            self._fixed = None
            base = make_radar(radar, **self.overrides)
            self._by_offset[0.0] = base
        else:
            raise ValueError(f"radar must be a registered name or a RadarFrontEnd, got {radar!r}")
        cfg = getattr(base, "config", None)
        self.base_noise_figure_db = getattr(cfg, "noise_figure_db", None)
        self.max_range_m = float(getattr(cfg, "max_range_m", EMPTY_RANGE_M))
        fov = getattr(cfg, "fov_half_angle_deg", None)
        self.fov_half_rad = math.radians(float(fov)) if fov is not None else math.pi / 2
        #: True when the radar keeps state across cycles (it overrides ``reset``).
        self.stateful = type(base).reset is not RadarFrontEnd.reset

    def get(self, noise_figure_offset_db: float = 0.0) -> RadarFrontEnd:
        if self._fixed is not None:
            return self._fixed
        key = float(noise_figure_offset_db)
        if key not in self._by_offset:
            if self.base_noise_figure_db is None:
                raise ValueError(
                    f"radar {self.name!r} has no config.noise_figure_db, so the scenario's "
                    f"noise_figure_offset_db = {key:g} cannot be applied"
                )
            self._by_offset[key] = make_radar(
                self.name, **{**self.overrides, "noise_figure_db": self.base_noise_figure_db + key}
            )
        return self._by_offset[key]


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
      ``radar_overrides``: config fields for a named radar.
    - ``dt``: the radar cycle and simulation step, s.
    - ``k_tracks``: track slots in the observation; ``tracker_config``,
      ``reward_config``; ``random_families``: restrict "random" to these families.

    Action: Box(-1, 1, (1,)); brake demand = clip(a, 0, 1) * the ego's brake
    limit (min(max_brake, mu g)). Non-finite actions raise ValueError.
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
    ) -> None:
        super().__init__()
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
        self._pool = RadarPool(radar, radar_overrides)
        self.tracker = KalmanTracker(dt=self.dt, config=tracker_config)
        low, high = _bounds_cached(self.k_tracks)
        self.observation_space = gym.spaces.Box(low.copy(), high.copy(), dtype=np.float32)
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
    def radar(self) -> RadarFrontEnd:
        """The radar used in the current episode."""
        return self._radar

    # ----------------------------------------------------------------- gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        scene = self._begin_reset(options)
        dets = self._radar.observe(scene, self.np_random)
        return self._end_reset(dets)

    def step(self, action):
        scene = self._begin_step(action)
        dets = self._radar.observe(scene, self.np_random)
        return self._end_step(dets)

    # The step is split around the radar so a batched environment can call
    # observe_batch once for many environments (BatchedRadarBrakeEnv).

    def _begin_reset(self, options: dict[str, Any] | None) -> Scene:
        sc = self._sc = self._draw_scenario(options)
        self._traffic = Traffic(sc.agents)
        params = VehicleParams(mu=sc.mu, actuator_tau_s=sc.actuator_tau_s,
                               dead_time_s=sc.dead_time_s, max_brake_mps2=sc.max_brake_mps2)
        self._ego = EgoVehicle(params, self.dt, sc.ego_speed_mps)
        self._brake_limit = params.brake_limit_mps2
        self._radar = self._pool.get(sc.noise_figure_offset_db)
        self._radar.reset()
        self.tracker.reset()
        self._v_start = sc.ego_speed_mps
        self._steps = 0
        self._max_steps = max(1, math.ceil(sc.duration_s / self.dt - 1e-9))
        self._collision = False
        self._impact_kph = 0.0
        self._lead = self._traffic.lead(0.0, self._v_start, sc.ego_length_m, sc.ego_width_m)
        self._episode_ready = True
        self._done = False
        return self._scene()

    def _end_reset(self, dets: Detections):
        tracks = self.tracker.update(dets)
        self._last = (dets, tracks)
        terms = dict.fromkeys(("speed", "decel", "jerk", "false_brake", "collision",
                               "short_stop"), 0.0)
        return self._observation(tracks), self._info(dets, tracks, terms)

    def _begin_step(self, action) -> Scene:
        if not self._episode_ready:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended; call reset()")
        a = np.asarray(action, dtype=float)
        if a.size != 1:
            raise ValueError(f"action must have shape (1,), got shape {a.shape}")
        a = float(a.reshape(-1)[0])
        if not math.isfinite(a):
            raise ValueError(f"action must be finite, got {a!r}")
        demand = min(max(a, 0.0), 1.0) * self._brake_limit
        sc, ego, tr = self._sc, self._ego, self._traffic
        prev_lead, accel_before = self._lead, ego.accel_mps2
        tr.step(self.dt, ego.position_m, ego.speed_mps)
        ego.step(demand)
        self._steps += 1
        x, v = ego.position_m, ego.speed_mps
        self._lead = tr.lead(x, v, sc.ego_length_m, sc.ego_width_m)
        hit = tr.contacts(x, sc.ego_length_m, sc.ego_width_m)
        if hit:
            self._collision = True
            self._impact_kph = 3.6 * self._impact_speed(hit, prev_lead, x, v)
        self._jerk = (ego.accel_mps2 - accel_before) / self.dt
        return self._scene()

    def _end_step(self, dets: Detections):
        sc, ego, lead, cfg = self._sc, self._ego, self._lead, self.reward_config
        tracks = self.tracker.update(dets)
        self._last = (dets, tracks)
        v = ego.speed_mps
        stopped = v <= STOPPED_MPS
        slower = (sc.end_when_slower_than_lead and lead.present and lead.gap_m > 0.0
                  and v < lead.lead_speed_mps)
        terminated = bool(self._collision or stopped or slower)
        truncated = bool(not terminated and self._steps >= self._max_steps)
        self._done = terminated or truncated

        dt, decel_g = self.dt, ego.decel_mps2 / G
        closing = lead.closing_speed_mps
        threat = lead.present and closing > 0.0 and (
            lead.gap_m < closing * cfg.threat_ttc_s + cfg.threat_gap_m)
        terms = {
            "speed": cfg.speed_weight * v / max(self._v_start, 0.1) * dt,
            "decel": -cfg.decel_weight * decel_g * decel_g * dt,
            "jerk": -cfg.jerk_weight * (self._jerk / cfg.jerk_scale_mps3) ** 2 * dt,
            "false_brake": 0.0 if threat else -cfg.false_brake_weight * decel_g * dt,
            "collision": -(cfg.collision_base + cfg.collision_per_kph * self._impact_kph)
            if self._collision else 0.0,
            "short_stop": 0.0,
        }
        if stopped and not self._collision:
            gap = lead.gap_m if lead.present and abs(lead.lead_speed_mps) < STOPPED_LEAD_MPS \
                else math.inf
            excess = max(gap - cfg.short_stop_gap_m, 0.0)
            terms["short_stop"] = -min(cfg.short_stop_cap, cfg.short_stop_per_m * excess)
        reward = float(sum(terms.values()))
        return (self._observation(tracks), reward, terminated, truncated,
                self._info(dets, tracks, terms))

    # ----------------------------------------------------------------- pieces

    def _scene(self) -> Scene:
        return self._traffic.scene(self._ego.position_m, self._ego.speed_mps,
                                   self._pool.max_range_m + 5.0, self._pool.fov_half_rad + 0.05)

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

    def _observation(self, tracks: Tracks) -> np.ndarray:
        return tracks_to_observation(tracks, self._ego.speed_mps, self._ego.decel_mps2,
                                     self.k_tracks)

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
            "ego_vehicle": _as(EgoSnapshot, ego.clone()),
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
                         self._pool.max_range_m, self._steps * self.dt)

    def close(self) -> None:
        self._figure = None
        super().close()
