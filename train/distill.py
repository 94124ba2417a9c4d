"""Privileged-teacher distillation (DAgger): a planner on truth teaches a radar-only student.

Why not the oracle itself. The oracle brakes fully at the last safe cycle,
and its timing depends on the road's friction, which no deployable controller
is told and which cannot be seen before the car brakes. A student imitating
it (the previous shipped policy) met, for the same radar picture, "brake now"
on slippery training roads and "not yet" on dry ones; the regression averaged
the two into braking 1.5 s early, and, since the car's own deceleration in the
observation stood in for the teacher's latch, it then held full braking to
standstill, 20-35 m short of a stopped car.

``ComfortTeacher`` is a teacher the student can follow: its onset is blind to
the road (decided on a dry-road twin of the ego braking at
``teacher_onset_fraction`` of the nominal limit), and once engaged its demand
is the smallest constant deceleration that keeps ``teacher_target_gap_m``,
found by bisection over exact rollouts of the real ego and traffic, so the
stop ends in the 0.5-3 m window and the braking grows only where the road
gives less. The teacher reads the truth that ``controller.oracle.WorldMirror``
rebuilds beside the env, as ``train.benchmark.run_episode`` gives it to the
oracle; the student (an SB3 ``ActorCriticPolicy``, the network the "learned"
controller loads) sees only observations, stacked over ``frame_lags`` cycles
(``controller.learned.FrameStack``) so that a braking lead and the car's own
response show.

DAgger (Ross et al. 2011): in iteration i the env is driven, cycle by cycle,
by the teacher with probability beta_i = beta0 * beta_decay^i and by the
student otherwise (iteration 0 with beta 1 is behaviour cloning); every
visited input is labelled with the teacher's action; the student is fitted
(mean action, weighted MSE) on everything collected so far. The input
statistics are those of the aggregated data, stored like VecNormalize's, so
the result is a plain-weights policy directory (``controller.policy_io``,
with ``frame_lags`` in the metadata) that ``LearnedController.load`` reads.

Training scenarios are draws of ``env.scenarios.random_scenario`` over the
config's ``train_families`` (both overlap sides, friction 0.3-1.0, actuator
and noise spread, and with ``fault_prob`` one of the ``fault_presets`` radar
faults); ``held_out_families`` are checked to be disjoint from them and are
recorded in the metadata for separate reporting. TensorBoard scalars go to
``<out>/tb``; a tqdm bar counts episodes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.base import decel_to_action
from controller.capability import BrakeResponseEstimate
from controller.oracle import (
    GroundTruth,
    OracleConfig,
    clearly_safe,
    rollout_gap,
    rollout_min_gap,
)
from env.vehicle import EgoVehicle, VehicleCapability
from radar.validation import require_int, require_range
from train.config_io import check_family_names, load_yaml_dataclass

CONFIG_FILE = Path(__file__).parent / "configs" / "dagger.yaml"


@dataclass(frozen=True)
class DistillConfig:
    """A distillation run (``train/configs/dagger.yaml``); unknown keys are errors."""

    algo: str = "dagger"
    seed: int = 0
    iterations: int = 4
    episodes_per_iteration: int = 200
    beta0: float = 1.0
    beta_decay: float = 0.5
    teacher_target_gap_m: float = 1.5
    teacher_onset_fraction: float = 0.5
    teacher_headroom_mps2: float = 0.2
    teacher_probe_fraction: float = 0.0
    teacher_probe_onset_fraction: float = 0.12
    teacher_early_onset_fraction: float = 0.0
    capability_input: bool = False
    confirmed_tracks_only: bool = False
    radar: str = "fmcw_dbf"
    train_families: tuple[str, ...] = ()
    fault_presets: tuple[str, ...] = ()
    fault_prob: float = 0.0
    held_out_families: tuple[str, ...] = ()
    frame_lags: tuple[int, ...] = (0,)
    action_feedback: bool = False
    net_arch: tuple[int, ...] = (64, 64)
    epochs: int = 8
    batch_size: int = 256
    learning_rate: float = 1e-3
    brake_weight: float = 3.0
    clip_obs: float = 10.0
    episode_seeds: bool = False
    collect_workers: int = 1

    def __post_init__(self) -> None:
        if self.algo != "dagger":
            raise ValueError(f"DistillConfig.algo must be 'dagger', got {self.algo!r}")
        require_int("DistillConfig", "seed", self.seed, 0, 2**32 - 1)
        require_int("DistillConfig", "iterations", self.iterations, 1, 100)
        require_int("DistillConfig", "episodes_per_iteration", self.episodes_per_iteration, 1,
                    100_000)
        require_range("DistillConfig", "beta0", self.beta0, 0.0, 1.0)
        require_range("DistillConfig", "beta_decay", self.beta_decay, 0.0, 1.0)
        require_range("DistillConfig", "teacher_target_gap_m", self.teacher_target_gap_m,
                      0.0, 20.0)
        require_range("DistillConfig", "teacher_onset_fraction", self.teacher_onset_fraction,
                      0.05, 1.0)
        require_range("DistillConfig", "teacher_headroom_mps2", self.teacher_headroom_mps2,
                      0.0, 5.0)
        require_range("DistillConfig", "teacher_probe_fraction", self.teacher_probe_fraction,
                      0.0, 1.0)
        require_range("DistillConfig", "teacher_probe_onset_fraction",
                      self.teacher_probe_onset_fraction, 0.01, 1.0)
        require_range("DistillConfig", "teacher_early_onset_fraction",
                      self.teacher_early_onset_fraction, 0.0, 1.0)
        for name in ("action_feedback", "capability_input", "confirmed_tracks_only",
                     "episode_seeds"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"DistillConfig.{name} must be true or false, "
                                 f"got {getattr(self, name)!r}")
        if self.teacher_probe_fraction > 0.0 and not self.capability_input:
            raise ValueError("DistillConfig.teacher_probe_fraction > 0 needs capability_input: "
                             "a probe teaches nothing to a student that cannot read its result")
        require_range("DistillConfig", "fault_prob", self.fault_prob, 0.0, 1.0)
        require_int("DistillConfig", "collect_workers", self.collect_workers, 1, 64)
        if self.collect_workers > 1 and not self.episode_seeds:
            raise ValueError("DistillConfig.collect_workers > 1 needs episode_seeds: true (the "
                             "sequential stream shares one generator across episodes)")
        require_int("DistillConfig", "epochs", self.epochs, 1, 1000)
        require_int("DistillConfig", "batch_size", self.batch_size, 1, 1_000_000)
        require_range("DistillConfig", "learning_rate", self.learning_rate, 0.0, 1.0,
                      lo_open=True)
        require_range("DistillConfig", "brake_weight", self.brake_weight, 0.0, 1000.0,
                      lo_open=True)
        require_range("DistillConfig", "clip_obs", self.clip_obs, 0.0, 1e6, lo_open=True)
        for name in ("train_families", "held_out_families", "fault_presets", "frame_lags",
                     "net_arch"):
            value = getattr(self, name)
            if isinstance(value, str) or not isinstance(value, Sequence):
                raise ValueError(f"DistillConfig.{name} must be a list, got {value!r}")
            object.__setattr__(self, name, tuple(value))
        self._check_names()
        for n in self.net_arch:
            require_int("DistillConfig", "net_arch", n, 1, 4096)
        from controller.learned import FrameStack

        try:
            FrameStack(self.frame_lags)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"DistillConfig.frame_lags: {exc}") from None

    def _check_names(self) -> None:
        check_family_names("DistillConfig", self.train_families, self.held_out_families,
                           self.fault_presets)

    def beta(self, iteration: int) -> float:
        """The probability that the teacher drives in ``iteration`` (0-based)."""
        return self.beta0 * self.beta_decay ** iteration


def load_distill_config(path: str | Path | None = None, **overrides: Any) -> DistillConfig:
    """The YAML config (default ``train/configs/dagger.yaml``) with non-None overrides."""
    return load_yaml_dataclass(DistillConfig, Path(path) if path is not None else CONFIG_FILE,
                               "distillation config", overrides)


# --------------------------------------------------------------------------- the teacher


def nominal_twin(ego: EgoVehicle, share: float = 1.0,
                 limit_mps2: float | None = None) -> EgoVehicle:
    """The ego on a dry road, its brake capped at ``share`` of ``limit_mps2`` (default its
    nominal limit), at its position and speed with the brake released: what the car's
    designer could predict without knowing the road, or knowing only the limit the car's
    own braking has shown (``controller.capability.BrakeResponseEstimate``)."""
    nominal = (VehicleCapability.nominal(ego.params).max_decel_mps2 if limit_mps2 is None
               else float(limit_mps2))
    params = dataclasses.replace(ego.params, mu=1.0, max_brake_mps2=share * nominal)
    twin = EgoVehicle(params, ego.dt, ego.speed_mps)
    twin.position_m = ego.position_m
    return twin


class ComfortTeacher:
    """A planner on truth that a radar-only student can imitate (module docstring).

    - **Onset, blind to the road:** it engages once holding ``onset_fraction`` of
      the car's *nominal* (dry) limit, from the next cycle, would no longer keep
      ``target_gap_m`` to every object, judged on a dry-road twin of the ego.
      The road's friction is never used to decide *when* to brake, since the
      student cannot see it before it brakes.
    - **Braking, on the real road:** while engaged, its demand is the smallest
      constant deceleration (bisection over rollouts of the real ego, lag, dead
      time and friction included) that keeps ``target_gap_m``, plus
      ``headroom_mps2``, as a fraction of the nominal limit, as the env maps an
      action (1 when even full braking falls short; on a slippery road a demand
      above mu g saturates, and reaches the road's limit sooner). The demand
      follows the threat, so a stop ends ``target_gap_m`` behind a stopped
      object, not wherever an early full brake happens to end.
    - **An earlier onset on what the radar shows** (``early_onset_fraction`` > 0):
      it also engages once the dry-road twin, braking at that (smaller) share from
      the next cycle, would come closer than ``target_gap_m`` to an object in the
      path *now*, each object taken to keep its current speed. That is what a
      radar picture (range and range rate) tells; the exact rollout above also
      knows a lead's scripted future braking, which no radar shows before it
      begins, and a student taught an early onset on it meets "brake" and "not
      yet" for the same picture. With 0.3 (snow's mu g) the onset is early enough
      for snow on stopped and slower objects; the 0.5 rule still covers the rest.
    - **Release** as the oracle's latch: nothing in the path closes and
      coasting ``coast_horizon_s`` is safe.
    - **With the car's own estimate of the road** (``act_with_truth(truth,
      estimate)``, a ``BrakeResponseEstimate`` fed with what the student sees and
      commands): the onset is judged on a twin whose limit is the estimate, so
      once the car's braking has shown a slippery road the teacher brakes
      earlier, as the student can. With ``probe_fraction`` > 0, while the
      estimate is not yet measured, a light probe brake (that fraction of the
      nominal limit) starts once stopping the closing on the in-path object
      ``target_gap_m`` short of it would take ``probe_onset_fraction`` of the
      nominal limit (closing^2 / (2 (gap - target)), the observation's
      ``required_decel``; a closed form, cheap enough for every cycle):
      prefill/partial braking, ending once the estimate is measured. Since the
      env maps an action to a share of the nominal limit, a probe shows the road
      only where the road gives less than the probe asks (its demand saturates);
      a light probe on a wet road shows nothing, and the estimate is measured
      only once the real braking saturates.

    Reads ground truth: a teacher, never a deployable controller.
    """

    def __init__(self, target_gap_m: float = 1.5, onset_fraction: float = 0.6,
                 headroom_mps2: float = 0.2, bisection_steps: int = 6,
                 oracle: OracleConfig | None = None, probe_fraction: float = 0.0,
                 probe_onset_fraction: float = 0.12, early_onset_fraction: float = 0.0
                 ) -> None:
        self.target_gap_m = require_range("ComfortTeacher", "target_gap_m", target_gap_m,
                                          0.0, 20.0)
        self.onset_fraction = require_range("ComfortTeacher", "onset_fraction",
                                            onset_fraction, 0.05, 1.0)
        self.headroom_mps2 = require_range("ComfortTeacher", "headroom_mps2", headroom_mps2,
                                           0.0, 5.0)
        self.bisection_steps = require_int("ComfortTeacher", "bisection_steps",
                                           bisection_steps, 1, 20)
        self.oracle = OracleConfig() if oracle is None else oracle
        self.probe_fraction = require_range("ComfortTeacher", "probe_fraction", probe_fraction,
                                            0.0, 1.0)
        self.probe_onset_fraction = require_range("ComfortTeacher", "probe_onset_fraction",
                                                  probe_onset_fraction, 0.01, 1.0)
        self.early_onset_fraction = require_range("ComfortTeacher", "early_onset_fraction",
                                                  early_onset_fraction, 0.0, 1.0)
        self.engaged = False

    def reset(self) -> None:
        self.engaged = False

    def _needed(self, truth: GroundTruth) -> float:
        """The smallest held demand (m/s^2) keeping the target gap; inf if full falls short."""
        ego = truth.ego
        limit = float(ego.params.nominal_brake_limit_mps2)  # full demand; the road caps it
        horizon = self.oracle.max_rollout_s
        now = truth.gap_m()
        need = min(self.target_gap_m, now) if math.isfinite(now) else self.target_gap_m
        if rollout_gap(truth, limit, 0, horizon_s=horizon) < need:
            return math.inf
        lo, hi = 0.0, limit
        for _ in range(self.bisection_steps):
            mid = 0.5 * (lo + hi)
            if rollout_gap(truth, mid, 0, horizon_s=horizon) >= need:
                hi = mid
            else:
                lo = mid
        return hi

    def _onset(self, truth: GroundTruth, share: float, limit_mps2: float | None = None
               ) -> bool:
        """Whether the dry-road twin, braking at ``share`` of ``limit_mps2`` (default the
        nominal limit) from the next cycle, would come closer than the target gap."""
        twin = nominal_twin(truth.ego, share, limit_mps2)
        dry = GroundTruth(twin, truth.traffic, truth.ego_length_m, truth.ego_width_m)
        if clearly_safe(dry, 1, self.target_gap_m):
            return False
        now = truth.gap_m()
        need = min(self.target_gap_m, now) if math.isfinite(now) else self.target_gap_m
        limit = float(twin.params.brake_limit_mps2)
        return rollout_gap(truth, limit, 1, ego=twin, horizon_s=self.oracle.max_rollout_s) < need

    def _visible_onset(self, truth: GroundTruth, share: float) -> bool:
        """Whether the dry-road twin, braking at ``share`` of the nominal limit from the
        next cycle, would come closer than the target gap to an object in the path now,
        every object keeping its current speed (class docstring)."""
        twin = nominal_twin(truth.ego, share)
        dry = GroundTruth(twin, truth.traffic, truth.ego_length_m, truth.ego_width_m)
        if clearly_safe(dry, 1, self.target_gap_m):
            return False
        tr, width, front = truth.traffic, truth.ego_width_m, twin.position_m
        ahead = [(tr.x[i], tr.vx[i]) for i in tr.may_overlap(width)
                 if tr.overlaps_laterally(i, width) and tr.x[i] > front]
        if not ahead:
            return False
        now = truth.gap_m()
        need = min(self.target_gap_m, now) if math.isfinite(now) else self.target_gap_m
        limit = float(twin.params.brake_limit_mps2)
        dt = float(twin.dt)
        for k in range(int(math.ceil(self.oracle.max_rollout_s / dt))):
            twin.step(limit if k >= 1 else 0.0)
            t = (k + 1) * dt
            if min(x + max(vx, 0.0) * t for x, vx in ahead) - twin.position_m < need:
                return True
            if twin.speed_mps <= 0.0:
                break
        return False

    def _probe_due(self, truth: GroundTruth) -> bool:
        """Whether stopping the closing on the in-path object ``target_gap_m`` short of it
        takes ``probe_onset_fraction`` of the nominal limit or more."""
        e = truth.ego
        lead = truth.traffic.lead(e.position_m, e.speed_mps, truth.ego_length_m,
                                  truth.ego_width_m)
        closing = lead.closing_speed_mps
        if not lead.present or closing <= 0.0 or not math.isfinite(lead.gap_m):
            return False
        room = max(lead.gap_m - self.target_gap_m, 0.5)
        nominal = VehicleCapability.nominal(e.params).max_decel_mps2
        return closing * closing / (2.0 * room) >= self.probe_onset_fraction * nominal

    def act_with_truth(self, truth: GroundTruth, estimate: BrakeResponseEstimate | None = None
                       ) -> np.ndarray:
        """The teacher's action in this state of the world (a brake fraction in [0, 1]);
        ``estimate`` is the car's own estimate of its brake limit (class docstring)."""
        ego, cfg = truth.ego, self.oracle
        limit = float(ego.params.nominal_brake_limit_mps2)  # an action of 1, as the env maps it
        if ego.speed_mps <= 0.0:
            self.engaged = False
        elif self.engaged and not truth.closing() and rollout_min_gap(
                truth, 0, cfg.coast_horizon_s, brake=False) >= min(self.target_gap_m,
                                                                   truth.gap_m()):
            self.engaged = False
        known = None if estimate is None else estimate.limit_mps2
        if not self.engaged and ego.speed_mps > 0.0 and (
                self._onset(truth, self.onset_fraction, known)
                or (self.early_onset_fraction > 0.0
                    and self._visible_onset(truth, self.early_onset_fraction))):
            self.engaged = True
        if not self.engaged:
            if (self.probe_fraction > 0.0 and estimate is not None and not estimate.measured
                    and ego.speed_mps > 0.0 and self._probe_due(truth)):
                return np.array([self.probe_fraction], np.float32)
            return decel_to_action(0.0, limit)
        needed = self._needed(truth)
        demand = limit if not math.isfinite(needed) else min(needed + self.headroom_mps2, limit)
        return decel_to_action(demand, limit)


# --------------------------------------------------------------------------- the student


@dataclass
class Student:
    """An SB3 ActorCriticPolicy with what ``policy_io.policy_record`` reads of a model."""

    policy: Any
    policy_kwargs: dict[str, Any]
    observation_space: Any  # of the stacked input
    action_space: Any
    frames: Any = None  # controller.learned.FrameStack
    action_feedback: bool = False  # each frame ends with the previous brake share
    capability_input: bool = False  # the input ends with the brake-capability features
    confirmed_only: bool = False  # the frames hold confirmed tracks only
    use_sde: bool = False
    obs_mean: np.ndarray = field(default_factory=lambda: np.zeros(0))
    obs_var: np.ndarray = field(default_factory=lambda: np.ones(0))
    clip_obs: float = 10.0
    epsilon: float = 1e-8

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """VecNormalize's observation transform with the frozen statistics."""
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                       -self.clip_obs, self.clip_obs).astype(np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (the policy's mean, clipped to [-1, 1]) on a policy
        input (the stacked frames)."""
        import torch

        with torch.no_grad():
            x = torch.as_tensor(self.normalise(obs)[None])
            mean = self.policy.get_distribution(x).distribution.mean
        return np.clip(mean.numpy()[0], -1.0, 1.0).astype(np.float32)


def make_student(config: DistillConfig, observation_space: Any, action_space: Any) -> Student:
    """A fresh student network for an env ``observation_space`` (stacked by the config's
    ``frame_lags``), seeded by the config."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    from controller.learned import FrameStack

    torch.manual_seed(config.seed)
    frames = FrameStack(config.frame_lags)
    space = frames.space(observation_space, config.action_feedback, config.capability_input)
    kwargs = {"net_arch": list(config.net_arch), "log_std_init": -0.5}
    policy = ActorCriticPolicy(space, action_space, lambda _: 0.0, **kwargs)
    n = int(np.prod(space.shape))
    return Student(policy, kwargs, space, action_space, frames=frames,
                   action_feedback=config.action_feedback,
                   capability_input=config.capability_input,
                   confirmed_only=config.confirmed_tracks_only,
                   obs_mean=np.zeros(n), obs_var=np.ones(n), clip_obs=config.clip_obs)


def fit_student(student: Student, obs: np.ndarray, target: np.ndarray, config: DistillConfig,
                rng: np.random.Generator) -> float:
    """Refit the statistics to ``obs`` and train the mean action towards ``target``;
    returns the last epoch's mean loss. Braking labels weigh ``brake_weight``."""
    import torch

    student.obs_mean = obs.mean(axis=0).astype(np.float64)
    student.obs_var = obs.var(axis=0).astype(np.float64)
    x = torch.as_tensor(student.normalise(obs))
    y = torch.as_tensor(target.reshape(-1, 1).astype(np.float32))
    w = torch.where(y > 0.0, config.brake_weight, 1.0)
    opt = torch.optim.Adam(student.policy.parameters(), lr=config.learning_rate)
    loss_value = math.nan
    for _ in range(config.epochs):
        order = torch.as_tensor(rng.permutation(len(x)))
        total, count = 0.0, 0
        for start in range(0, len(x), config.batch_size):
            idx = order[start:start + config.batch_size]
            mean = student.policy.get_distribution(x[idx]).distribution.mean
            loss = (w[idx] * (mean - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
            count += len(idx)
        loss_value = total / count
    return loss_value


# --------------------------------------------------------------------------- collection


def collect_episode(scenario: Any, seed: int, teacher: ComfortTeacher, student: Student | None,
                    beta: float, rng: np.random.Generator, radar: str = "fmcw_dbf",
                    frame_lags: Sequence[int] = (0,), action_feedback: bool = False,
                    capability_input: bool = False, confirmed_only: bool = False
                    ) -> dict[str, Any]:
    """One episode driven per cycle by the teacher (probability ``beta``) or the student;
    returns the policy inputs (the observation stacked by ``frame_lags``, the
    student's own when there is one; with ``action_feedback`` each frame ends with the
    brake share applied the cycle before; with ``capability_input`` the input ends with
    ``controller.learned.CAPABILITY_FEATURES`` of a ``BrakeResponseEstimate`` fed with the
    observations and the applied actions, which the teacher also reads; with
    ``confirmed_only`` the frames hold confirmed tracks only), the teacher's labels and
    the outcome."""
    from controller.learned import (
        FrameStack,
        capability_features,
        confirmed_tracks,
        policy_frame,
    )
    from controller.oracle import WorldMirror
    from env.brake_env import RadarBrakeEnv

    lags = student.frames.lags if student is not None else tuple(frame_lags)
    feedback = student.action_feedback if student is not None else action_feedback
    with_capability = student.capability_input if student is not None else capability_input
    confirmed_only = student.confirmed_only if student is not None else confirmed_only
    env = RadarBrakeEnv(scenario=scenario, radar=radar)
    obs, info = env.reset(seed=seed)
    mirror = WorldMirror(scenario, env.dt)
    truth = mirror.reset(info)
    teacher.reset()
    frames = FrameStack(lags)
    estimate = BrakeResponseEstimate(scenario.capability, env.dt) if with_capability else None
    xs, ys = [], []
    done = False
    applied = 0.0
    while not done:
        seen = confirmed_tracks(obs) if confirmed_only else obs
        x = frames.push(policy_frame(seen, applied, feedback))
        if estimate is not None:
            x = np.concatenate([x, capability_features(estimate, obs)])
        label = teacher.act_with_truth(truth, estimate)
        xs.append(x)
        ys.append(float(label[0]))
        use_teacher = student is None or rng.random() < beta
        action = label if use_teacher else student.act(x)
        applied = float(action[0])
        if estimate is not None:
            estimate.commanded(applied)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if not done:
            truth = mirror.step(info)
    env.close()
    return {"obs": np.asarray(xs, np.float32), "label": np.asarray(ys, np.float32),
            "collision": bool(info["collision"]), "steps": len(xs),
            "impact_speed_kph": float(info["impact_speed_kph"]),
            "final_gap_m": float(info["truth"]["gap_m"]),
            "final_speed_mps": float(info["truth"]["ego_speed_mps"])}


# --------------------------------------------------------------------------- workers

#: A collecting process's teacher, student and config (``_start_collector``).
_COLLECTOR: dict[str, Any] = {}


def make_teacher(config: DistillConfig) -> ComfortTeacher:
    """The config's teacher."""
    return ComfortTeacher(config.teacher_target_gap_m, config.teacher_onset_fraction,
                          config.teacher_headroom_mps2,
                          probe_fraction=config.teacher_probe_fraction,
                          probe_onset_fraction=config.teacher_probe_onset_fraction,
                          early_onset_fraction=config.teacher_early_onset_fraction)


def _start_collector(config: DistillConfig, student: Student | None = None) -> None:
    """Set up a process that collects episodes (a pool worker, or this process with its
    own student)."""
    import gymnasium as gym
    import torch

    from env.observation import observation_bounds

    torch.set_num_threads(1)
    if student is None:
        low, high = observation_bounds()
        student = make_student(config, gym.spaces.Box(low, high, dtype=np.float32),
                               gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32))
    _COLLECTOR.update(config=config, student=student, teacher=make_teacher(config),
                      version=None)


def _collect_task(task: tuple[Any, ...]) -> dict[str, Any]:
    """One episode of an iteration: (scenario, env seed, the episode's generator or its
    seed, beta, student version, student weights or None for the teacher alone)."""
    scenario, seed, rng, beta, version, weights = task
    cfg, student = _COLLECTOR["config"], None
    if weights is not None:
        student = _COLLECTOR["student"]
        if _COLLECTOR["version"] != version:
            student.policy.load_state_dict(weights["policy"])
            student.obs_mean, student.obs_var = weights["mean"], weights["var"]
            _COLLECTOR["version"] = version
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    return collect_episode(scenario, seed, _COLLECTOR["teacher"], student, beta,
                           rng, cfg.radar, cfg.frame_lags,
                           cfg.action_feedback, cfg.capability_input,
                           cfg.confirmed_tracks_only)


def _student_weights(student: Student) -> dict[str, Any]:
    return {"policy": {k: v.detach().clone() for k, v in student.policy.state_dict().items()},
            "mean": student.obs_mean.copy(), "var": student.obs_var.copy()}


# --------------------------------------------------------------------------- the run


def _episodes(config: DistillConfig, rng: np.random.Generator, beta: float, iteration: int,
              weights: dict[str, Any] | None, pool: Any) -> Any:
    """An iteration's episodes, in order. With ``episode_seeds`` every episode draws its
    scenario, env seed and generator from ``rng`` up front (so the pool may run them in
    any order); without, one after the other, each episode's student/teacher draws
    continuing ``rng`` (the stream of the runs before ``episode_seeds`` existed)."""
    from env.scenarios import random_scenario

    def draw() -> tuple[Any, int]:
        sc = random_scenario(rng, config.train_families, config.fault_presets,
                             config.fault_prob)
        return sc, int(rng.integers(2**31))

    if not config.episode_seeds:
        for _ in range(config.episodes_per_iteration):
            sc, seed = draw()
            yield _collect_task((sc, seed, rng, beta, iteration, weights))
        return
    tasks = [(*draw(), int(rng.integers(2**63)), beta, iteration, weights)
             for _ in range(config.episodes_per_iteration)]
    yield from (pool.imap(_collect_task, tasks, chunksize=1) if pool is not None
                else map(_collect_task, tasks))


def _collector_pool(config: DistillConfig, student: Student) -> Any:
    """A spawn pool of ``collect_workers`` processes, or None (collect in this process,
    with ``student`` itself). Every episode brings its own seeds and the student's
    weights, so the episodes, and the run, are the same for any number of workers."""
    import multiprocessing as mp
    import os

    from train.benchmark import _ONE_THREAD, spawn_safe_main

    if config.collect_workers == 1 or not spawn_safe_main():
        _start_collector(config, student)
        return None
    os.environ.update(_ONE_THREAD)
    return mp.get_context("spawn").Pool(config.collect_workers, initializer=_start_collector,
                                         initargs=(config,))


def distill(config: DistillConfig, out_dir: str | Path, *, progress_bar: bool = True,
            command: str | None = None) -> Path:
    """Run DAgger and write the student as a plain-weights policy to ``out_dir``;
    returns the metadata path."""
    import gymnasium as gym
    import torch
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    from controller.learned import (
        ACTION_FEEDBACK_KEY,
        CAPABILITY_INPUT_KEY,
        CONFIRMED_ONLY_KEY,
        FRAME_LAGS_KEY,
    )
    from env.observation import observation_bounds
    from train.policy_export import save_policy_dir
    from train.train import git_revision, versions

    torch.set_num_threads(1)
    start = time.perf_counter()
    revision = git_revision()  # the code that runs, before anyone edits it
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(config.seed)
    low, high = observation_bounds()
    obs_space = gym.spaces.Box(low, high, dtype=np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    student = make_student(config, obs_space, act_space)
    writer = SummaryWriter(str(out / "tb"))
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    history = []
    episode = 0
    bar = tqdm(total=config.iterations * config.episodes_per_iteration, unit="episode",
               disable=not progress_bar)
    pool = _collector_pool(config, student)
    try:
        for it in range(config.iterations):
            beta = config.beta(it)
            collisions, steps = 0, 0
            weights = None if it == 0 else _student_weights(student)
            for ep in _episodes(config, rng, beta, it, weights, pool):
                xs.append(ep["obs"])
                ys.append(ep["label"])
                collisions += ep["collision"]
                steps += ep["steps"]
                episode += 1
                bar.update(1)
            obs_all, lab_all = np.concatenate(xs), np.concatenate(ys)
            loss = fit_student(student, obs_all, lab_all, config, rng)
            row = {"iteration": it, "beta": beta, "samples": int(len(obs_all)),
                   "steps": steps, "collision_rate": collisions / config.episodes_per_iteration,
                   "brake_label_rate": float(np.mean(lab_all > 0)), "loss": loss}
            history.append(row)
            for key in ("beta", "collision_rate", "brake_label_rate", "loss"):
                writer.add_scalar(f"dagger/{key}", row[key], episode)
            writer.add_scalar("dagger/samples", row["samples"], episode)
            bar.set_postfix(it=it, loss=f"{loss:.3f}", coll=row["collision_rate"])
    finally:
        if pool is not None:
            pool.terminate()
        bar.close()
        writer.close()
    stats = {
        "norm_obs": True, "norm_reward": False, "clip_obs": config.clip_obs,
        "clip_reward": 10.0, "gamma": 0.99, "epsilon": student.epsilon,
        "obs_rms": {"mean": student.obs_mean.tolist(), "var": student.obs_var.tolist(),
                    "count": float(sum(len(x) for x in xs))},
        "ret_rms": {"mean": [0.0], "var": [1.0], "count": 0.0},
    }
    metadata = {
        "command": command or " ".join(sys.argv),
        "git_revision": revision,
        "versions": versions(),
        "machine": f"{platform.machine()}",
        "seed": config.seed,
        "episodes": episode,
        "samples": int(sum(len(x) for x in xs)),
        "training_distribution": {"families": list(config.train_families),
                                  "radar": config.radar, "mu": [0.3, 1.0],
                                  "fault_presets": list(config.fault_presets),
                                  "fault_prob": config.fault_prob},
        "held_out_families": list(config.held_out_families),
        FRAME_LAGS_KEY: list(config.frame_lags),
        ACTION_FEEDBACK_KEY: config.action_feedback,
        CAPABILITY_INPUT_KEY: config.capability_input,
        CONFIRMED_ONLY_KEY: config.confirmed_tracks_only,
        "config": json.loads(json.dumps(dataclasses.asdict(config))),
        "history": history,
        "wall_time_s": round(time.perf_counter() - start, 1),
    }
    return save_policy_dir(out, student, stats, "ppo", metadata)


def run(args: Any) -> int:
    """``radarbrake train --algo dagger``: distil into ``--out`` (default runs/dagger)."""
    from train.cli import UsageError, prepare_out_dir

    if args.resume is not None:
        raise UsageError("--resume is for ppo/sac runs; a dagger run is short: start it again")
    if args.n_envs is not None or args.timesteps is not None:
        raise UsageError("--algo dagger has no --n-envs/--timesteps: set episodes_per_iteration "
                         "and iterations in its YAML config")
    out = Path(args.out or "runs/dagger")
    config = load_distill_config(args.config, seed=args.seed)
    prepare_out_dir(out)
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise UsageError(f"--out {out} is not empty; pass --force to overwrite")
    command = "radarbrake " + " ".join(getattr(args, "argv", sys.argv[1:]))
    path = distill(config, out, progress_bar=not args.no_progress, command=command)
    print(f"wrote {out / 'policy.pt'}, {out / 'vecnormalize.json'} and {path}")
    return 0
