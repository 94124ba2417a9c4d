"""A trained stable-baselines3 policy behind the controller interface.

``LearnedController.load(path)`` takes the policy (.zip, PPO or SAC) and the
VecNormalize statistics (.pkl) it was trained with. The statistics are frozen
(``training=False``, ``norm_reward=False``) and applied by hand each step,
exactly as VecNormalize does::

    obs_n = clip((obs - obs_rms.mean) / sqrt(obs_rms.var + epsilon), -clip_obs, clip_obs)

so acting needs no VecEnv. Actions are deterministic (the policy's mean) and
clipped to the action space [-1, 1].

``path`` is either the .zip itself (the statistics then come from
``vecnormalize_path`` or the single .pkl beside it) or a directory holding a
model and its statistics: ``metadata.json`` may name them ("model",
"vecnormalize", "algo"); otherwise ``model.zip``/``policy.zip``/the only .zip
and ``vecnormalize.pkl``/the only .pkl are used. The algorithm comes from
``algo``, then the metadata, then the policy class recorded in the .zip
(``stable_baselines3.sac.policies`` is SAC, an actor-critic policy with PPO's
clip range is PPO), and as a last resort each of PPO and SAC is tried.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from controller.base import Controller
from radar.validation import require_choice, require_positive

ALGOS = ("ppo", "sac")


def _algo_class(algo: str) -> Any:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def detect_algo(model_path: str | Path) -> str | None:
    """ "ppo" or "sac" from the policy class saved in the .zip; None if unclear."""
    try:
        with zipfile.ZipFile(model_path) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if module.startswith("stable_baselines3.sac"):
        return "sac"
    if module == "stable_baselines3.common.policies" and "clip_range" in data:
        return "ppo"
    return None


def _only(directory: Path, pattern: str, preferred: tuple[str, ...]) -> Path | None:
    for name in preferred:
        if (directory / name).is_file():
            return directory / name
    found = sorted(directory.glob(pattern))
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        names = ", ".join(p.name for p in found)
        raise ValueError(f"LearnedController.path {directory} holds several {pattern}: {names}")
    return None


def resolve_files(
    path: str | Path, vecnormalize_path: str | Path | None = None
) -> tuple[Path, Path | None, dict[str, Any]]:
    """(model .zip, statistics .pkl or None, metadata) for a file or directory ``path``."""
    p = Path(path)
    meta: dict[str, Any] = {}
    if p.is_dir():
        meta_file = p / "metadata.json"
        if meta_file.is_file():
            meta = json.loads(meta_file.read_text())
        model = (
            p / meta["model"] if "model" in meta else _only(p, "*.zip", ("model.zip", "policy.zip"))
        )
        stats = (
            p / meta["vecnormalize"]
            if "vecnormalize" in meta
            else _only(p, "*.pkl", ("vecnormalize.pkl",))
        )
    elif p.is_file():
        model = p
        stats = _only(p.parent, "*.pkl", (p.stem + "_vecnormalize.pkl", "vecnormalize.pkl"))
    else:
        raise ValueError(f"LearnedController.path {p} is neither a .zip file nor a directory")
    if model is None or not model.is_file():
        raise ValueError(f"LearnedController.path {p}: no policy .zip found")
    if vecnormalize_path is not None:
        stats = Path(vecnormalize_path)
    if stats is not None and not stats.is_file():
        raise ValueError(f"LearnedController.vecnormalize_path {stats} does not exist")
    return model, stats, meta


class LearnedController(Controller):
    """Acts with a trained SB3 policy on manually normalised observations."""

    name = "learned"

    def __init__(
        self,
        model: Any,
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        algo: str = "ppo",
    ) -> None:
        super().__init__()
        self.model = model
        self.algo = str(require_choice("LearnedController", "algo", algo, ALGOS))
        self.clip_obs = require_positive("LearnedController", "clip_obs", clip_obs)
        self.epsilon = require_positive("LearnedController", "epsilon", epsilon)
        shape = tuple(model.observation_space.shape)
        if (obs_mean is None) != (obs_var is None):
            raise ValueError("LearnedController needs both obs_mean and obs_var, or neither")
        if obs_mean is not None:
            mean = np.asarray(obs_mean, dtype=np.float64)
            var = np.asarray(obs_var, dtype=np.float64)
            if mean.shape != shape or var.shape != shape:
                raise ValueError(
                    f"LearnedController.obs_mean/obs_var have shapes {mean.shape}/{var.shape}, "
                    f"the policy observes {shape}"
                )
            if np.any(var < 0) or not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var))):
                raise ValueError("LearnedController.obs_var must be finite and >= 0")
            self._mean: np.ndarray | None = mean
            self._scale: np.ndarray | None = 1.0 / np.sqrt(var + self.epsilon)
        else:
            self._mean = None
            self._scale = None
        self.source: dict[str, Any] = {}

    @classmethod
    def load(
        cls,
        path: str | Path,
        vecnormalize_path: str | Path | None = None,
        algo: str | None = None,
        normalize: bool = True,
        device: str = "cpu",
    ) -> LearnedController:
        """A controller from a saved model and its VecNormalize statistics (module docstring).

        ``normalize=False`` acts on raw observations (for a policy trained without
        VecNormalize); otherwise missing statistics are an error.
        """
        model_path, stats_path, meta = resolve_files(path, vecnormalize_path)
        candidates: list[str]
        chosen = algo or meta.get("algo") or detect_algo(model_path)
        if chosen is not None:
            chosen = str(chosen).lower()
            require_choice("LearnedController", "algo", chosen, ALGOS)
            candidates = [chosen]
        else:
            candidates = list(ALGOS)
        model, used, errors = None, None, []
        for name in candidates:
            try:
                model = _algo_class(name).load(str(model_path), device=device)
                used = name
                break
            except Exception as exc:  # noqa: BLE001 - try the next algorithm, report all
                errors.append(f"{name}: {exc}")
        if model is None or used is None:
            raise ValueError(f"LearnedController could not load {model_path}: {'; '.join(errors)}")

        mean = var = None
        clip_obs, epsilon = 10.0, 1e-8
        if normalize:
            if stats_path is None:
                raise ValueError(
                    f"LearnedController.vecnormalize_path: no VecNormalize .pkl found for "
                    f"{model_path}; pass vecnormalize_path or normalize=False"
                )
            with open(stats_path, "rb") as f:
                stats = pickle.load(f)
            stats.training = False
            stats.norm_reward = False
            if getattr(stats, "norm_obs", True):
                mean, var = stats.obs_rms.mean, stats.obs_rms.var
            clip_obs, epsilon = float(stats.clip_obs), float(stats.epsilon)
        out = cls(model, mean, var, clip_obs=clip_obs, epsilon=epsilon, algo=used)
        out.source = {
            "model": str(model_path),
            "vecnormalize": None if stats_path is None or not normalize else str(stats_path),
            "metadata": meta,
        }
        return out

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The frozen VecNormalize transform of one observation."""
        x = np.asarray(obs, dtype=np.float64).reshape(self.model.observation_space.shape)
        if self._mean is None or self._scale is None:
            return x.astype(np.float32)
        z = np.clip((x - self._mean) * self._scale, -self.clip_obs, self.clip_obs)
        return z.astype(np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The policy's deterministic action on the (normalised) observation alone."""
        action, _ = self.model.predict(self.normalize(obs), deterministic=True)
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(1), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"LearnedController: the policy returned a non-finite action {a}")
        # A learned policy has no separate warning channel; braking is its warning.
        self.warning = bool(a[0] > 0.0)
        return a
