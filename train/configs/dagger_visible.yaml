# DAgger with an earlier onset on what the radar shows (a candidate against dagger.yaml's):
# `radarbrake train --algo dagger --config train/configs/dagger_visible.yaml --out DIR`.
# Besides dagger.yaml's onset (half the dry-road limit, on the exact rollout), the teacher
# engages once 0.3 of the dry-road limit (snow's mu g) would be needed against the objects in
# the path now, each keeping its current speed: the radar's picture, without a braking lead's
# scripted future (dagger_early.yaml's plain 0.3 onset, on the exact rollout, braked for
# leads before their braking showed, and its student hit braking leads).
algo: dagger
seed: 0
iterations: 4
episodes_per_iteration: 250
beta0: 1.0                   # iteration 0: the teacher drives (behaviour cloning)
beta_decay: 0.5              # then 0.5, 0.25, 0.125: mostly the student's own states
teacher_target_gap_m: 1.5    # stops 1.5 m behind a stopped object (success: 0.5-3 m)
teacher_onset_fraction: 0.5  # onset, blind to the road: when half the dry-road limit is needed
teacher_headroom_mps2: 0.2   # braking: the least deceleration keeping the gap, plus this
teacher_early_onset_fraction: 0.3  # and when 0.3 is needed against objects at their speed now
radar: fmcw_dbf
# Sampled by env.scenarios.random_scenario: both overlap sides, mu 0.3-1.0, and a radar
# fault preset in a quarter of the episodes. The FMVSS 127 trench plate and the gantry are
# not trained on: the observation has no cue that tells them from a stopped car (training on
# them taught the student to drive into stopped cars), so the radar must drop them.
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
frame_lags: [0, 4, 10]       # the student sees now, 0.2 s and 0.5 s ago
# Frames without the student's own previous brake share: with it, the student copied its
# last action (quick suite, seed 0, 300-episode runs: 10 collisions with it, 4 without).
action_feedback: false
net_arch: [128, 128]
epochs: 8
batch_size: 256
learning_rate: 0.001
brake_weight: 2.0            # a missed brake costs more than an early one
clip_obs: 10.0
# Each episode draws its own seeds, so two processes collect them (the same run for any number).
episode_seeds: true
collect_workers: 2
