"""stable-baselines3 VecEnv over BatchedRadarBrakeEnv (imports SB3, hence torch: not in ``env``).

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
    from env.sb3_vec import SB3BatchedVecEnv

    venv = VecNormalize(VecMonitor(SB3BatchedVecEnv(8, scenario="random")))
    PPO("MlpPolicy", venv).learn(100_000)

Each ``step_wait`` is one batched radar call for all environments. Finished
environments are reset in the same step (SB3's convention): their last
observation is ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` says a time-out rather than a real end.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from env.batched_env import BatchedRadarBrakeEnv


class SB3BatchedVecEnv(VecEnv):
    """``num_envs`` radar-brake environments behind SB3's VecEnv interface."""

    def __init__(self, num_envs: int = 8, **env_kwargs: Any) -> None:
        self.batched = BatchedRadarBrakeEnv(num_envs, **env_kwargs)
        self._actions: np.ndarray | None = None
        super().__init__(num_envs, self.batched.single_observation_space,
                         self.batched.single_action_space)

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else [
            None if s is None else int(s) for s in seeds]
        options = self._options[0] or None
        obs, self.reset_infos = self.batched.reset_lists(seed=seed, options=options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async must come before step_wait")
        obs, rewards, terminated, truncated, infos, final = self.batched.step_lists(self._actions)
        self._actions = None
        dones = terminated | truncated
        for i, (last_obs, last_info) in final.items():
            info = dict(last_info)
            info["terminal_observation"] = last_obs
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos[i] = info
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.batched.close()

    def _targets(self, indices: VecEnvIndices) -> list[gym.Env]:
        return [self.batched.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(e, attr_name) for e in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for e in self._targets(indices):
            setattr(e, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        return [getattr(e, method_name)(*method_args, **method_kwargs)
                for e in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs
