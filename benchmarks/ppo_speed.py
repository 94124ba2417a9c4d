"""PPO training speed with the shipped config (issue 8 target: >= 3,000 env steps/s).

Builds exactly what ``radarbrake train --algo ppo`` builds from
``train/configs/ppo.yaml`` (32 batched environments behind VecMonitor and
VecNormalize, PPO with the config's hyperparameters, one torch thread), then
times ``model.learn`` over a short run without the evaluation and checkpoint
callbacks (they run every 100,000 steps in a real run). The share of the wall
time spent stepping the environments (``step_wait``) is printed beside it:
the rest is PPO's own forward passes and gradient updates.

Times are CPU time of this process (``time.process_time``; torch and BLAS on
one thread), so that other processes on a shared machine disturb them less.

    python -m benchmarks ppo_speed [--quick]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

TARGET = 3000.0


def run(quick: bool = False) -> dict[str, float]:
    import torch
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecNormalize

    from train.train import _algo_class, load_config, make_vec_env

    torch.set_num_threads(1)
    config = load_config("ppo")
    steps = 4096 if quick else 20480
    venv = VecNormalize(make_vec_env(config), gamma=config.hyperparams.get("gamma", 0.99),
                        **config.normalize)
    model = _algo_class(config.algo)(config.policy, venv, seed=config.seed, device="cpu",
                                     policy_kwargs=dict(config.policy_kwargs),
                                     **config.hyperparams)
    inner = venv.venv.venv  # VecNormalize -> VecMonitor -> SB3BatchedVecEnv
    env_time = [0.0]
    step_wait = inner.step_wait

    def timed_step_wait():
        start = time.process_time()
        try:
            return step_wait()
        finally:
            env_time[0] += time.process_time() - start

    inner.step_wait = timed_step_wait
    model.set_logger(Logger(None, []))  # SB3 default: an empty /tmp/SB3-<time> dir per learn()
    model.learn(2048)  # warm-up: first rollout and update, compiled kernels loaded
    env_time[0] = 0.0
    start = time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.process_time() - start
    venv.close()
    rate = steps / wall
    print(f"PPO, shipped config ({config.n_envs} batched envs, n_steps "
          f"{config.hyperparams['n_steps']}, {config.hyperparams['n_epochs']} epochs): "
          f"{rate:.0f} env steps/s over {steps} steps ({rate / TARGET:.2f} x the 3,000 target); "
          f"env stepping {100 * env_time[0] / wall:.0f} % of the wall time")
    return {"steps": steps, "steps_per_s": rate, "env_share": env_time[0] / wall,
            "vs_target": rate / TARGET}


if __name__ == "__main__":
    run()
