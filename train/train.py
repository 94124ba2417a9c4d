"""Train a brake policy with stable-baselines3 on RadarBrake-v0.

rl-zoo style: one YAML file per algorithm in ``train/configs/`` gives the
hyperparameters and the training distribution; the command line overrides the
few values people change (timesteps, envs, seed). Training runs on vectorised
environments behind VecNormalize, evaluates on a held-out scenario set
(EvalCallback), checkpoints the model with its normalisation statistics
(CheckpointCallback), logs to TensorBoard and shows a progress bar. ``resume``
continues from the newest checkpoint without losing steps.

The output directory holds ``policy.zip``, ``vecnormalize.pkl`` and
``metadata.json`` (command, seed, timesteps, git revision, training
distribution, wall time): what ``LearnedController.load`` reads.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from radar.validation import require_choice, require_int

CONFIG_DIR = Path(__file__).parent / "configs"
ALGOS = ("ppo", "sac")
POLICY_FILE = "policy.zip"
VECNORM_FILE = "vecnormalize.pkl"
METADATA_FILE = "metadata.json"
CHECKPOINT_PREFIX = "rl_model"


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (loaded from YAML, then overridden)."""

    algo: str = "ppo"
    timesteps: int = 200_000
    n_envs: int = 8
    seed: int = 0
    #: "batched" (one process, one batched radar call for all envs), "subproc" (one
    #: process per env) or "dummy" (in-process, one env after the other).
    vec_env: str = "batched"
    env_kwargs: dict[str, Any] = field(default_factory=lambda: {"scenario": "random"})
    eval_scenarios: tuple[str, ...] = ()
    eval_freq: int = 20_000
    checkpoint_freq: int = 50_000
    policy: str = "MlpPolicy"
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    normalize: dict[str, Any] = field(
        default_factory=lambda: {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0}
    )

    def __post_init__(self) -> None:
        require_choice("TrainConfig", "algo", self.algo, ALGOS)
        require_int("TrainConfig", "timesteps", self.timesteps, 1)
        require_int("TrainConfig", "n_envs", self.n_envs, 1, 256)
        require_int("TrainConfig", "seed", self.seed, 0)
        require_choice("TrainConfig", "vec_env", self.vec_env, ("batched", "subproc", "dummy"))
        require_int("TrainConfig", "eval_freq", self.eval_freq, 1)
        require_int("TrainConfig", "checkpoint_freq", self.checkpoint_freq, 1)
        object.__setattr__(self, "eval_scenarios", tuple(self.eval_scenarios))


def load_config(algo: str = "ppo", path: str | Path | None = None, **overrides: Any) -> TrainConfig:
    """The YAML config for ``algo`` (or the file at ``path``), with ``overrides`` applied.

    Overrides that are None are ignored, so CLI flags left unset keep the file's value.
    """
    require_choice("train", "algo", algo, ALGOS)
    cfg_path = Path(path) if path is not None else CONFIG_DIR / f"{algo}.yaml"
    if not cfg_path.is_file():
        raise ValueError(f"training config {str(cfg_path)!r} does not exist")
    data = yaml.safe_load(cfg_path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"training config {str(cfg_path)!r} must hold a mapping")
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {cfg_path}; valid keys: {sorted(known)}")
    data.setdefault("algo", algo)
    data.update({k: v for k, v in overrides.items() if v is not None})
    return TrainConfig(**data)


def _algo_class(algo: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def _make_env_fn(env_kwargs: dict[str, Any], seed: int):
    """A picklable factory (SubprocVecEnv) for one RadarBrake-v0 env (VecMonitor wraps them)."""

    def _init():
        import gymnasium as gym

        import env  # noqa: F401  (registers RadarBrake-v0)

        e = gym.make("RadarBrake-v0", **env_kwargs)
        e.reset(seed=seed)
        return e

    return _init


def make_vec_env(
    config: TrainConfig,
    *,
    env_kwargs: dict[str, Any] | None = None,
    n_envs: int | None = None,
    seed_offset: int = 0,
):
    """The training (or, with other kwargs, evaluation) VecEnv, before VecNormalize."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    kwargs = dict(config.env_kwargs if env_kwargs is None else env_kwargs)
    n = config.n_envs if n_envs is None else n_envs
    if config.vec_env == "batched":
        import env  # noqa: F401  (registers RadarBrake-v0)
        from env.sb3_vec import SB3BatchedVecEnv

        venv = VecMonitor(SB3BatchedVecEnv(n, **kwargs))
        venv.seed(config.seed + seed_offset)
        return venv
    fns = [_make_env_fn(kwargs, config.seed + seed_offset + i) for i in range(n)]
    if config.vec_env == "subproc" and n > 1:
        return VecMonitor(SubprocVecEnv(fns, start_method="forkserver"))
    return VecMonitor(DummyVecEnv(fns))


def _make_eval_env(config: TrainConfig):
    """One sub-env per held-out scenario, so every evaluation covers all of them."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    names = config.eval_scenarios or (config.env_kwargs.get("scenario", "random"),)
    base = {k: v for k, v in config.env_kwargs.items() if k != "scenario"}
    fns = [
        _make_env_fn({**base, "scenario": s}, 10_000 + config.seed + i) for i, s in enumerate(names)
    ]
    return VecMonitor(DummyVecEnv(fns)), len(names)


def latest_checkpoint(out_dir: str | Path) -> tuple[Path, Path | None, int] | None:
    """(model.zip, vecnormalize.pkl or None, steps) of the newest checkpoint, or None."""
    ckpt_dir = Path(out_dir) / "checkpoints"
    best: tuple[Path, Path | None, int] | None = None
    for p in ckpt_dir.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        m = re.fullmatch(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip", p.name)
        if not m:
            continue
        steps = int(m.group(1))
        vn = ckpt_dir / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl"
        if best is None or steps > best[2]:
            best = (p, vn if vn.is_file() else None, steps)
    return best


def _git_revision() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def train(
    config: TrainConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
    verbose: int = 0,
) -> Path:
    """Train (or resume) and write policy.zip, vecnormalize.pkl and metadata.json to ``out_dir``."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)  # small MLPs: threads cost more than they give here
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    algo_cls = _algo_class(config.algo)
    venv = make_vec_env(config)
    start = time.perf_counter()
    previous_wall = 0.0

    ckpt = latest_checkpoint(out) if resume else None
    if resume and ckpt is None:
        raise ValueError(f"--resume: no checkpoint under {out / 'checkpoints'}")
    if ckpt is not None:
        model_path, vecnorm_path, _ = ckpt
        venv = VecNormalize.load(str(vecnorm_path), venv) if vecnorm_path else VecNormalize(venv)
        venv.training = True
        model = algo_cls.load(
            str(model_path), env=venv, device="cpu", tensorboard_log=str(out / "tb")
        )
        meta_path = out / METADATA_FILE
        if meta_path.is_file():
            previous_wall = float(json.loads(meta_path.read_text()).get("wall_time_s", 0.0))
    else:
        venv = VecNormalize(venv, gamma=config.hyperparams.get("gamma", 0.99), **config.normalize)
        model = algo_cls(
            config.policy,
            venv,
            seed=config.seed,
            device="cpu",
            verbose=verbose,
            tensorboard_log=str(out / "tb"),
            policy_kwargs=dict(config.policy_kwargs),
            **config.hyperparams,
        )

    eval_env, n_eval = _make_eval_env(config)
    eval_env = VecNormalize(
        eval_env, training=False, norm_reward=False, clip_obs=config.normalize.get("clip_obs", 10.0)
    )
    per_call = max(config.n_envs, 1)  # callbacks count vectorised steps
    callbacks = CallbackList(
        [
            CheckpointCallback(
                max(config.checkpoint_freq // per_call, 1),
                str(out / "checkpoints"),
                name_prefix=CHECKPOINT_PREFIX,
                save_vecnormalize=True,
            ),
            EvalCallback(
                eval_env,
                n_eval_episodes=n_eval,
                eval_freq=max(config.eval_freq // per_call, 1),
                log_path=str(out / "eval"),
                best_model_save_path=str(out / "eval"),
                deterministic=True,
                verbose=verbose,
            ),
        ]
    )
    remaining = config.timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            progress_bar=progress_bar,
            reset_num_timesteps=ckpt is None,
            tb_log_name=config.algo,
        )
    model.save(str(out / POLICY_FILE))
    venv.save(str(out / VECNORM_FILE))
    venv.close()
    eval_env.close()

    import gymnasium
    import stable_baselines3

    metadata = {
        "command": command or " ".join(sys.argv),
        "algo": config.algo,
        "seed": config.seed,
        "timesteps": int(model.num_timesteps),
        "n_envs": config.n_envs,
        "git_revision": _git_revision(),
        "training_distribution": config.env_kwargs,
        "eval_scenarios": list(config.eval_scenarios),
        "config": dataclasses.asdict(config),
        "wall_time_s": round(previous_wall + time.perf_counter() - start, 1),
        "resumed_from_steps": ckpt[2] if ckpt else None,
        "versions": {
            "python": platform.python_version(),
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "gymnasium": gymnasium.__version__,
        },
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }
    (out / METADATA_FILE).write_text(json.dumps(metadata, indent=2, default=str))
    return out / POLICY_FILE


# --------------------------------------------------------------------------- command line


def add_arguments(parser) -> None:
    """``radarbrake train`` flags; unset flags keep the YAML config's values."""
    from train.cli import positive_int

    parser.add_argument("--algo", choices=ALGOS, default="ppo", help="algorithm (default ppo)")
    parser.add_argument(
        "--config", default=None, help="YAML config (default train/configs/<algo>.yaml)"
    )
    parser.add_argument(
        "--timesteps", type=positive_int, default=None, help="total environment steps"
    )
    parser.add_argument("--n-envs", type=positive_int, default=None, help="parallel envs")
    parser.add_argument("--seed", type=int, default=None, help="random seed")
    parser.add_argument("--out", default="runs/policy", help="output directory")
    parser.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="continue the run in DIR from its newest checkpoint",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args) -> int:
    out = args.resume or args.out
    try:
        config = load_config(
            args.algo, args.config, timesteps=args.timesteps, n_envs=args.n_envs, seed=args.seed
        )
        if args.resume:
            meta = Path(args.resume) / METADATA_FILE
            if meta.is_file() and args.config is None:  # resume the recorded configuration
                saved = json.loads(meta.read_text())["config"]
                config = TrainConfig(
                    **{
                        **saved,
                        **{
                            k: v
                            for k, v in (
                                ("timesteps", args.timesteps),
                                ("n_envs", args.n_envs),
                                ("seed", args.seed),
                            )
                            if v is not None
                        },
                    }
                )
        command = "radarbrake " + " ".join(sys.argv[1:]) if sys.argv else None
        path = train(
            config,
            out,
            resume=bool(args.resume),
            progress_bar=not args.no_progress,
            command=command,
        )
    except ValueError as err:
        raise SystemExit(f"radarbrake: error: {err}") from None
    print(f"wrote {path} and {Path(out) / VECNORM_FILE}, {Path(out) / METADATA_FILE}")
    return 0
