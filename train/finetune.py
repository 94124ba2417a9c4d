"""PPO fine-tuning of the DAgger student on the env's reward (issue #11: "DAgger, then PPO").

``radarbrake train --algo ppo --init-from train/models`` (or a config with
``init_from:``, ``train/configs/ppo_finetune.yaml``) starts SB3 PPO from a
plain-weights student (``controller.policy_io``) and trains it on the reward of
``RadarBrakeEnv`` (``env.brake_env.RewardConfig``):

- **The student's input, unchanged.** ``StudentVecEnv`` drives the envs and
  builds each policy input with ``controller.learned.PolicyInput`` from the
  student's metadata (frame lags, confirmed tracks, ...), the very code
  ``LearnedController`` acts with, then normalises it with the student's frozen
  statistics, as ``VecNormalize(training=False)`` would (the same float64
  formula as ``LearnedController.normalize``). Its ``observation_space`` is the
  raw input's, as VecNormalize keeps the wrapped env's. So the fine-tuned policy
  drops into ``LearnedController`` as it is, with the student's
  ``vecnormalize.json`` copied beside it.
- **The student's network.** A PPO ``ActorCriticPolicy`` of the student's
  ``net_arch``, loaded with its state_dict; only ``log_std`` is set to the
  config's ``log_std_init`` (low, so exploration does not wreck the student).
- **A value warm-up.** The student's value head was never trained (DAgger fits the
  mean action only), and advantages from a random critic would wreck the actor in
  the first updates. ``WarmStartPPO`` runs its first ``value_warmup_rollouts``
  updates with the actor frozen (``requires_grad`` off for the policy net, the
  action head and ``log_std``; the Adam optimiser skips parameters without a
  gradient), so only the critic learns there.
- **The training distribution of the student:** ``env.scenarios.random_scenario``
  over ``train_families`` with ``fault_presets`` at ``fault_prob`` (mu 0.3-1.0),
  ``held_out_families`` checked disjoint and recorded; a generator of its own
  (from ``seed``) draws the scenarios, each env its radar noise from its seed.
- **Logs:** SB3's logger to TensorBoard (``<out>/tb``: losses, ``rollout/``,
  ``outcome/collision`` and ``outcome/stop_bonus`` per finished episode),
  ``EvalCallback`` on fixed ``eval_scenarios`` (``<out>/eval``; ``is_success``
  is an episode ended without contact), a progress bar.

The result is a plain-weights policy directory (``train.policy_export``), its
metadata holding the command, the config, the student it started from (path and
digest) and the student's input keys. The run is deterministic: the recorded
command rebuilds it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import platform
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radar.validation import require_bool, require_int, require_range
from train.config_io import check_family_names, load_yaml_dataclass

CONFIG_FILE = Path(__file__).parent / "configs" / "ppo_finetune.yaml"
#: PPO constructor arguments the config may not set (the fine-tuner does).
_RESERVED = {"self", "policy", "env", "tensorboard_log", "policy_kwargs", "verbose", "seed",
             "device", "_init_setup_model", "use_sde", "sde_sample_freq"}
#: Keys of the student's metadata that describe its input (copied to the result).
INPUT_KEYS = ("frame_lags", "action_feedback", "capability_input", "confirmed_tracks_only")


def _ppo_arguments() -> list[str]:
    import inspect

    from stable_baselines3 import PPO

    return sorted(set(inspect.signature(PPO).parameters) - _RESERVED)


def _names(owner: str, name: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ValueError(f"{owner}.{name} must be a list, got {value!r}")
    for v in value:
        if not isinstance(v, str):
            raise ValueError(f"{owner}.{name} entries must be names, got {v!r}")
    return tuple(value)


@dataclass(frozen=True)
class FinetuneConfig:
    """A fine-tuning run (``train/configs/ppo_finetune.yaml``); unknown keys are errors."""

    algo: str = "ppo"
    init_from: str = "train/models"
    timesteps: int = 200_000
    n_envs: int = 16
    seed: int = 0
    radar: str = "fmcw_dbf"
    train_families: tuple[str, ...] = ()
    fault_presets: tuple[str, ...] = ()
    fault_prob: float = 0.0
    held_out_families: tuple[str, ...] = ()
    log_std_init: float = -2.0
    value_warmup_rollouts: int = 4
    #: The env's reward times this (its collision term is -100 and more; PPO's critic
    #: and advantages want values of order 1-10).
    reward_scale: float = 0.05
    #: The envs apply LearnedController's brake hold to the policy's action (StudentVecEnv).
    brake_hold: bool = True
    eval_scenarios: tuple[str, ...] = ()
    eval_freq: int = 20_000
    hyperparams: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo != "ppo":
            raise ValueError(f"FinetuneConfig.algo must be 'ppo', got {self.algo!r}")
        if not isinstance(self.init_from, str) or not self.init_from:
            raise ValueError(f"FinetuneConfig.init_from must name a policy directory, "
                             f"got {self.init_from!r}")
        require_int("FinetuneConfig", "timesteps", self.timesteps, 1, 10**9)
        require_int("FinetuneConfig", "n_envs", self.n_envs, 1, 256)
        require_int("FinetuneConfig", "seed", self.seed, 0, 2**32 - 1)
        require_range("FinetuneConfig", "fault_prob", self.fault_prob, 0.0, 1.0)
        require_range("FinetuneConfig", "log_std_init", self.log_std_init, -10.0, 1.0)
        require_int("FinetuneConfig", "value_warmup_rollouts", self.value_warmup_rollouts,
                    0, 10_000)
        require_range("FinetuneConfig", "reward_scale", self.reward_scale, 0.0, 1e3,
                      lo_open=True)
        require_int("FinetuneConfig", "eval_freq", self.eval_freq, 1)
        require_bool("FinetuneConfig", "brake_hold", self.brake_hold)
        for name in ("train_families", "fault_presets", "held_out_families", "eval_scenarios"):
            object.__setattr__(self, name, _names("FinetuneConfig", name, getattr(self, name)))
        self._check_names()
        if not isinstance(self.hyperparams, Mapping):
            raise ValueError(f"FinetuneConfig.hyperparams must be a mapping, "
                             f"got {self.hyperparams!r}")
        allowed = _ppo_arguments()
        unknown = sorted(str(k) for k in set(self.hyperparams) - set(allowed))
        if unknown:
            raise ValueError(f"FinetuneConfig.hyperparams has unknown key(s) {unknown}; "
                             f"valid keys: {allowed}")
        object.__setattr__(self, "hyperparams", dict(self.hyperparams))

    def _check_names(self) -> None:
        """Families and presets (``check_family_names``) and scenarios known."""
        from env.scenarios import get_scenario

        check_family_names("FinetuneConfig", self.train_families, self.held_out_families,
                           self.fault_presets)
        for s in self.eval_scenarios:
            try:
                get_scenario(s)
            except (KeyError, ValueError) as exc:
                raise ValueError(f"FinetuneConfig.eval_scenarios: {s!r}: {exc}") from None


def load_finetune_config(path: str | Path | None = None, **overrides: Any) -> FinetuneConfig:
    """The YAML config (default ``train/configs/ppo_finetune.yaml``) with non-None overrides."""
    return load_yaml_dataclass(FinetuneConfig, Path(path) if path is not None else CONFIG_FILE,
                               "fine-tuning config", overrides)


# --------------------------------------------------------------------------- the student


@dataclass(frozen=True)
class StudentFiles:
    """A plain-weights student as read from its directory."""

    path: Path
    state_dict: dict[str, Any]
    record: dict[str, Any]  # metadata "policy": algo, kwargs, spaces
    stats_json: dict[str, Any]  # vecnormalize.json as written
    stats: dict[str, Any]  # parsed: mean, var, clip_obs, epsilon, norm_obs
    metadata: dict[str, Any]


def read_student(path: str | Path) -> StudentFiles:
    """The student at ``path``: an ActorCriticPolicy (PPO-style) plain-weights directory."""
    from controller import policy_io

    p = Path(path)
    policy, stats, meta = policy_io.read_policy_dir(p)
    if meta["policy"].get("policy_class") != "ActorCriticPolicy":
        raise ValueError(f"init_from {p}: the policy is a {meta['policy'].get('policy_class')}, "
                         "PPO fine-tuning needs an ActorCriticPolicy")
    if not stats["norm_obs"]:
        raise ValueError(f"init_from {p}: its statistics do not normalise observations")
    stats_json = json.loads((p / policy_io.STATS_FILE).read_text())
    return StudentFiles(p, policy.state_dict(), meta["policy"], stats_json, stats, meta)


def frozen_normaliser(stats: Mapping[str, Any]):
    """The student's frozen observation transform, as ``LearnedController.normalize``."""
    mean = np.asarray(stats["mean"], np.float64).reshape(-1)
    scale = 1.0 / np.sqrt(np.asarray(stats["var"], np.float64).reshape(-1) + stats["epsilon"])
    clip = float(stats["clip_obs"])

    def normalise(x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, np.float64).reshape(-1) - mean) * scale
        return np.clip(z, -clip, clip).astype(np.float32)

    return normalise


# --------------------------------------------------------------------------- the envs


def _vec_env_base():
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    return VecEnv


class StudentVecEnv(_vec_env_base()):
    """RadarBrake envs whose observations are the student's normalised inputs.

    ``scenarios`` None: every episode is a fresh draw of ``random_scenario`` over
    ``families`` with ``fault_presets`` (a generator seeded by ``seed``); otherwise
    env i always runs ``scenarios[i]`` and every ``reset()`` reseeds env i with
    ``seed + i`` (a fixed evaluation set). Radars of the same settings are shared
    so each step makes one ``observe_batch`` call per radar instance. Finished envs
    are reset in the same step (SB3's convention: ``terminal_observation``,
    ``TimeLimit.truncated``). Infos are small: ``collision``, ``impact_speed_kph``,
    ``scenario``, ``threat_expected``, ``stop`` (the stop term, unscaled), ``held``
    (the brake hold raised the policy's action) and, at an episode's end,
    ``is_success`` (no contact).

    With ``brake_hold`` (default) each env applies ``controller.learned.BrakeHold`` to
    the policy's action on the raw observation, as ``LearnedController`` does by
    default, so the episodes PPO learns from are the ones the benchmark runs; the
    policy's own action is what PPO's gradient sees.
    """

    def __init__(self, n_envs: int, student: StudentFiles, *, families: Sequence[str] = (),
                 fault_presets: Sequence[str] = (), fault_prob: float = 0.0,
                 scenarios: Sequence[Any] | None = None, radar: str = "fmcw_dbf",
                 reward_scale: float = 1.0, seed: int = 0, brake_hold: bool = True) -> None:
        from controller import policy_io
        from controller.learned import BrakeHold, PolicyInput
        from env.brake_env import RadarBrakeEnv
        from env.scenarios import get_scenario

        n = require_int("StudentVecEnv", "n_envs", n_envs, 1, 4096)
        require_bool("StudentVecEnv", "brake_hold", brake_hold)
        self._fixed = None if scenarios is None else [
            get_scenario(s) if isinstance(s, str) else s for s in scenarios]
        if self._fixed is not None and len(self._fixed) != n:
            raise ValueError(f"StudentVecEnv: {len(self._fixed)} scenarios for {n} envs")
        if self._fixed is None and not families:
            raise ValueError("StudentVecEnv needs families to draw from, or fixed scenarios")
        self.families, self.fault_presets = tuple(families), tuple(fault_presets)
        self.fault_prob = float(fault_prob)
        self.reward_scale = float(reward_scale)
        self.base_seed = int(seed)
        self._scenario_rng = np.random.default_rng(self.base_seed)
        self.envs = [RadarBrakeEnv(scenario="CCRs", radar=radar) for _ in range(n)]
        if not self.envs[0].radar_pool.stateful:
            for e in self.envs[1:]:
                e.radar_pool = self.envs[0].radar_pool
        self.inputs = [PolicyInput.from_metadata(student.metadata, student.path,
                                                 cycle_time_s=self.envs[0].dt)
                       for _ in range(n)]
        self.holds = [BrakeHold() if brake_hold else None for _ in range(n)]
        self._raw: list[np.ndarray | None] = [None] * n
        self._normalise = frozen_normaliser(student.stats)
        space = policy_io.box_from_json(student.record["observation_space"], "observation_space")
        expected = self.inputs[0].space(self.envs[0].observation_space).shape
        if space.shape != expected:
            raise ValueError(f"init_from {student.path}: the policy reads {space.shape}, its "
                             f"metadata's input over this env is {expected}")
        super().__init__(n, space, self.envs[0].action_space)
        self._obs = np.zeros((n, *space.shape), np.float32)
        self._actions: np.ndarray | None = None
        self._started = False

    # ------------------------------------------------------------------ pieces

    def _next_scenario(self, i: int) -> Any:
        from env.scenarios import random_scenario

        if self._fixed is not None:
            return self._fixed[i]
        return random_scenario(self._scenario_rng, self.families, self.fault_presets,
                               self.fault_prob)

    def _detections(self, idx: Sequence[int], scenes: Sequence[Any]) -> list[Any]:
        from env.batched_env import observe_grouped

        return observe_grouped(self.envs, idx, scenes)

    def _restart(self, idx: Sequence[int]) -> None:
        """Begin a new episode in envs ``idx`` (seeded already) and set their inputs."""
        scenes, scs = [], []
        for i in idx:
            sc = self._next_scenario(i)
            scs.append(sc)
            scenes.append(self.envs[i].begin_reset({"scenario": sc}))
        for i, sc, d in zip(idx, scs, self._detections(idx, scenes), strict=True):
            obs, _ = self.envs[i].finish_reset(d)
            self._raw[i] = obs
            hold = self.holds[i]
            if hold is not None:
                hold.reset()
            self.inputs[i].reset(sc.capability)
            self._obs[i] = self._normalise(self.inputs[i].push(obs))

    # ------------------------------------------------------------------ VecEnv API

    def reset(self) -> np.ndarray:
        import gymnasium as gym

        if self._fixed is not None:
            seeds: list[int | None] = [self.base_seed + i for i in range(self.num_envs)]
        elif not self._started:
            seeds = [self.base_seed + i if s is None else int(s)
                     for i, s in enumerate(self._seeds)]
        else:
            seeds = [None if s is None else int(s) for s in self._seeds]
        for e, s in zip(self.envs, seeds, strict=True):
            gym.Env.reset(e, seed=s)
        self._started = True
        self._reset_seeds()
        self._reset_options()
        self._restart(range(self.num_envs))
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("StudentVecEnv: step_async must come before step_wait")
        acts, self._actions = self._actions, None
        n = self.num_envs
        scenes, held = [], []
        for i in range(n):
            a = float(np.clip(acts[i, 0], -1.0, 1.0))
            hold = self.holds[i]
            applied = a if hold is None else hold.apply(self._raw[i], a)
            held.append(applied != a)
            self.inputs[i].commanded(applied)
            scenes.append(self.envs[i].advance_world(
                acts[i] if applied == a else np.array([applied], np.float32)))
        rewards = np.zeros(n, np.float32)
        dones = np.zeros(n, bool)
        infos: list[dict[str, Any]] = []
        for i, d in enumerate(self._detections(range(n), scenes)):
            obs, r, terminated, truncated, info = self.envs[i].finish_step(d)
            self._raw[i] = obs
            rewards[i] = r * self.reward_scale
            self._obs[i] = self._normalise(self.inputs[i].push(obs))
            small = {"collision": bool(info["collision"]),
                     "impact_speed_kph": float(info["impact_speed_kph"]),
                     "scenario": info["scenario"], "threat_expected": info["threat_expected"],
                     "stop": float(info["reward_terms"].get("stop", 0.0)),
                     "held": held[i]}
            if terminated or truncated:
                dones[i] = True
                small.update(terminal_observation=self._obs[i].copy(),
                             is_success=not small["collision"])
                small["TimeLimit.truncated"] = bool(truncated and not terminated)
            infos.append(small)
        done = np.flatnonzero(dones).tolist()
        if done:
            self._restart(done)
        return self._obs.copy(), rewards, dones, infos

    def close(self) -> None:
        for e in self.envs:
            e.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for i in self._get_indices(indices):
            setattr(self.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


# --------------------------------------------------------------------------- PPO


def actor_parameters(policy: Any) -> list[Any]:
    """The parameters that make the action distribution (policy net, action head,
    log_std; a shared features extractor's too): what the value warm-up freezes."""
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    if getattr(policy, "log_std", None) is not None:
        params.append(policy.log_std)
    extractor = policy.features_extractor if policy.share_features_extractor else \
        policy.pi_features_extractor
    params.extend(extractor.parameters())
    return params


@contextlib.contextmanager
def frozen(params: Sequence[Any]) -> Iterator[None]:
    """``params`` without gradients inside the block (restored after)."""
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, f in zip(params, flags, strict=True):
            p.requires_grad_(f)


def _warm_start_ppo():
    from stable_baselines3 import PPO

    class WarmStartPPO(PPO):
        """PPO whose first ``value_warmup_rollouts`` updates train the critic only."""

        def __init__(self, *args: Any, value_warmup_rollouts: int = 0, **kwargs: Any) -> None:
            self.value_warmup_rollouts = int(value_warmup_rollouts)
            self.warmup_updates_done = 0
            super().__init__(*args, **kwargs)

        def train(self) -> None:
            if self.warmup_updates_done >= self.value_warmup_rollouts:
                self.logger.record("finetune/actor_frozen", 0.0)
                super().train()
                return
            with frozen(actor_parameters(self.policy)):
                super().train()
            self.warmup_updates_done += 1
            self.logger.record("finetune/actor_frozen", 1.0)

    return WarmStartPPO


def build_model(config: FinetuneConfig, student: StudentFiles, venv: Any,
                tensorboard_log: str | None = None, verbose: int = 0) -> Any:
    """The PPO model on ``venv`` with the student's weights and a low ``log_std``."""
    import torch

    kwargs = dict(student.record.get("policy_kwargs") or {})
    if isinstance(kwargs.get("activation_fn"), str):
        kwargs["activation_fn"] = getattr(torch.nn, kwargs["activation_fn"])
    if kwargs.pop("use_sde", False):
        raise ValueError(f"init_from {student.path}: a gSDE policy is not supported")
    kwargs["log_std_init"] = config.log_std_init
    model = _warm_start_ppo()(
        "MlpPolicy", venv, seed=config.seed, device="cpu", verbose=verbose,
        tensorboard_log=tensorboard_log, policy_kwargs=kwargs,
        value_warmup_rollouts=config.value_warmup_rollouts, **config.hyperparams)
    try:
        model.policy.load_state_dict(student.state_dict, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise ValueError(f"init_from {student.path}: weights do not fit PPO's policy: "
                         f"{first}") from None
    with torch.no_grad():
        model.policy.log_std.fill_(config.log_std_init)
    return model


def _outcome_callback():
    from stable_baselines3.common.callbacks import BaseCallback

    class OutcomeCallback(BaseCallback):
        """Logs each finished training episode's collision and stop bonus, and the share of
        steps where the brake hold raised the policy's action (TensorBoard)."""

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done:
                    self.logger.record_mean("outcome/collision", float(info["collision"]))
                    self.logger.record_mean("outcome/stop_bonus", float(info["stop"] > 0.0))
                self.logger.record_mean("outcome/held", float(info.get("held", False)))
            return True

    return OutcomeCallback()


# --------------------------------------------------------------------------- the run


def finetune(config: FinetuneConfig, out_dir: str | Path, *, progress_bar: bool = True,
             command: str | None = None, verbose: int = 0) -> Path:
    """Fine-tune the student at ``config.init_from`` and write the result to ``out_dir``
    (plain weights, the student's statistics); returns the metadata path."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor

    from controller import policy_io
    from train.policy_export import save_policy_dir
    from train.train import git_revision, versions

    torch.set_num_threads(1)
    start = time.perf_counter()
    revision = git_revision()  # the code that runs, before anyone edits it
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    student = read_student(config.init_from)
    venv = VecMonitor(StudentVecEnv(
        config.n_envs, student, families=config.train_families,
        fault_presets=config.fault_presets, fault_prob=config.fault_prob, radar=config.radar,
        reward_scale=config.reward_scale, seed=config.seed, brake_hold=config.brake_hold))
    callbacks = [_outcome_callback()]
    eval_env = None
    if config.eval_scenarios:
        eval_env = VecMonitor(StudentVecEnv(
            len(config.eval_scenarios), student, scenarios=config.eval_scenarios,
            radar=config.radar, reward_scale=config.reward_scale, seed=10_000 + config.seed,
            brake_hold=config.brake_hold))
        callbacks.append(EvalCallback(
            eval_env, n_eval_episodes=len(config.eval_scenarios),
            eval_freq=max(config.eval_freq // config.n_envs, 1), log_path=str(out / "eval"),
            deterministic=True, verbose=verbose))
    try:
        model = build_model(config, student, venv, str(out / "tb"), verbose)
        model.learn(total_timesteps=config.timesteps, callback=CallbackList(callbacks),
                    progress_bar=progress_bar, tb_log_name="ppo_finetune")
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    student_meta = student.metadata
    metadata = {
        "command": command or " ".join(sys.argv),
        "git_revision": revision,
        "versions": versions(),
        "machine": platform.machine(),
        "seed": config.seed,
        "timesteps": int(model.num_timesteps),
        "init_from": {"path": str(student.path),
                      "policy.pt": student_meta["files"][policy_io.WEIGHTS_FILE],
                      "command": student_meta.get("command")},
        "training_distribution": {"families": list(config.train_families),
                                  "radar": config.radar, "mu": [0.3, 1.0],
                                  "fault_presets": list(config.fault_presets),
                                  "fault_prob": config.fault_prob},
        "held_out_families": list(config.held_out_families),
        **{k: student_meta[k] for k in INPUT_KEYS if k in student_meta},
        "config": json.loads(json.dumps(dataclasses.asdict(config))),
        "wall_time_s": round(time.perf_counter() - start, 1),
    }
    return save_policy_dir(out, model, student.stats_json, "ppo", metadata)


def run(args: Any) -> int:
    """``radarbrake train --algo ppo --init-from DIR`` (or a config with ``init_from``)."""
    from train.cli import UsageError, prepare_out_dir

    if args.resume is not None:
        raise UsageError("--resume is not supported for a fine-tuning run: start it again "
                         "(it is deterministic)")
    out = Path(args.out or "runs/finetune")
    try:
        config = load_finetune_config(args.config, init_from=args.init_from,
                                      timesteps=args.timesteps, n_envs=args.n_envs,
                                      seed=args.seed)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    prepare_out_dir(out)
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise UsageError(f"--out {out} is not empty; pass --force to overwrite")
    command = "radarbrake " + " ".join(getattr(args, "argv", sys.argv[1:]))
    path = finetune(config, out, progress_bar=not args.no_progress, command=command)
    print(f"wrote {out / 'policy.pt'}, {out / 'vecnormalize.json'} and {path}")
    return 0
