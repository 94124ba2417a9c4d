"""Train a brake policy with stable-baselines3 on RadarBrake-v0, crash-safe and resumable.

rl-zoo style: one YAML file per algorithm in ``train/configs/`` gives the
hyperparameters and the training distribution; the command line overrides the
few values people change (timesteps, envs, seed). Training runs on vectorised
environments behind VecNormalize, evaluates on a held-out scenario set
(EvalCallback), logs to TensorBoard and shows a progress bar.

A run directory holds:

- ``run.json``: the resolved config, the command, the git revision and the
  run's status, written (atomically) when the run starts and updated as it
  goes, so ``--resume`` continues the run's own config;
- ``checkpoints/step_<steps>/``: one complete unit per checkpoint (every
  network's and optimizer's state_dict in ``params.pt``, the VecNormalize
  statistics in ``vecnormalize.json`` and ``state.json`` with the step count
  and the files' digests), written into a temporary directory and renamed,
  so a checkpoint is either whole or absent. Resume takes the newest whole
  one and skips, with a warning, any that fails its digests;
- the final policy in the plain-weights format (``controller.policy_io``):
  ``policy.pt``, ``vecnormalize.json``, ``metadata.json``.

Nothing is pickled: weights are read back with ``torch.load(weights_only=True)``.
SIGINT stops the run at the next step, saves a checkpoint and exits with 130.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from radar.validation import require_choice, require_int, require_positive
from train.config_io import read_yaml_mapping

CONFIG_DIR = Path(__file__).parent / "configs"
ALGOS = ("ppo", "sac")
RUN_FILE = "run.json"
METADATA_FILE = "metadata.json"
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_FORMAT = "radarbrake-checkpoint/1"
CHECKPOINT_PARAMS = "params.pt"
CHECKPOINT_STATS = "vecnormalize.json"
CHECKPOINT_STATE = "state.json"
#: What ``--force`` clears from an old run directory (nothing else is touched).
RUN_ARTEFACTS = (
    RUN_FILE, METADATA_FILE, "policy.pt", "vecnormalize.json", CHECKPOINT_DIR, "eval", "tb",
)
MAX_TIMESTEPS = 10**10

#: Arguments of the algorithm's constructor that the config may not set (the trainer does).
_RESERVED = {"self", "policy", "env", "tensorboard_log", "policy_kwargs", "verbose", "seed",
             "device", "_init_setup_model"}
#: Policy constructor arguments that are classes or spaces (not plain YAML/JSON data).
_POLICY_RESERVED = {"self", "observation_space", "action_space", "lr_schedule",
                    "features_extractor_class", "features_extractor_kwargs", "optimizer_class"}
_NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon")


class ConfigMismatch(ValueError):
    """The command line contradicts the config file or the run being resumed."""


def _algo_class(algo: str):
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def _allowed(fn: Any, reserved: set[str]) -> list[str]:
    return sorted(set(inspect.signature(fn).parameters) - reserved)


def _check_mapping(name: str, value: Any, allowed: list[str] | None = None) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"TrainConfig.{name} must be a mapping, got {value!r}")
    bad = sorted(str(k) for k in value if not isinstance(k, str))
    if bad:
        raise ValueError(f"TrainConfig.{name} keys must be strings, got {bad}")
    if allowed is not None:
        unknown = sorted(set(value) - set(allowed))
        if unknown:
            raise ValueError(
                f"TrainConfig.{name} has unknown key(s) {unknown}; valid keys: {allowed}"
            )
    return dict(value)


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (loaded from YAML, then overridden).

    Unknown keys in ``hyperparams`` (the algorithm's constructor arguments),
    ``policy_kwargs``, ``normalize`` or ``env_kwargs`` (RadarBrakeEnv's
    arguments) are errors that name the key.
    """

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
        from env.brake_env import RadarBrakeEnv

        require_choice("TrainConfig", "algo", self.algo, ALGOS)
        require_int("TrainConfig", "timesteps", self.timesteps, 1, MAX_TIMESTEPS)
        require_int("TrainConfig", "n_envs", self.n_envs, 1, 256)
        require_int("TrainConfig", "seed", self.seed, 0, 2**32 - 1)
        require_choice("TrainConfig", "vec_env", self.vec_env, ("batched", "subproc", "dummy"))
        require_int("TrainConfig", "eval_freq", self.eval_freq, 1)
        require_int("TrainConfig", "checkpoint_freq", self.checkpoint_freq, 1)
        # The plain-weights format rebuilds MLP policies only.
        require_choice("TrainConfig", "policy", self.policy, ("MlpPolicy",))
        if isinstance(self.eval_scenarios, str) or not isinstance(
            self.eval_scenarios, list | tuple
        ):
            raise ValueError(
                f"TrainConfig.eval_scenarios must be a list of scenario names, "
                f"got {self.eval_scenarios!r}"
            )
        for s in self.eval_scenarios:
            if not isinstance(s, str):
                raise ValueError(f"TrainConfig.eval_scenarios entries must be names, got {s!r}")
        object.__setattr__(self, "eval_scenarios", tuple(self.eval_scenarios))
        algo_cls = _algo_class(self.algo)
        set_ = object.__setattr__
        set_(self, "hyperparams",
             _check_mapping("hyperparams", self.hyperparams, _allowed(algo_cls, _RESERVED)))
        policy_cls = algo_cls.policy_aliases[self.policy]
        set_(self, "policy_kwargs", _check_mapping(
            "policy_kwargs", self.policy_kwargs, _allowed(policy_cls, _POLICY_RESERVED)))
        act = self.policy_kwargs.get("activation_fn")
        if act is not None:
            from controller.policy_io import ACTIVATIONS

            require_choice("TrainConfig", "policy_kwargs.activation_fn", act, ACTIVATIONS)
        set_(self, "normalize", _check_mapping("normalize", self.normalize, list(_NORMALIZE_KEYS)))
        for key, value in self.normalize.items():
            if key.startswith("norm_"):
                if not isinstance(value, bool):
                    raise ValueError(f"TrainConfig.normalize.{key} must be true or false, "
                                     f"got {value!r}")
            else:
                require_positive("TrainConfig", f"normalize.{key}", value)
        set_(self, "env_kwargs", _check_mapping(
            "env_kwargs", self.env_kwargs, _allowed(RadarBrakeEnv, {"self", "render_mode"})))
        try:
            json.dumps(dataclasses.asdict(self))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"TrainConfig must be plain YAML data: {exc}") from None


def load_config(
    algo: str | None = None, path: str | Path | None = None, **overrides: Any
) -> TrainConfig:
    """The YAML config for ``algo`` (or the file at ``path``), with ``overrides`` applied.

    Overrides that are None are ignored, so CLI flags left unset keep the file's value.
    An ``algo`` that contradicts the file's ``algo`` is a ConfigMismatch.
    """
    if algo is not None:
        require_choice("train", "algo", algo, ALGOS)
    cfg_path = Path(path) if path is not None else CONFIG_DIR / f"{algo or 'ppo'}.yaml"
    if not cfg_path.is_file():
        raise ValueError(f"training config {str(cfg_path)!r} does not exist")
    data = read_yaml_mapping(cfg_path, "training config")
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(str(k) for k in set(data) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {cfg_path}; valid keys: {sorted(known)}")
    if algo is not None and "algo" in data and data["algo"] != algo:
        raise ConfigMismatch(
            f"--algo {algo} contradicts {cfg_path}, which configures algo {data['algo']!r}"
        )
    data.setdefault("algo", algo or "ppo")
    data.update({k: v for k, v in overrides.items() if v is not None})
    return TrainConfig(**data)


# --------------------------------------------------------------------------- environments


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


# --------------------------------------------------------------------------- checkpoints


@dataclass(frozen=True)
class Checkpoint:
    """A complete checkpoint directory and the step count it holds."""

    path: Path
    steps: int


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _model_params(model: Any) -> dict[str, Any]:
    """Every state_dict SB3 saves for ``model`` (networks and optimizers), plus its loose
    tensors (SAC's entropy coefficient), as plain tensors and numbers."""
    params: dict[str, Any] = dict(model.get_parameters())
    _, variables = model._get_torch_save_params()
    for name in variables:
        obj = model
        for part in name.split("."):
            obj = getattr(obj, part)
        params[f"tensor:{name}"] = obj.detach().clone()
    return params


def _restore_params(model: Any, params: Mapping[str, Any]) -> None:
    state_dicts = {k: v for k, v in params.items() if not k.startswith("tensor:")}
    model.set_parameters(state_dicts, exact_match=True, device="cpu")
    import torch

    for key, value in params.items():
        if key.startswith("tensor:"):
            obj = model
            for part in key[len("tensor:"):].split("."):
                obj = getattr(obj, part)
            with torch.no_grad():
                obj.copy_(value)


def save_checkpoint(out_dir: str | Path, model: Any, venv: Any, algo: str) -> Checkpoint:
    """Write one checkpoint unit: model + optimizers + VecNormalize statistics + step count.

    The files go into a temporary directory beside the others, which is renamed
    into place only when all of them are written and synced.
    """
    import torch

    from controller import policy_io

    ckpt_root = Path(out_dir) / CHECKPOINT_DIR
    ckpt_root.mkdir(parents=True, exist_ok=True)
    steps = int(model.num_timesteps)
    final = ckpt_root / f"step_{steps:012d}"
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-step_{steps:012d}-", dir=ckpt_root))
    try:
        params_path = tmp / CHECKPOINT_PARAMS
        with open(params_path, "wb") as f:
            torch.save(_model_params(model), f)
            f.flush()
            os.fsync(f.fileno())
        stats_text = json.dumps(policy_io.stats_to_json(venv), indent=1)
        state = {
            "format": CHECKPOINT_FORMAT,
            "algo": algo,
            "num_timesteps": steps,
            "episode_num": int(getattr(model, "_episode_num", 0)),
            "files": {
                CHECKPOINT_PARAMS: policy_io.sha256_file(params_path),
                CHECKPOINT_STATS: policy_io.sha256_bytes(stats_text.encode()),
            },
        }
        for name, text in ((CHECKPOINT_STATS, stats_text), (CHECKPOINT_STATE, json.dumps(state))):
            with open(tmp / name, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
        _fsync_dir(tmp)
        if final.exists():  # the same step saved again (e.g. the final save after a periodic one)
            old = Path(tempfile.mkdtemp(prefix=".old-", dir=ckpt_root))
            os.replace(final, old / final.name)
            os.replace(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, final)
        _fsync_dir(ckpt_root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return Checkpoint(final, steps)


def _check_checkpoint(path: Path) -> int:
    """The step count of a whole checkpoint; a ValueError saying what is wrong otherwise."""
    from controller import policy_io

    try:
        state = json.loads((path / CHECKPOINT_STATE).read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"unreadable {CHECKPOINT_STATE}: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{CHECKPOINT_STATE} does not declare {CHECKPOINT_FORMAT!r}")
    files = state.get("files")
    if not isinstance(files, dict):
        raise ValueError(f"{CHECKPOINT_STATE} lists no files")
    for name in (CHECKPOINT_PARAMS, CHECKPOINT_STATS):
        f = path / name
        if not f.is_file():
            raise ValueError(f"{name} is missing")
        if policy_io.sha256_file(f) != files.get(name):
            raise ValueError(f"{name} is truncated or corrupt (digest mismatch)")
    steps = state.get("num_timesteps")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ValueError(f"{CHECKPOINT_STATE} has a bad num_timesteps {steps!r}")
    return steps


def latest_checkpoint(out_dir: str | Path) -> Checkpoint | None:
    """The newest complete checkpoint under ``out_dir/checkpoints``, or None.

    A checkpoint that fails its digests (truncated by a full disk, half-copied)
    is skipped with a warning, and the next older one is used.
    """
    ckpt_root = Path(out_dir) / CHECKPOINT_DIR
    found = []
    for p in ckpt_root.glob("step_*"):
        m = re.fullmatch(r"step_(\d+)", p.name)
        if m and p.is_dir():
            found.append((int(m.group(1)), p))
    for _, p in sorted(found, reverse=True):
        try:
            steps = _check_checkpoint(p)
        except ValueError as exc:
            warnings.warn(f"skipping checkpoint {p}: {exc}", stacklevel=2)
            continue
        return Checkpoint(p, steps)
    return None


def load_checkpoint_into(ckpt: Checkpoint, model: Any, venv: Any) -> None:
    """Restore a checkpoint unit into a freshly built ``model`` and its VecNormalize ``venv``."""
    import torch

    from controller import policy_io

    params = torch.load(ckpt.path / CHECKPOINT_PARAMS, map_location="cpu", weights_only=True)
    _restore_params(model, params)
    policy_io.apply_stats(venv, json.loads((ckpt.path / CHECKPOINT_STATS).read_text()))
    state = json.loads((ckpt.path / CHECKPOINT_STATE).read_text())
    model.num_timesteps = int(state["num_timesteps"])
    model._episode_num = int(state.get("episode_num", 0))


# --------------------------------------------------------------------------- the run


def git_revision() -> str:
    """The repository's HEAD commit, with "-dirty" for uncommitted changes."""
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


def versions() -> dict[str, str]:
    """The versions of python and the learning libraries, for the metadata."""
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
    }


def read_run(out_dir: str | Path) -> dict[str, Any]:
    """The ``run.json`` of a run directory (what ``--resume`` continues)."""
    d = Path(out_dir)
    if not d.exists():
        raise FileNotFoundError(f"--resume {d} does not exist")
    if not d.is_dir():
        raise NotADirectoryError(f"--resume {d} is a file, not a training run directory")
    path = d / RUN_FILE
    if not path.is_file():
        raise ValueError(f"--resume {d} is not a training run directory (it has no {RUN_FILE})")
    try:
        run = json.loads(path.read_text())
        config = TrainConfig(**run["config"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path} is damaged: {exc}") from None
    run["config"] = config
    return run


def _prepare_fresh_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} exists and is not a directory")
    entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if entries and not force:
        listed = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        raise ValueError(
            f"--out {out} is not empty ({listed}); pass --resume to continue that run "
            "or --force to start over"
        )
    for name in RUN_ARTEFACTS if force else ():
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()
    out.mkdir(parents=True, exist_ok=True)


class _SigintFlag:
    """SIGINT sets a flag (the run stops at its next step); a second SIGINT interrupts."""

    def __init__(self) -> None:
        self.raised = False
        self._previous: Any = None

    def __enter__(self) -> _SigintFlag:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.raised:
            raise KeyboardInterrupt
        self.raised = True

    def __exit__(self, *exc: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _run_callback(save: Any, freq: int, start: int, stop: _SigintFlag):
    from stable_baselines3.common.callbacks import BaseCallback

    class _Checkpoints(BaseCallback):
        """Saves a checkpoint every ``freq`` steps at a rollout's start (after the previous
        update, so the unit is consistent) and stops the run on SIGINT."""

        def __init__(self) -> None:
            super().__init__()
            self.last = start

        def _on_rollout_start(self) -> None:
            if self.num_timesteps - self.last >= freq:
                save()
                self.last = self.num_timesteps

        def _on_step(self) -> bool:
            return not stop.raised

    return _Checkpoints()


def _build_model(config: TrainConfig, venv: Any, out: Path, verbose: int):
    import torch

    kwargs = dict(config.policy_kwargs)
    if isinstance(kwargs.get("activation_fn"), str):
        kwargs["activation_fn"] = getattr(torch.nn, kwargs["activation_fn"])
    return _algo_class(config.algo)(
        config.policy,
        venv,
        seed=config.seed,
        device="cpu",
        verbose=verbose,
        tensorboard_log=str(out / "tb"),
        policy_kwargs=kwargs,
        **config.hyperparams,
    )


def open_run(out_dir: str | Path, *, resume: bool, force: bool) -> tuple[dict, Checkpoint | None]:
    """Check the run directory before any work: (run record so far, checkpoint to resume).

    A fresh run refuses a non-empty directory unless ``force`` (which clears the
    old run's files); ``resume`` needs the run's ``run.json`` and a complete checkpoint.
    """
    out = Path(out_dir)
    if resume:
        run_info = read_run(out)
        ckpt = latest_checkpoint(out)
        if ckpt is None:
            raise ValueError(f"--resume: no complete checkpoint under {out / CHECKPOINT_DIR}")
        return run_info, ckpt
    _prepare_fresh_dir(out, force)
    return {"started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}, None


def train(
    config: TrainConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
    verbose: int = 0,
) -> Path:
    """Train (or resume) and write the plain-weights policy to ``out_dir``.

    Returns the path of the final ``metadata.json``. A fresh run refuses a
    non-empty ``out_dir`` unless ``force`` (which clears the old run's files);
    ``resume`` continues from the newest complete checkpoint. SIGINT saves a
    checkpoint and raises ``train.cli.Interrupted``.
    """
    run_info, ckpt = open_run(out_dir, resume=resume, force=force)
    return run_training(config, Path(out_dir), run_info, ckpt, progress_bar=progress_bar,
                        command=command, verbose=verbose)


def run_training(
    config: TrainConfig,
    out: Path,
    run_info: dict[str, Any],
    ckpt: Checkpoint | None,
    *,
    progress_bar: bool = True,
    command: str | None = None,
    verbose: int = 0,
) -> Path:
    """The work of ``train`` once ``open_run`` has accepted the directory."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from controller import policy_io
    from train.atomic_io import atomic_write_json
    from train.cli import Interrupted
    from train.policy_export import save_policy_dir

    torch.set_num_threads(1)  # small MLPs: threads cost more than they give here
    start = time.perf_counter()
    previous_wall = float(run_info.get("wall_time_s", 0.0)) if ckpt is not None else 0.0
    this_command = command or " ".join(sys.argv)
    if "command" in run_info:  # a resume: the run's command stays the one that started it
        run_info["resume_commands"] = [*run_info.get("resume_commands", []), this_command]
    run_info.update(
        status="running",
        command=run_info.get("command", this_command),
        git_revision=git_revision(),
        config=dataclasses.asdict(config),
        versions=versions(),
        machine=f"{platform.machine()}, {os.cpu_count()} cores",
        resumed_from_steps=ckpt.steps if ckpt else None,
        wall_time_s=previous_wall,
    )

    def write_run(**changes: Any) -> None:
        run_info.update(changes)
        atomic_write_json(out / RUN_FILE, run_info, indent=2, default=str)

    # The config reaches RadarBrakeEnv and SB3 here; what they reject (some with
    # TypeError or a bare assert) is a bad config, reported as one ValueError.
    try:
        venv = VecNormalize(
            make_vec_env(config), gamma=config.hyperparams.get("gamma", 0.99), **config.normalize
        )
    except TypeError as exc:
        raise ValueError(f"TrainConfig.env_kwargs/normalize do not fit: {exc}") from None
    try:
        model = _build_model(config, venv, out, verbose)
    except (TypeError, AssertionError) as exc:
        venv.close()
        raise ValueError(
            f"TrainConfig.hyperparams/policy_kwargs do not fit {config.algo}: {exc}"
        ) from None
    if ckpt is not None:
        try:
            load_checkpoint_into(ckpt, model, venv)
        except (RuntimeError, KeyError, ValueError) as exc:
            venv.close()
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
            raise ValueError(
                f"checkpoint {ckpt.path} does not fit the run's config: {first}"
            ) from None

    def save() -> None:
        save_checkpoint(out, model, venv, config.algo)
        write_run(wall_time_s=round(previous_wall + time.perf_counter() - start, 1),
                  checkpoint_steps=int(model.num_timesteps))

    try:
        eval_env, n_eval = _make_eval_env(config)
    except TypeError as exc:
        venv.close()
        raise ValueError(f"TrainConfig.env_kwargs/eval_scenarios do not fit: {exc}") from None
    eval_env = VecNormalize(
        eval_env, training=False, norm_reward=False, clip_obs=config.normalize.get("clip_obs", 10.0)
    )
    per_call = max(config.n_envs, 1)  # EvalCallback counts vectorised steps
    # Everything accepted the config: the run starts, and says so before it learns.
    write_run()
    try:
        with _SigintFlag() as stop:
            callbacks = CallbackList([
                _run_callback(save, config.checkpoint_freq, int(model.num_timesteps), stop),
                EvalCallback(
                    eval_env,
                    n_eval_episodes=n_eval,
                    eval_freq=max(config.eval_freq // per_call, 1),
                    log_path=str(out / "eval"),
                    deterministic=True,
                    verbose=verbose,
                ),
            ])
            remaining = config.timesteps - model.num_timesteps
            if remaining > 0:
                model.learn(
                    total_timesteps=remaining,
                    callback=callbacks,
                    progress_bar=progress_bar,
                    reset_num_timesteps=ckpt is None,
                    tb_log_name=config.algo,
                )
            save()
            if stop.raised:
                write_run(status="interrupted")
                raise Interrupted(
                    f"saved a checkpoint at step {model.num_timesteps}; continue with "
                    f"radarbrake train --resume {out}"
                )
    finally:
        venv.close()
        eval_env.close()

    metadata = {
        **{k: run_info[k] for k in ("command", "git_revision", "versions", "machine")},
        "seed": config.seed,
        "timesteps": int(model.num_timesteps),
        "n_envs": config.n_envs,
        "training_distribution": config.env_kwargs,
        "eval_scenarios": list(config.eval_scenarios),
        "config": dataclasses.asdict(config),
        "wall_time_s": round(previous_wall + time.perf_counter() - start, 1),
        "resumed_from_steps": ckpt.steps if ckpt else None,
    }
    path = save_policy_dir(out, model, policy_io.stats_to_json(venv), config.algo, metadata)
    write_run(status="finished", wall_time_s=metadata["wall_time_s"],
              timesteps=metadata["timesteps"])
    return path


# --------------------------------------------------------------------------- command line


def add_arguments(parser) -> None:
    """``radarbrake train`` flags; unset flags keep the YAML config's values."""
    from train.cli import non_negative_int, positive_int

    parser.add_argument(
        "--algo", choices=(*ALGOS, "dagger"), default=None,
        help="algorithm (default ppo); dagger distils the true oracle into a radar-only "
        "student (train/distill.py, config train/configs/dagger.yaml)",
    )
    parser.add_argument(
        "--config", default=None, help="YAML config (default train/configs/<algo>.yaml)"
    )
    parser.add_argument(
        "--timesteps", type=positive_int, default=None, help="total environment steps"
    )
    parser.add_argument("--n-envs", type=positive_int, default=None, help="parallel envs")
    parser.add_argument("--seed", type=non_negative_int, default=None, help="random seed")
    parser.add_argument("--out", default=None, help="output directory (default runs/policy)")
    parser.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="continue the run in DIR from its newest complete checkpoint, with its own config "
        "(--timesteps may extend it)",
    )
    parser.add_argument(
        "--force", action="store_true", help="start a fresh run in a non-empty --out (clears it)"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument(
        "--init-from", metavar="DIR", default=None,
        help="with --algo ppo: fine-tune the plain-weights student in DIR on the env's reward "
        "(train/finetune.py, config train/configs/ppo_finetune.yaml)",
    )


def _config_from_args(args) -> TrainConfig:
    from train.cli import UsageError

    if args.resume is None:
        try:
            return load_config(
                args.algo, args.config, timesteps=args.timesteps, n_envs=args.n_envs,
                seed=args.seed,
            )
        except ConfigMismatch as exc:
            raise UsageError(str(exc)) from None
    if args.out is not None or args.force:
        raise UsageError("--resume DIR continues the run in DIR: drop --out/--force")
    given = [flag for flag, v in (("--config", args.config), ("--n-envs", args.n_envs),
                                  ("--seed", args.seed)) if v is not None]
    if given:
        raise UsageError(
            f"--resume continues the run's recorded config; {', '.join(given)} cannot change it"
        )
    config = read_run(args.resume)["config"]
    if args.algo is not None and args.algo != config.algo:
        raise UsageError(f"--algo {args.algo} contradicts the resumed run's algo {config.algo!r}")
    if args.timesteps is not None:
        config = dataclasses.replace(config, timesteps=args.timesteps)
    return config


def _is_finetune(args) -> bool:
    """``--init-from``, or a ``--config`` with an ``init_from`` key: a PPO fine-tuning run."""
    from train.cli import UsageError

    if getattr(args, "init_from", None) is not None:
        if args.algo not in (None, "ppo"):
            raise UsageError(f"--init-from fine-tunes with ppo, not --algo {args.algo}")
        return True
    if args.config is not None and Path(args.config).is_file():
        return "init_from" in read_yaml_mapping(Path(args.config), "training config")
    return False


def run(args) -> int:
    from train.cli import prepare_out_dir

    file_algo = None
    if args.algo is None and args.config is not None and Path(args.config).is_file():
        file_algo = read_yaml_mapping(Path(args.config), "training config").get("algo")
    if _is_finetune(args):
        from train import finetune

        return finetune.run(args)
    if "dagger" in (args.algo, file_algo):
        from train import distill

        return distill.run(args)
    out = Path(args.resume or args.out or "runs/policy")
    config = _config_from_args(args)
    if not args.resume:
        prepare_out_dir(out)
    command = "radarbrake " + " ".join(getattr(args, "argv", sys.argv[1:]))
    path = train(
        config,
        out,
        resume=bool(args.resume),
        force=args.force,
        progress_bar=not args.no_progress,
        command=command,
    )
    print(f"wrote {out / 'policy.pt'}, {out / 'vecnormalize.json'} and {path}")
    return 0
