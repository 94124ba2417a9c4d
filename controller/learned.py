"""A trained stable-baselines3 policy behind the controller interface.

``LearnedController.load(path)`` reads a policy directory in the plain-weights
format (``controller.policy_io``): the policy's state_dict (``policy.pt``,
read with ``torch.load(weights_only=True)``), the VecNormalize statistics
(``vecnormalize.json``) and ``metadata.json``, from which the SB3 policy is
rebuilt. Nothing is unpickled. The statistics are frozen and applied by hand
each step, exactly as VecNormalize does::

    obs_n = clip((obs - obs_rms.mean) / sqrt(obs_rms.var + epsilon), -clip_obs, clip_obs)

so acting needs no VecEnv. Actions are deterministic (the policy's mean) and
clipped to the action space [-1, 1]. A policy whose metadata names
``frame_lags`` acts on the observation stacked with the ones that many cycles
before (``FrameStack``; with ``action_feedback`` each frame also ends with the
policy's own previous brake share), kept by the controller and cleared by
``reset``. A policy whose metadata sets ``capability_input`` also reads the
brake limit the road gives as the car's own braking shows it
(``controller.capability.BrakeResponseEstimate``, fed with the observed
deceleration and the policy's own commands, never the road's friction; the
road shows only once the policy's demand saturates the tyres): the stacked
frames are followed by ``CAPABILITY_FEATURES``. A policy whose
metadata sets ``confirmed_tracks_only`` sees, like the rule controllers, only
the tracks that passed the tracker's M-of-N confirmation
(``confirmed_tracks``): a tentative track (one or two cycles of clutter, an
interference ghost) never reaches its input. ``PolicyInput`` builds that input
(the fine-tuning env, ``train.finetune``, uses it too). By default a
``BrakeHold`` keeps an automatic brake application on when the in-path object
it brakes for vanishes inside the radar's near range (``brake_hold=False``:
the policy alone).

An older pickled model (an SB3 ``.zip`` and a VecNormalize ``.pkl``) loads
only with ``trust_pickle=True`` (``--trust-pickle`` on the command line) and a
warning, since unpickling can run arbitrary code; ``radarbrake
convert-policy`` turns one into the plain format. For such a model ``path`` is
the .zip itself (the statistics then come from ``vecnormalize_path`` or the
single .pkl beside it) or a directory holding both; ``metadata.json`` may name
them ("model", "vecnormalize", "algo"). The algorithm comes from ``algo``,
then the metadata, then the policy class recorded in the .zip, and as a last
resort each of PPO and SAC is tried.
"""

from __future__ import annotations

import json
import pickle
import warnings
import zipfile
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controller import policy_io
from controller.base import Controller
from controller.capability import MIN_SHARE, BrakeResponseEstimate
from env.observation import (
    EGO_DECEL,
    EGO_SPEED,
    EMPTY_RANGE_M,
    FIELD,
    IN_PATH_HALF_WIDTH_M,
    N_EGO,
    N_TRACK_FIELDS,
    TTC_CAP_S,
)
from env.vehicle import VehicleCapability
from radar.validation import require_choice, require_int, require_positive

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


def _has_pickled_files(directory: Path) -> bool:
    return any(directory.glob("*.zip")) or any(directory.glob("*.pkl"))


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


#: The metadata key naming the frame lags a policy observes (absent: the current frame only).
FRAME_LAGS_KEY = "frame_lags"
#: The metadata key saying whether each frame ends with the policy's previous brake share.
ACTION_FEEDBACK_KEY = "action_feedback"
#: The metadata key saying whether the policy sees confirmed tracks only.
CONFIRMED_ONLY_KEY = "confirmed_tracks_only"
#: The metadata key saying whether the input ends with the brake-capability features.
CAPABILITY_INPUT_KEY = "capability_input"
#: What follows the stacked frames with ``capability_input``: the estimated brake limit as
#: a share of the nominal one (1 until the car has braked), and 1 once it is measured.
CAPABILITY_FEATURES = ("brake_limit_share", "brake_limit_measured")


def confirmed_tracks(obs: np.ndarray) -> np.ndarray:
    """The observation with only its confirmed tracks, in their threat order, in the first
    slots, and empty slots (``env.observation`` encoding) after them."""
    o = np.asarray(obs, dtype=np.float32).reshape(-1)
    slots = o[N_EGO:].reshape(-1, N_TRACK_FIELDS)
    keep = (slots[:, FIELD["present"]] > 0.5) & (slots[:, FIELD["confirmed"]] > 0.5)
    if keep.all():
        return o.copy()
    out = np.empty_like(o)
    out[:N_EGO] = o[:N_EGO]
    table = out[N_EGO:].reshape(-1, N_TRACK_FIELDS)
    n = int(keep.sum())
    table[:n] = slots[keep]
    table[n:] = 0.0
    table[n:, FIELD["range"]] = EMPTY_RANGE_M
    table[n:, FIELD["ttc"]] = TTC_CAP_S
    return out


def capability_features(estimate: BrakeResponseEstimate, obs: np.ndarray) -> np.ndarray:
    """``CAPABILITY_FEATURES`` after feeding ``estimate`` this cycle's observation (its
    measured deceleration and speed); the caller then reports its command with
    ``estimate.commanded``."""
    o = np.asarray(obs).reshape(-1)
    estimate.observe(float(o[EGO_DECEL]), float(o[EGO_SPEED]))
    return np.array([estimate.share, float(estimate.measured)], np.float32)


def policy_frame(obs: np.ndarray, previous_action: float, action_feedback: bool) -> np.ndarray:
    """One frame of a policy's input: the observation, and with ``action_feedback`` the
    brake share clip(a, 0, 1) the policy itself commanded the cycle before. Its own
    command is no ground truth, and against the measured deceleration it shows whether
    the road gives what was asked (it falls short once the tyres saturate), which the
    observation alone cannot."""
    frame = np.asarray(obs, dtype=np.float32).reshape(-1)
    if not action_feedback:
        return frame
    return np.append(frame, np.float32(min(max(previous_action, 0.0), 1.0)))


class FrameStack:
    """The policy's input: the current observation and the ones ``lags`` cycles before it.

    ``lags`` starts with 0 (the current frame); a lag reaching before the
    episode's first cycle repeats the first observation. The network sees the
    frames side by side, so it can read how ranges and range rates change (a
    braking lead, the car's own deceleration building up) from the radar alone.
    ``push(obs)`` adds this cycle's observation and returns the input vector;
    ``reset()`` starts a new episode.
    """

    def __init__(self, lags: Sequence[int] = (0,)) -> None:
        lags = tuple(int(n) for n in lags)
        if not lags or lags[0] != 0 or any(b <= a for a, b in zip(lags, lags[1:], strict=False)):
            raise ValueError(f"FrameStack.lags must start at 0 and increase, got {lags!r}")
        if lags[-1] > 1000:
            raise ValueError(f"FrameStack.lags must be at most 1000 cycles, got {lags[-1]}")
        self.lags = lags
        self._history: deque[np.ndarray] = deque(maxlen=lags[-1] + 1)

    @property
    def n_frames(self) -> int:
        return len(self.lags)

    def reset(self) -> None:
        self._history.clear()

    def push(self, obs: np.ndarray) -> np.ndarray:
        """This cycle's observation in; the stacked input (float32) out."""
        frame = np.asarray(obs, dtype=np.float32).reshape(-1)
        if self._history and self._history[-1].shape != frame.shape:
            raise ValueError(f"FrameStack: observation of shape {frame.shape} after "
                             f"{self._history[-1].shape}")
        if not self._history:
            self._history.extend([frame] * (self.lags[-1] + 1))
        else:
            self._history.append(frame)
        newest = len(self._history) - 1
        return np.concatenate([self._history[newest - lag] for lag in self.lags])

    def space(self, observation_space: Any, action_feedback: bool = False,
              capability_input: bool = False) -> Any:
        """The Box of the stacked input for an env ``observation_space`` (``policy_frame``),
        followed by ``CAPABILITY_FEATURES`` with ``capability_input``."""
        from gymnasium import spaces

        low = np.asarray(observation_space.low, np.float32).reshape(-1)
        high = np.asarray(observation_space.high, np.float32).reshape(-1)
        if action_feedback:
            low, high = np.append(low, np.float32(0.0)), np.append(high, np.float32(1.0))
        low, high = np.tile(low, self.n_frames), np.tile(high, self.n_frames)
        if capability_input:
            low = np.append(low, np.array([MIN_SHARE, 0.0], np.float32))
            high = np.append(high, np.array([1.0, 1.0], np.float32))
        return spaces.Box(low, high, dtype=np.float32)


def _metadata_flag(meta: dict, key: str, path: Path) -> bool:
    """A true/false key of a policy's metadata (absent: False); anything else is refused."""
    value = meta.get(key, False)
    if not isinstance(value, bool):
        raise policy_io.PolicyFormatError(
            f"{path / policy_io.METADATA_FILE}: {key} must be true or false, got {value!r}")
    return value


class PolicyInput:
    """What a learned policy reads, built cycle by cycle from the env's observations.

    The one home of the input a student acts on, shared by ``LearnedController``
    and the PPO fine-tuning env (``train.finetune``), so a policy trained on one
    acts the same in the other: with ``confirmed_only`` the tracks that passed the
    tracker's confirmation (``confirmed_tracks``), each frame with ``action_feedback``
    followed by the policy's previous brake share (``policy_frame``), the frames
    stacked over ``frame_lags`` (``FrameStack``) and, with ``capability_input``, the
    brake limit the car's own braking has shown (``capability_features``). Nothing in
    it reads ground truth. ``push(obs)`` returns the raw (unnormalised) input of this
    cycle; ``commanded(action)`` reports the action then taken.
    """

    def __init__(self, frame_lags: Sequence[int] = (0,), action_feedback: bool = False,
                 capability_input: bool = False, confirmed_only: bool = False,
                 capability: VehicleCapability | None = None,
                 cycle_time_s: float = 0.05) -> None:
        for name, value in (("action_feedback", action_feedback),
                            ("capability_input", capability_input),
                            ("confirmed_only", confirmed_only)):
            if not isinstance(value, bool):
                raise ValueError(f"PolicyInput.{name} must be a bool, got {value!r}")
        self.frames = FrameStack(frame_lags)
        self.action_feedback = action_feedback
        self.capability_input = capability_input
        self.confirmed_only = confirmed_only
        self.cycle_time_s = require_positive("PolicyInput", "cycle_time_s", cycle_time_s)
        self.capability = capability or VehicleCapability()
        self.brake_estimate = (BrakeResponseEstimate(self.capability, cycle_time_s)
                               if capability_input else None)
        self._previous_action = 0.0

    @property
    def n_extra(self) -> int:
        """Values after the stacked frames (``CAPABILITY_FEATURES`` or none)."""
        return len(CAPABILITY_FEATURES) if self.capability_input else 0

    def reset(self, capability: VehicleCapability | None = None) -> None:
        """A new episode (a new car's nominal capability, for the brake estimate, when
        given; else the previous one)."""
        if capability is not None:
            self.capability = capability
        self.frames.reset()
        self._previous_action = 0.0
        if self.brake_estimate is not None:
            self.brake_estimate.reset(self.capability)

    def push(self, obs: np.ndarray) -> np.ndarray:
        """This cycle's env observation in; the policy's raw input (float32) out."""
        seen = confirmed_tracks(obs) if self.confirmed_only else obs
        x = self.frames.push(policy_frame(seen, self._previous_action, self.action_feedback))
        if self.brake_estimate is not None:
            x = np.concatenate([x, capability_features(self.brake_estimate, obs)])
        return x

    def commanded(self, action: float) -> None:
        """The action taken on the input ``push`` returned last."""
        if self.brake_estimate is not None:
            self.brake_estimate.commanded(float(action))
        self._previous_action = float(action)

    def space(self, observation_space: Any) -> Any:
        """The Box of this input for an env ``observation_space``."""
        return self.frames.space(observation_space, self.action_feedback, self.capability_input)

    @classmethod
    def from_metadata(cls, meta: dict, path: str | Path = "<metadata>",
                      capability: VehicleCapability | None = None,
                      cycle_time_s: float = 0.05) -> PolicyInput:
        """The input a policy's ``metadata.json`` declares (absent keys: the defaults)."""
        p = Path(path)
        lags = meta.get(FRAME_LAGS_KEY, [0])
        if not isinstance(lags, list) or not all(isinstance(n, int) for n in lags):
            raise policy_io.PolicyFormatError(
                f"{p / policy_io.METADATA_FILE}: {FRAME_LAGS_KEY} must be a list of cycle "
                f"counts, got {lags!r}")
        feedback, capability_input, confirmed_only = (
            _metadata_flag(meta, key, p)
            for key in (ACTION_FEEDBACK_KEY, CAPABILITY_INPUT_KEY, CONFIRMED_ONLY_KEY)
        )
        return cls(lags, feedback, capability_input, confirmed_only, capability, cycle_time_s)


class BrakeHold:
    """Keeps an automatic brake application on when what it brakes for vanishes at near range.

    The radar cannot see an object closer than its minimum range, and its track of a
    lead followed that close ends there (FMVSS 127's lead braking 0.3 g from 12 m at
    80 km/h, seed 2: the track is lost at 0.9 m, the student, seeing an empty road,
    releases and runs into the stopping lead at 2.8 km/h). A production AEB does not
    read "no echo at 1 m" as "the path is clear" during its own intervention: it holds
    the brake until the car stands (and, after an automatic stop, until the driver
    acts). So: once an in-path track (lateral offset within ``IN_PATH_HALF_WIDTH_M``)
    seen at ``near_range_m`` or closer leaves no in-path track in the next observation while the
    policy's own commands over the last ``window_cycles`` reached ``min_share`` (so
    the hold never starts a brake application, nor turns a light one into a false
    activation), the command is at least that recent peak share until an in-path track
    is seen again beyond ``near_range_m`` (the path shows again; the policy decides)
    or ``reset``. It reads the observation and the policy's own commands only.
    """

    def __init__(self, near_range_m: float = 2.5, min_share: float = 0.3,
                 window_cycles: int = 10) -> None:
        self.near_range_m = require_positive("BrakeHold", "near_range_m", near_range_m)
        self.min_share = require_positive("BrakeHold", "min_share", min_share)
        window = require_int("BrakeHold", "window_cycles", window_cycles, 1, 1000)
        self._shares: deque[float] = deque(maxlen=window)
        self.reset()

    def reset(self) -> None:
        self._shares.clear()
        self._near_before = False
        #: The share held (0: no hold).
        self.share = 0.0

    def _in_path_ranges(self, obs: np.ndarray) -> np.ndarray:
        slots = np.asarray(obs, np.float32).reshape(-1)[N_EGO:].reshape(-1, N_TRACK_FIELDS)
        keep = (slots[:, FIELD["present"]] > 0.5) & (
            np.abs(slots[:, FIELD["lateral_offset"]]) <= IN_PATH_HALF_WIDTH_M)
        return slots[keep, FIELD["range"]]

    def apply(self, obs: np.ndarray, action: float) -> float:
        """The action to command this cycle: the policy's ``action``, or the hold's share
        when that is higher (and the hold is on)."""
        ranges = self._in_path_ranges(obs)
        near = bool(np.any(ranges <= self.near_range_m))
        if self.share > 0.0 and np.any(ranges > self.near_range_m):
            self.share = 0.0  # the path shows again beyond the blind zone
        recent = max(self._shares, default=0.0)
        if self._near_before and ranges.size == 0 and recent >= self.min_share:
            self.share = max(self.share, recent)
        self._near_before = near
        out = max(float(action), self.share) if self.share > 0.0 else float(action)
        self._shares.append(min(max(out, 0.0), 1.0))
        return out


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
        frame_lags: Sequence[int] = (0,),
        action_feedback: bool = False,
        capability_input: bool = False,
        cycle_time_s: float = 0.05,
        confirmed_only: bool = False,
        brake_hold: bool = True,
    ) -> None:
        super().__init__()
        self.model = model
        # An SB3 algorithm or a bare policy (policy_io): act() calls the policy itself.
        self._policy = getattr(model, "policy", model)
        import torch  # loaded with the policy already; kept out of the module's import

        self._torch = torch
        self._policy.set_training_mode(False)
        for name, value in (("action_feedback", action_feedback),
                            ("capability_input", capability_input),
                            ("confirmed_only", confirmed_only), ("brake_hold", brake_hold)):
            if not isinstance(value, bool):
                raise ValueError(f"LearnedController.{name} must be a bool, got {value!r}")
        #: Holds an automatic application whose object vanished at near range (``BrakeHold``).
        self.hold = BrakeHold() if brake_hold else None
        #: The policy's input, built from the observations (``PolicyInput``).
        self.inputs = PolicyInput(frame_lags, action_feedback, capability_input, confirmed_only,
                                  self.capability, cycle_time_s)
        self.frames = self.inputs.frames
        self.action_feedback = action_feedback
        self.brake_estimate = self.inputs.brake_estimate
        self.confirmed_only = confirmed_only
        size = int(np.prod(model.observation_space.shape)) - self.inputs.n_extra
        if size % self.frames.n_frames:
            raise ValueError(f"LearnedController: the policy's input of {size} values is not "
                             f"{self.frames.n_frames} stacked frames")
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
        trust_pickle: bool = False,
        brake_hold: bool = True,
    ) -> LearnedController:
        """A controller from a policy directory in the plain-weights format (module docstring).

        An older pickled model (SB3 .zip + VecNormalize .pkl) is refused unless
        ``trust_pickle=True``, which loads it with a warning: unpickling a file
        can run arbitrary code. ``normalize=False`` acts on raw observations;
        ``brake_hold=False`` acts without the ``BrakeHold``.
        """
        if not isinstance(trust_pickle, bool):
            raise ValueError(f"LearnedController.trust_pickle must be a bool, got {trust_pickle!r}")
        p = Path(path)
        if p.is_dir() and (p / policy_io.METADATA_FILE).is_file() and (
            policy_io.is_plain_policy_dir(p) or not _has_pickled_files(p)
        ):
            out = cls._load_plain(p, algo, normalize, device, vecnormalize_path)
            return out if brake_hold else out.without_brake_hold()
        if not p.exists():
            raise ValueError(f"LearnedController.path {p} does not exist")
        if not trust_pickle:
            raise ValueError(
                f"LearnedController.path {p} is not a plain-weights policy directory "
                f"(no {policy_io.METADATA_FILE} declaring {policy_io.FORMAT!r}); a pickled "
                "SB3 model can run arbitrary code when loaded. Convert it once with "
                f"`radarbrake convert-policy {p} --out DIR --trust-pickle`, or pass "
                "--trust-pickle (trust_pickle=True) if you trust where it came from"
            )
        out = cls._load_pickled(p, vecnormalize_path, algo, normalize, device)
        return out if brake_hold else out.without_brake_hold()

    @classmethod
    def _load_plain(
        cls,
        path: Path,
        algo: str | None,
        normalize: bool,
        device: str,
        vecnormalize_path: str | Path | None,
    ) -> LearnedController:
        if vecnormalize_path is not None:
            raise ValueError(
                "LearnedController.vecnormalize_path applies to pickled models only; a "
                f"plain-weights directory carries its own {policy_io.STATS_FILE}"
            )
        policy, stats, meta = policy_io.read_policy_dir(path, device=device)
        used = meta["policy"]["algo"]
        if algo is not None and str(algo).lower() != used:
            raise ValueError(
                f"LearnedController.algo {algo!r} does not match the policy's {used!r}"
            )
        mean = var = None
        if normalize and stats["norm_obs"]:
            mean, var = stats["mean"], stats["var"]
        spec = PolicyInput.from_metadata(meta, path)
        out = cls(
            policy, mean, var, clip_obs=stats["clip_obs"], epsilon=stats["epsilon"], algo=used,
            frame_lags=spec.frames.lags, action_feedback=spec.action_feedback,
            capability_input=spec.capability_input, confirmed_only=spec.confirmed_only,
        )
        out.source = {
            "model": str(path / policy_io.WEIGHTS_FILE),
            "vecnormalize": str(path / policy_io.STATS_FILE) if normalize else None,
            "metadata": meta,
        }
        return out

    @classmethod
    def _load_pickled(
        cls,
        path: Path,
        vecnormalize_path: str | Path | None,
        algo: str | None,
        normalize: bool,
        device: str,
    ) -> LearnedController:
        warnings.warn(
            f"LearnedController: unpickling {path} (trust_pickle=True); pickled models can run "
            "arbitrary code. Convert it with `radarbrake convert-policy` to stop needing this",
            stacklevel=3,
        )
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
                errors.append(f"{name}: {str(exc).strip().splitlines()[0] if str(exc) else exc!r}")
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
            try:
                with open(stats_path, "rb") as f:
                    stats = pickle.load(f)
                obs_rms = stats.obs_rms
                norm_obs = bool(getattr(stats, "norm_obs", True))
                clip_obs, epsilon = float(stats.clip_obs), float(stats.epsilon)
            except Exception as exc:  # noqa: BLE001 - any unpickling failure is a bad file
                raise ValueError(
                    f"LearnedController.vecnormalize_path {stats_path} is not a VecNormalize "
                    f"pickle: {type(exc).__name__}: {exc}"
                ) from None
            if norm_obs:
                mean, var = obs_rms.mean, obs_rms.var
        out = cls(model, mean, var, clip_obs=clip_obs, epsilon=epsilon, algo=used)
        out.source = {
            "model": str(model_path),
            "vecnormalize": None if stats_path is None or not normalize else str(stats_path),
            "metadata": meta,
        }
        return out

    def without_brake_hold(self) -> LearnedController:
        """This controller acting on the policy alone (no ``BrakeHold``); returns self."""
        self.hold = None
        return self

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The frozen VecNormalize transform of one policy input (the stacked frames)."""
        x = np.asarray(obs, dtype=np.float64).reshape(self.model.observation_space.shape)
        if self._mean is None or self._scale is None:
            return x.astype(np.float32)
        z = np.clip((x - self._mean) * self._scale, -self.clip_obs, self.clip_obs)
        return z.astype(np.float32)

    def reset(self, capability: VehicleCapability | None = None) -> None:
        """A new episode: the frame history starts afresh."""
        super().reset(capability)
        self.inputs.reset(self.capability)
        if self.hold is not None:
            self.hold.reset()

    def _deterministic_action(self, x: np.ndarray) -> np.ndarray:
        """``model.predict(x, deterministic=True)`` without its per-call checks and
        conversions (a quarter of the cost): the policy's forward pass, then SB3's own
        unscaling (squashed policies) or clipping to the action space."""
        policy = self._policy
        with self._torch.no_grad():
            out = policy._predict(self._torch.from_numpy(np.asarray(x, np.float32).reshape(1, -1)),
                                  deterministic=True)
        action = out.numpy().reshape(-1)
        if policy.squash_output:
            action = policy.unscale_action(action)
        else:
            action = np.clip(action, policy.action_space.low, policy.action_space.high)
        return np.asarray(action, dtype=np.float32).reshape(1)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The policy's deterministic action on the (normalised) observation and, for a
        frame-stacked policy, the observations of the frame lags before it (``FrameStack``)."""
        x = self.inputs.push(obs)
        a = np.clip(self._deterministic_action(self.normalize(x)), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"LearnedController: the policy returned a non-finite action {a}")
        if self.hold is not None:
            a = np.array([self.hold.apply(obs, float(a[0]))], np.float32)
        self.inputs.commanded(float(a[0]))
        # A learned policy has no separate warning channel; braking is its warning.
        self.warning = bool(a[0] > 0.0)
        return a
