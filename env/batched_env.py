"""Many RadarBrakeEnvs stepped together, their radar cycles in one ``observe_batch`` call.

``BatchedRadarBrakeEnv(num_envs, **RadarBrakeEnv kwargs)`` is a gymnasium
``VectorEnv`` (same-step autoreset: a finished sub-environment is reset inside
the step that ends it, its last observation and info in ``infos["final_obs"]``
and ``infos["final_info"]``). Each step runs every sub-environment's world up to
the radar, synthesises and processes all scenes in one vectorised radar call
(one call per noise level present, since the training distribution uses a few),
then runs each tracker and reward: the single environment's public two-phase
step (``RadarBrakeEnv.advance_world`` / ``finish_step``, and
``begin_reset`` / ``finish_reset``). For stable-baselines3 wrap it with
``env.sb3_vec.SB3BatchedVecEnv``.

Randomness: sub-environment i draws its scenarios and its radar noise from
its own generator (seeded ``seed + i``; the radar takes one generator per
scene, ``RadarFrontEnd.observe_batch``). A batch therefore gives each
sub-environment exactly the episode a ``RadarBrakeEnv`` seeded alike gives,
bit for bit, whatever the other sub-environments do.

A radar that keeps state across cycles (one that overrides ``reset``, such as
an adaptive multi-frequency CW) gets one instance per sub-environment and one
radar call each, so its state never mixes between episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from env.brake_env import RadarBrakeEnv
from radar.detections import Detections
from radar.scene import Scene
from radar.validation import require_int


def observe_grouped(envs: Sequence[Any], idx: Sequence[int],
                    scenes: Sequence[Scene]) -> list[Detections]:
    """The detections of ``scenes[k]`` by env ``idx[k]``'s radar, each frame drawn from that
    env's generator: one observe_batch call per radar instance (envs sharing a stateless
    radar share the call), in a fixed order (determinism)."""
    groups: dict[int, list[int]] = {}
    for slot, i in enumerate(idx):
        groups.setdefault(id(envs[i].radar), []).append(slot)
    out: list[Detections | None] = [None] * len(idx)
    for slots in groups.values():
        radar = envs[idx[slots[0]]].radar
        dets = radar.observe_batch([scenes[s] for s in slots],
                                   [envs[idx[s]].np_random for s in slots])
        for s, d in zip(slots, dets, strict=True):
            out[s] = d
    return out  # type: ignore[return-value]


class BatchedRadarBrakeEnv(gym.vector.VectorEnv):
    """``num_envs`` RadarBrakeEnvs with a batched radar; a gymnasium VectorEnv."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, **env_kwargs: Any) -> None:
        self.num_envs = require_int("BatchedRadarBrakeEnv", "num_envs", num_envs, 1, 4096)
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("BatchedRadarBrakeEnv does not render; use RadarBrakeEnv")
        self.envs = [RadarBrakeEnv(**env_kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        if not first.radar_pool.stateful:
            for e in self.envs[1:]:
                e.radar_pool = first.radar_pool  # share radar instances so scenes batch together
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.spec = None
        self._obs = np.zeros((self.num_envs, *self.single_observation_space.shape), np.float32)

    # ----------------------------------------------------------------- radar

    def _observe(self, idx: Sequence[int], scenes: Sequence[Scene]) -> list[Detections]:
        return observe_grouped(self.envs, idx, scenes)

    def _reset_envs(self, idx: Sequence[int], options: dict[str, Any] | None):
        scenes = [self.envs[i].begin_reset(options) for i in idx]
        dets = self._observe(idx, scenes)
        return [self.envs[i].finish_reset(d) for i, d in zip(idx, dets, strict=True)]

    # ----------------------------------------------------------------- API

    def reset_lists(self, *, seed: int | Sequence[int | None] | None = None,
                    options: dict[str, Any] | None = None):
        """Reset every sub-environment: (obs (n, d), list of n info dicts).

        ``seed``: an int (sub-environment i gets seed + i, the radar noise seed),
        a list of per-environment seeds (the first seeds the radar noise), or None.
        """
        if seed is None or isinstance(seed, int | np.integer):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
            super().reset(seed=None if seed is None else int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset seed list must have {self.num_envs} entries, "
                                 f"got {len(seeds)}")
            super().reset(seed=seeds[0])
        for e, s in zip(self.envs, seeds, strict=True):
            gym.Env.reset(e, seed=s)
        results = self._reset_envs(range(self.num_envs), options)
        for i, (obs, _) in enumerate(results):
            self._obs[i] = obs
        return self._obs.copy(), [info for _, info in results]

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None):
        obs, info_list = self.reset_lists(seed=seed, options=options)
        infos: dict[str, Any] = {}
        for i, info in enumerate(info_list):
            infos = self._add_info(infos, info, i)
        return obs, infos

    def step_lists(self, actions: np.ndarray):
        """Step every sub-environment; per-environment results as lists.

        Returns (obs (n, d), rewards (n,), terminated (n,), truncated (n,),
        infos: list of n dicts, final: dict env index -> (last obs, last info)
        for the environments that finished and were reset in this step).
        """
        acts = np.asarray(actions)
        if acts.shape[0] != self.num_envs:
            raise ValueError(f"actions must have {self.num_envs} rows, got shape {acts.shape}")
        n = self.num_envs
        scenes = [self.envs[i].advance_world(acts[i]) for i in range(n)]
        dets = self._observe(range(n), scenes)
        rewards = np.zeros(n)
        terminated = np.zeros(n, bool)
        truncated = np.zeros(n, bool)
        infos: list[dict[str, Any]] = [{}] * n
        for i, d in enumerate(dets):
            obs, rewards[i], terminated[i], truncated[i], infos[i] = self.envs[i].finish_step(d)
            self._obs[i] = obs
        done = np.flatnonzero(terminated | truncated)
        final: dict[int, tuple[np.ndarray, dict[str, Any]]] = {}
        if done.size:
            for i in done:
                final[int(i)] = (self._obs[i].copy(), infos[i])
            for i, (obs, info) in zip(done, self._reset_envs(done.tolist(), None), strict=True):
                self._obs[i] = obs
                infos[i] = info
        return self._obs.copy(), rewards, terminated, truncated, infos, final

    def step(self, actions: np.ndarray):
        obs, rewards, terminated, truncated, info_list, final = self.step_lists(actions)
        infos: dict[str, Any] = {}
        for i, (last_obs, last_info) in final.items():
            infos = self._add_info(infos, {"final_obs": last_obs, "final_info": last_info}, i)
        for i, info in enumerate(info_list):
            infos = self._add_info(infos, info, i)
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        for e in self.envs:
            e.close()
