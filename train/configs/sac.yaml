# SAC on RadarBrake-v0 (rl-zoo style). `radarbrake train --algo sac` reads this file.
# SAC updates after every step, so it is much slower per step than PPO here.
algo: sac
timesteps: 100000
n_envs: 4
seed: 0
vec_env: batched
env_kwargs:
  scenario: random
  radar: fmcw_dbf
eval_scenarios:
  - CCRs_40kph_100pct
  - CCRm_60kph
  - CCRb_50kph_12m_6mps2
  - FA_adjacent_stopped_80kph
eval_freq: 20000
checkpoint_freq: 20000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
hyperparams:
  learning_rate: 0.0003
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.99
  tau: 0.01
  train_freq: 4
  gradient_steps: 1
normalize:
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
