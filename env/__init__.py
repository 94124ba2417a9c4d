"""radarbrake: env - the world the radar looks at and the RadarBrake-v0 environment.

Importing the package registers ``RadarBrake-v0`` with gymnasium, so
``gymnasium.make("env:RadarBrake-v0", scenario="CCRs", ego_speed_kph=50.0)``
works. The episode length is set by each scenario's duration; the
registration's ``max_episode_steps`` (2,000 steps, 100 s at 50 ms) is only a
backstop.

Modules: ``brake_env`` (the env; its step has a public two-phase form,
``advance_world`` / ``finish_step``, that ``batched_env`` uses), ``radar_pool``
(radar instances per scenario noise offset), ``observation`` (the layout and
its encoding), ``batched_env`` and ``sb3_vec`` (many envs, one radar call).
"""

import gymnasium

MAX_EPISODE_STEPS = 2000

if "RadarBrake-v0" not in gymnasium.registry:
    gymnasium.register(
        id="RadarBrake-v0",
        entry_point="env.brake_env:RadarBrakeEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
