# DAgger: the true oracle (with a lead) teaches a radar-only student (train/distill.py).
# `radarbrake train --algo dagger --out DIR` reads this file; --seed overrides.
algo: dagger
seed: 0
iterations: 4
episodes_per_iteration: 220
beta0: 1.0                # iteration 0: the teacher drives (behaviour cloning)
beta_decay: 0.5           # then 0.5, 0.25, 0.125: mostly the student's own states
teacher_lead_s: 0.5       # the teacher brakes 0.5 s before the oracle's last safe onset
teacher_margin_m: 1.5     # ... and keeps 1.5 m: stops in the 0.5-3 m success window
radar: fmcw_dbf
# Sampled by env.scenarios.random_scenario: both overlap sides, mu 0.3-1.0.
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
# Never trained on (random_scenario has no sampler for them): reported separately.
held_out_families:
  - CCRb_headway
  - StoppedBesideMoving
  - MotorcycleBesideCar
  - LeadPullingAway
  - OvertakeCutIn
net_arch: [128, 128]
epochs: 8
batch_size: 256
learning_rate: 0.001
brake_weight: 6.0         # a missed brake costs more than an early one: the student never knows mu
clip_obs: 10.0
