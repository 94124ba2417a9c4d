# PPO on RadarBrake-v0 (rl-zoo style). `radarbrake train --algo ppo` reads this file;
# --timesteps, --n-envs and --seed override the values here.
algo: ppo
timesteps: 800000
n_envs: 32
seed: 0
vec_env: batched          # one process, one batched radar call for all 32 envs
env_kwargs:
  scenario: random        # the randomised training distribution over every family
  radar: fmcw_dbf
# Fixed protocol scenarios, one evaluation episode each per EvalCallback round.
eval_scenarios:
  - CCRs_40kph_100pct
  - CCRs_70kph_50pct
  - CCRm_60kph
  - CCRb_50kph_12m_6mps2
  - FMVSS127_stopped_90kph
  - FA_adjacent_stopped_80kph
  - FA_abreast_60kph
  - CutIn_80kph_50kph
eval_freq: 100000
checkpoint_freq: 100000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -0.5
hyperparams:
  n_steps: 64               # x 32 envs = 2048 steps a rollout
  batch_size: 256
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
