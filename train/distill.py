"""Privileged-teacher distillation (DAgger): the true oracle teaches a radar-only student.

The teacher is the ground-truth limit of ``controller.oracle`` with a lead: it
brakes fully once waiting ``1 + teacher_lead_s / dt`` more cycles would cost
``teacher_margin_m`` of gap to any object (the oracle waits one cycle). The
student sees noisy radar tracks and reacts a little late; a teacher at the
exact limit would make it collide, so the lead is a setting. The teacher
reads the truth that ``controller.oracle.WorldMirror`` rebuilds beside the
env, as ``train.benchmark.run_episode`` gives it to the oracle; the student
(an SB3 ``ActorCriticPolicy``, the network the "learned" controller loads)
sees only the observation.

DAgger (Ross et al. 2011): in iteration i the env is driven, cycle by cycle,
by the teacher with probability beta_i = beta0 * beta_decay^i and by the
student otherwise (iteration 0 with beta 1 is behaviour cloning); every
visited observation is labelled with the teacher's action; the student is
fitted (mean action, weighted MSE) on everything collected so far. The
observation statistics are those of the aggregated data, stored like
VecNormalize's, so the result is a plain-weights policy directory
(``controller.policy_io``) that ``LearnedController.load`` reads.

Training scenarios are draws of ``env.scenarios.random_scenario`` over the
config's ``train_families`` (both overlap sides, friction 0.3-1.0, actuator
and noise spread); ``held_out_families`` are checked to be disjoint from them
and are recorded in the metadata for separate reporting. TensorBoard scalars
go to ``<out>/tb``; a tqdm bar counts episodes.
"""

from __future__ import annotations

import dataclasses
import inspect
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
from controller.oracle import GroundTruth, OracleConfig, clearly_safe, rollout_min_gap
from radar.validation import require_int, require_range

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
    teacher_lead_s: float = 0.3
    teacher_margin_m: float = 1.5
    radar: str = "fmcw_dbf"
    train_families: tuple[str, ...] = ()
    held_out_families: tuple[str, ...] = ()
    net_arch: tuple[int, ...] = (64, 64)
    epochs: int = 8
    batch_size: int = 256
    learning_rate: float = 1e-3
    brake_weight: float = 3.0
    clip_obs: float = 10.0

    def __post_init__(self) -> None:
        from env.scenarios import FAMILIES, RANDOM_FAMILIES

        if self.algo != "dagger":
            raise ValueError(f"DistillConfig.algo must be 'dagger', got {self.algo!r}")
        require_int("DistillConfig", "seed", self.seed, 0, 2**32 - 1)
        require_int("DistillConfig", "iterations", self.iterations, 1, 100)
        require_int("DistillConfig", "episodes_per_iteration", self.episodes_per_iteration, 1,
                    100_000)
        require_range("DistillConfig", "beta0", self.beta0, 0.0, 1.0)
        require_range("DistillConfig", "beta_decay", self.beta_decay, 0.0, 1.0)
        require_range("DistillConfig", "teacher_lead_s", self.teacher_lead_s, 0.0, 3.0)
        require_range("DistillConfig", "teacher_margin_m", self.teacher_margin_m, 0.0, 20.0)
        require_int("DistillConfig", "epochs", self.epochs, 1, 1000)
        require_int("DistillConfig", "batch_size", self.batch_size, 1, 1_000_000)
        require_range("DistillConfig", "learning_rate", self.learning_rate, 0.0, 1.0,
                      lo_open=True)
        require_range("DistillConfig", "brake_weight", self.brake_weight, 0.0, 1000.0,
                      lo_open=True)
        require_range("DistillConfig", "clip_obs", self.clip_obs, 0.0, 1e6, lo_open=True)
        for name in ("train_families", "held_out_families", "net_arch"):
            value = getattr(self, name)
            if isinstance(value, str) or not isinstance(value, Sequence):
                raise ValueError(f"DistillConfig.{name} must be a list, got {value!r}")
            object.__setattr__(self, name, tuple(value))
        if not self.train_families:
            raise ValueError("DistillConfig.train_families must name at least one family")
        for f in self.train_families:
            if f not in RANDOM_FAMILIES:
                raise ValueError(f"DistillConfig.train_families: {f!r} is not one of "
                                 f"{', '.join(RANDOM_FAMILIES)} (the sampled families)")
        for f in self.held_out_families:
            if f not in FAMILIES:
                raise ValueError(f"DistillConfig.held_out_families: unknown family {f!r}")
        both = sorted(set(self.train_families) & set(self.held_out_families))
        if both:
            raise ValueError(f"DistillConfig: {both} are both trained on and held out")
        for n in self.net_arch:
            require_int("DistillConfig", "net_arch", n, 1, 4096)

    def beta(self, iteration: int) -> float:
        """The probability that the teacher drives in ``iteration`` (0-based)."""
        return self.beta0 * self.beta_decay ** iteration


def load_distill_config(path: str | Path | None = None, **overrides: Any) -> DistillConfig:
    """The YAML config (default ``train/configs/dagger.yaml``) with non-None overrides."""
    from env.scenario_io import safe_load_yaml

    p = Path(path) if path is not None else CONFIG_FILE
    if not p.is_file():
        raise ValueError(f"distillation config {str(p)!r} does not exist")
    data = safe_load_yaml(p.read_text(), str(p)) or {}
    if not isinstance(data, dict):
        raise ValueError(f"distillation config {str(p)!r} must hold a mapping")
    known = {f.name for f in dataclasses.fields(DistillConfig)}
    unknown = sorted(str(k) for k in set(data) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {p}; valid keys: {sorted(known)}")
    data.update({k: v for k, v in overrides.items() if v is not None})
    return DistillConfig(**data)


# --------------------------------------------------------------------------- the teacher


class LeadTeacher:
    """The oracle's rule with a lead: brake fully (latched) once coasting ``lead_steps`` + 1
    more cycles, then braking fully, would come closer than ``margin_m`` to any object.

    The latch releases as the oracle's does: nothing in the path closes and
    coasting for ``coast_horizon_s`` is safe. Reads ground truth: a teacher,
    never a deployable controller.
    """

    def __init__(self, lead_steps: int, margin_m: float, oracle: OracleConfig | None = None):
        self.lead_steps = require_int("LeadTeacher", "lead_steps", lead_steps, 0, 1000)
        self.margin_m = require_range("LeadTeacher", "margin_m", margin_m, 0.0, 20.0)
        self.oracle = OracleConfig() if oracle is None else oracle
        self.engaged = False

    def reset(self) -> None:
        self.engaged = False

    def _keeps(self, truth: GroundTruth, wait: int, brake: bool, horizon_s: float) -> bool:
        now = truth.gap_m()
        need = min(self.margin_m, now) if math.isfinite(now) else self.margin_m
        return rollout_min_gap(truth, wait, horizon_s, brake) >= need

    def act_with_truth(self, truth: GroundTruth) -> np.ndarray:
        """The teacher's action (full brake or none) in this state of the world."""
        ego, cfg = truth.ego, self.oracle
        full = float(ego.params.brake_limit_mps2)
        wait = 1 + self.lead_steps
        if ego.speed_mps <= 0.0:
            self.engaged = False
        elif self.engaged and not truth.closing() and self._keeps(
                truth, 0, False, cfg.coast_horizon_s):
            self.engaged = False
        if not self.engaged and not clearly_safe(truth, wait, self.margin_m):
            if not self._keeps(truth, wait, True, cfg.max_rollout_s):
                self.engaged = ego.speed_mps > 0.0
        return decel_to_action(full if self.engaged else 0.0, full)


# --------------------------------------------------------------------------- the student


@dataclass
class Student:
    """An SB3 ActorCriticPolicy with what ``policy_io.policy_record`` reads of a model."""

    policy: Any
    policy_kwargs: dict[str, Any]
    observation_space: Any
    action_space: Any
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
        """The deterministic action (the policy's mean, clipped to [-1, 1])."""
        import torch

        with torch.no_grad():
            x = torch.as_tensor(self.normalise(obs)[None])
            mean = self.policy.get_distribution(x).distribution.mean
        return np.clip(mean.numpy()[0], -1.0, 1.0).astype(np.float32)


def make_student(config: DistillConfig, observation_space: Any, action_space: Any) -> Student:
    """A fresh student network, seeded by the config."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    torch.manual_seed(config.seed)
    kwargs = {"net_arch": list(config.net_arch), "log_std_init": -0.5}
    policy = ActorCriticPolicy(observation_space, action_space, lambda _: 0.0, **kwargs)
    n = int(np.prod(observation_space.shape))
    return Student(policy, kwargs, observation_space, action_space,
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


def collect_episode(scenario: Any, seed: int, teacher: LeadTeacher, student: Student | None,
                    beta: float, rng: np.random.Generator, radar: str = "fmcw_dbf"
                    ) -> dict[str, Any]:
    """One episode driven per cycle by the teacher (probability ``beta``) or the student;
    returns the observations, the teacher's labels and the outcome."""
    from controller.oracle import WorldMirror
    from env.brake_env import RadarBrakeEnv

    env = RadarBrakeEnv(scenario=scenario, radar=radar)
    obs, info = env.reset(seed=seed)
    mirror = WorldMirror(scenario, env.dt)
    truth = mirror.reset(info)
    teacher.reset()
    xs, ys = [], []
    done = False
    while not done:
        label = teacher.act_with_truth(truth)
        xs.append(obs)
        ys.append(float(label[0]))
        use_teacher = student is None or rng.random() < beta
        action = label if use_teacher else student.act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if not done:
            truth = mirror.step(info)
    env.close()
    return {"obs": np.asarray(xs, np.float32), "label": np.asarray(ys, np.float32),
            "collision": bool(info["collision"]), "steps": len(xs)}


# --------------------------------------------------------------------------- the run


def distill(config: DistillConfig, out_dir: str | Path, *, progress_bar: bool = True,
            command: str | None = None) -> Path:
    """Run DAgger and write the student as a plain-weights policy to ``out_dir``;
    returns the metadata path."""
    import gymnasium as gym
    import torch
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    from env.brake_env import RadarBrakeEnv
    from env.observation import observation_bounds
    from env.scenarios import random_scenario
    from train.policy_export import save_policy_dir
    from train.train import git_revision, versions

    torch.set_num_threads(1)
    start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(config.seed)
    low, high = observation_bounds()
    obs_space = gym.spaces.Box(low, high, dtype=np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    student = make_student(config, obs_space, act_space)
    dt = inspect.signature(RadarBrakeEnv).parameters["dt"].default  # collect_episode's step
    teacher = LeadTeacher(round(config.teacher_lead_s / dt), config.teacher_margin_m)
    writer = SummaryWriter(str(out / "tb"))
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    history = []
    episode = 0
    bar = tqdm(total=config.iterations * config.episodes_per_iteration, unit="episode",
               disable=not progress_bar)
    try:
        for it in range(config.iterations):
            beta = config.beta(it)
            collisions, steps = 0, 0
            for _ in range(config.episodes_per_iteration):
                sc = random_scenario(rng, config.train_families)
                ep = collect_episode(sc, int(rng.integers(2**31)), teacher,
                                     None if it == 0 else student, beta, rng, config.radar)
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
        "git_revision": git_revision(),
        "versions": versions(),
        "machine": f"{platform.machine()}",
        "seed": config.seed,
        "episodes": episode,
        "samples": int(sum(len(x) for x in xs)),
        "training_distribution": {"families": list(config.train_families),
                                  "radar": config.radar, "mu": [0.3, 1.0]},
        "held_out_families": list(config.held_out_families),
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
