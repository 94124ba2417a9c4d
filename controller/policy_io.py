"""The plain-weights policy format: what a shipped or trained policy is on disk.

A policy directory holds three files, and nothing in them is unpickled:

- ``policy.pt``: the SB3 policy's ``state_dict`` (tensors only), read with
  ``torch.load(weights_only=True)``;
- ``vecnormalize.json``: the VecNormalize statistics (obs mean/var/count, the
  return statistics, clip, epsilon, gamma, which parts are normalised);
- ``metadata.json``: ``format``, the file names and their SHA-256 digests, and
  ``policy``: the algorithm, the policy constructor's keyword arguments and the
  observation/action spaces, from which the SB3 policy is rebuilt. Training
  adds the command, the git revision and the run's config.

The digests tie the three files together: a directory whose files were
written by different runs (an interrupted write) is refused, not mixed.

This module only turns models into plain data and back; writing the files
atomically is the trainer's job (``train.policy_export``), reading them is
``controller.learned.LearnedController.load``'s.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "radarbrake-policy/1"
WEIGHTS_FILE = "policy.pt"
STATS_FILE = "vecnormalize.json"
METADATA_FILE = "metadata.json"
ALGOS = ("ppo", "sac")

#: Activation functions a policy may name (torch.nn classes, by name; nothing else is imported).
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid")


class PolicyFormatError(ValueError):
    """A policy file is missing, malformed or inconsistent with its metadata."""


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | Path) -> str:
    return sha256_bytes(Path(path).read_bytes())


# --------------------------------------------------------------------------- spaces


def box_to_json(space: Any) -> dict[str, Any]:
    """A gymnasium ``Box`` as plain lists (infinite bounds as the strings "inf"/"-inf")."""
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        raise PolicyFormatError(f"only Box spaces are supported, got {type(space).__name__}")

    def bound(a: np.ndarray) -> list[Any]:
        return [float(v) if np.isfinite(v) else ("inf" if v > 0 else "-inf") for v in a.ravel()]

    return {
        "shape": list(space.shape),
        "dtype": str(space.dtype),
        "low": bound(space.low),
        "high": bound(space.high),
    }


def box_from_json(d: Any, what: str) -> Any:
    """Inverse of ``box_to_json``; a malformed entry is a PolicyFormatError naming ``what``."""
    from gymnasium import spaces

    try:
        shape = tuple(int(n) for n in d["shape"])
        dtype = np.dtype(str(d["dtype"]))
        if dtype.kind != "f":
            raise ValueError(f"dtype {dtype} is not a float type")
        low = np.array([float(v) for v in d["low"]], dtype=dtype).reshape(shape)
        high = np.array([float(v) for v in d["high"]], dtype=dtype).reshape(shape)
        return spaces.Box(low, high, shape=shape, dtype=dtype)
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyFormatError(f"metadata policy.{what} is malformed: {exc}") from None


# --------------------------------------------------------------------------- the policy


def policy_record(model: Any, algo: str) -> dict[str, Any]:
    """Everything needed to rebuild ``model.policy`` (an SB3 PPO or SAC model) as JSON."""
    if algo not in ALGOS:
        raise PolicyFormatError(f"algo must be one of {ALGOS}, got {algo!r}")
    kwargs = dict(model.policy_kwargs)
    if algo == "ppo":
        kwargs.setdefault("use_sde", bool(model.use_sde))
    act = kwargs.get("activation_fn")
    if act is not None:
        name = getattr(act, "__name__", str(act))
        if name not in ACTIVATIONS:
            raise PolicyFormatError(f"policy_kwargs.activation_fn {name!r} is not in {ACTIVATIONS}")
        kwargs["activation_fn"] = name
    try:
        json.dumps(kwargs)
    except TypeError as exc:
        raise PolicyFormatError(f"policy_kwargs must be plain JSON data: {exc}") from None
    return {
        "algo": algo,
        "policy_class": type(model.policy).__name__,
        "policy_kwargs": kwargs,
        "observation_space": box_to_json(model.observation_space),
        "action_space": box_to_json(model.action_space),
    }


def build_policy(record: Mapping[str, Any], device: str = "cpu") -> Any:
    """A fresh SB3 policy (random weights) from ``policy_record``'s output."""
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    if not isinstance(record, Mapping):
        raise PolicyFormatError(f"metadata 'policy' must be a mapping, got {record!r}")
    algo = record.get("algo")
    classes = {"ppo": ActorCriticPolicy, "sac": SACPolicy}
    if algo not in classes:
        raise PolicyFormatError(f"metadata policy.algo must be one of {ALGOS}, got {algo!r}")
    kwargs = dict(record.get("policy_kwargs") or {})
    if "activation_fn" in kwargs:
        name = kwargs["activation_fn"]
        if name not in ACTIVATIONS:
            raise PolicyFormatError(
                f"metadata policy.policy_kwargs.activation_fn {name!r} is not in {ACTIVATIONS}"
            )
        kwargs["activation_fn"] = getattr(torch.nn, name)
    obs_space = box_from_json(record.get("observation_space"), "observation_space")
    act_space = box_from_json(record.get("action_space"), "action_space")
    try:
        policy = classes[algo](obs_space, act_space, lambda _: 0.0, **kwargs)
    except TypeError as exc:
        raise PolicyFormatError(f"metadata policy.policy_kwargs do not fit {algo}: {exc}") from None
    return policy.to(device)


def state_dict_bytes(policy: Any) -> bytes:
    """``torch.save`` of the policy's state_dict, as bytes (tensors only)."""
    import torch

    buf = io.BytesIO()
    torch.save(policy.state_dict(), buf)
    return buf.getvalue()


def load_weights(path: str | Path, device: str = "cpu") -> dict[str, Any]:
    """A state_dict read with ``weights_only=True``; anything else is a PolicyFormatError."""
    import pickle

    import torch

    try:
        sd = torch.load(Path(path), map_location=device, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PolicyFormatError(f"{path} is not a torch weights file: {first}") from None
    if not isinstance(sd, Mapping) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        raise PolicyFormatError(f"{path} does not hold a state_dict of tensors")
    return dict(sd)


# --------------------------------------------------------------------------- statistics


def _rms_to_json(rms: Any) -> dict[str, Any]:
    return {
        "mean": np.asarray(rms.mean, dtype=np.float64).ravel().tolist(),
        "var": np.asarray(rms.var, dtype=np.float64).ravel().tolist(),
        "count": float(rms.count),
    }


def stats_to_json(venv: Any) -> dict[str, Any]:
    """A VecNormalize's statistics and settings as plain JSON data (float64, exact)."""
    if getattr(venv, "norm_obs_keys", None):
        raise PolicyFormatError("dict observations are not supported")
    return {
        "norm_obs": bool(venv.norm_obs),
        "norm_reward": bool(venv.norm_reward),
        "clip_obs": float(venv.clip_obs),
        "clip_reward": float(venv.clip_reward),
        "gamma": float(venv.gamma),
        "epsilon": float(venv.epsilon),
        "obs_rms": _rms_to_json(venv.obs_rms),
        "ret_rms": _rms_to_json(venv.ret_rms),
    }


def apply_stats(venv: Any, stats: Mapping[str, Any]) -> None:
    """Restore ``stats_to_json``'s output into a VecNormalize of the same shape (for resume)."""
    for key in ("norm_obs", "norm_reward"):
        setattr(venv, key, bool(stats[key]))
    for key in ("clip_obs", "clip_reward", "gamma", "epsilon"):
        setattr(venv, key, float(stats[key]))
    for name in ("obs_rms", "ret_rms"):
        rms = getattr(venv, name)
        mean = np.asarray(stats[name]["mean"], dtype=np.float64).reshape(np.shape(rms.mean))
        var = np.asarray(stats[name]["var"], dtype=np.float64).reshape(np.shape(rms.var))
        rms.mean, rms.var, rms.count = mean, var, float(stats[name]["count"])


def parse_stats(stats: Any, obs_shape: tuple[int, ...], where: str) -> dict[str, Any]:
    """Validated statistics: obs mean/var of ``obs_shape``, finite, var >= 0, clip/eps > 0."""
    if not isinstance(stats, Mapping):
        raise PolicyFormatError(f"{where} must hold a JSON object")
    try:
        norm_obs = stats["norm_obs"]
        clip_obs, epsilon = float(stats["clip_obs"]), float(stats["epsilon"])
        mean = np.asarray(stats["obs_rms"]["mean"], dtype=np.float64)
        var = np.asarray(stats["obs_rms"]["var"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyFormatError(f"{where} is malformed: missing or bad {exc}") from None
    if not isinstance(norm_obs, bool):
        raise PolicyFormatError(f"{where}: norm_obs must be true or false, got {norm_obs!r}")
    n = int(np.prod(obs_shape))
    if mean.shape != (n,) or var.shape != (n,):
        raise PolicyFormatError(
            f"{where}: obs_rms mean/var have {mean.size}/{var.size} values, the policy observes {n}"
        )
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)):
        raise PolicyFormatError(f"{where}: obs_rms mean/var must be finite with var >= 0")
    if not (np.isfinite(clip_obs) and clip_obs > 0 and np.isfinite(epsilon) and epsilon > 0):
        raise PolicyFormatError(f"{where}: clip_obs and epsilon must be finite and > 0")
    return {
        "norm_obs": norm_obs,
        "mean": mean.reshape(obs_shape),
        "var": var.reshape(obs_shape),
        "clip_obs": clip_obs,
        "epsilon": epsilon,
    }


# --------------------------------------------------------------------------- a directory


def is_plain_policy_dir(path: str | Path) -> bool:
    """True when ``path`` is a directory whose metadata.json declares this format."""
    meta = Path(path) / METADATA_FILE
    if not meta.is_file():
        return False
    try:
        return json.loads(meta.read_text()).get("format") == FORMAT
    except (ValueError, AttributeError, OSError):
        return False


def read_policy_dir(path: str | Path, device: str = "cpu") -> tuple[Any, dict[str, Any], dict]:
    """(SB3 policy with its weights, parsed statistics, metadata) of a plain policy directory.

    Nothing is unpickled: the weights are read with ``weights_only=True``, the
    rest is JSON. The files must match the digests recorded in the metadata.
    """
    d = Path(path)
    meta_file = d / METADATA_FILE
    try:
        meta = json.loads(meta_file.read_text())
    except FileNotFoundError:
        raise PolicyFormatError(f"{d} has no {METADATA_FILE}") from None
    except (ValueError, OSError) as exc:
        raise PolicyFormatError(f"{meta_file} is not valid JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise PolicyFormatError(f"{meta_file} does not declare format {FORMAT!r}")
    files = meta.get("files")
    if not isinstance(files, Mapping) or not {WEIGHTS_FILE, STATS_FILE} <= set(files):
        raise PolicyFormatError(f"{meta_file}: 'files' must list {WEIGHTS_FILE} and {STATS_FILE}")
    for name in (WEIGHTS_FILE, STATS_FILE):
        f = d / name
        if not f.is_file():
            raise PolicyFormatError(f"{d} is missing {name}")
        if sha256_file(f) != files[name]:
            raise PolicyFormatError(
                f"{f} does not match the digest in {METADATA_FILE} (an interrupted or mixed write)"
            )
    policy = build_policy(meta.get("policy"), device=device)
    sd = load_weights(d / WEIGHTS_FILE, device=device)
    try:
        policy.load_state_dict(sd, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise PolicyFormatError(
            f"{d / WEIGHTS_FILE} does not fit the recorded policy: {first}"
        ) from None
    policy.set_training_mode(False)
    try:
        raw_stats = json.loads((d / STATS_FILE).read_text())
    except ValueError as exc:
        raise PolicyFormatError(f"{d / STATS_FILE} is not valid JSON: {exc}") from None
    stats = parse_stats(raw_stats, tuple(policy.observation_space.shape), str(d / STATS_FILE))
    return policy, stats, meta


__all__ = [
    "FORMAT",
    "WEIGHTS_FILE",
    "STATS_FILE",
    "METADATA_FILE",
    "PolicyFormatError",
    "box_to_json",
    "box_from_json",
    "policy_record",
    "build_policy",
    "state_dict_bytes",
    "load_weights",
    "stats_to_json",
    "apply_stats",
    "parse_stats",
    "is_plain_policy_dir",
    "read_policy_dir",
    "sha256_bytes",
    "sha256_file",
]
