# PPO fine-tuning of the DAgger student on the env's reward (train/finetune.py, rl-zoo style).
# `radarbrake train --config train/configs/ppo_finetune.yaml --out DIR` or
# `radarbrake train --algo ppo --init-from train/models --out DIR` read this file;
# --init-from, --timesteps, --n-envs and --seed override the values here.
algo: ppo
init_from: train/models      # the student: its weights, input (frame stack) and frozen statistics
timesteps: 61440             # 30 rollouts: 16.8 min at a load average of 6-9 on this shared machine
n_envs: 16
seed: 0
radar: fmcw_dbf
# The student's training distribution (train/configs/dagger.yaml): both overlap sides,
# mu 0.3-1.0, a radar fault preset in a quarter of the episodes.
train_families:
  - CCRs
  - CCRm
  - CCRb
  - FMVSS127_stopped
  - FMVSS127_slower
  - FMVSS127_braking
  - FA_adjacent_stopped
  - FA_parked_cars
  - FA_roadside_posts
  - FA_abreast
  - FA_oncoming
  - CutIn
  - CutOut
  - StoppedBesideMoving
  - LeadPullingAway
  - OvertakeCutIn
fault_presets: [dropout10, dropout30, dropout_burst, blockage6, blockage12, multipath,
                noise_burst, frozen, interferer1]
fault_prob: 0.25
# Never trained on: reported separately.
held_out_families:
  - CCRb_headway
  - MotorcycleBesideCar
log_std_init: -2.0           # std 0.14 of an action in [-1, 1]: the student's no-brake is -1
value_warmup_rollouts: 5     # the first 5 updates (10k steps) fit the critic, the actor frozen
reward_scale: 0.05           # a collision costs -5 and more, a good stop +0.5
brake_hold: true             # the envs act as LearnedController does: its brake hold on the policy
# Fixed scenarios, one evaluation episode each per EvalCallback round (none held out).
eval_scenarios:
  - CCRs_50kph_100pct
  - CCRs_50kph_100pct_mu=0.3
  - CCRs_70kph_-50pct_mu=0.5
  - CCRm_60kph
  - FMVSS127_braking_80kph_12m_0.3g
  - FMVSS127_stopped_60kph_mu=0.3
  - FA_adjacent_stopped_60kph
  - FA_abreast_60kph
  - FA_parked_cars_60kph
  - CutIn_80kph_50kph
eval_freq: 20000
hyperparams:
  n_steps: 128               # x 16 envs = 2048 steps a rollout
  batch_size: 512
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.03
