"""Environment soak: 100,000 random-action steps across the scenario library, per radar.

Every library scenario (suite "all") is drawn at each reset, the action is
uniform in [-1, 1] from a seeded Generator, finished episodes are reset, and
every observation and reward is checked. A pass is no exception and no
non-finite observation or reward; observations outside the declared
observation box are counted (the policy's normalisation clips them) but do
not fail the run.

    python -m benchmarks env_soak [--quick]
"""

from __future__ import annotations

import time
import traceback

import numpy as np

from env.batched_env import BatchedRadarBrakeEnv
from env.scenarios import scenario_names

TOTAL_STEPS = 100_000
QUICK_STEPS = 3_000
#: Share of the steps per radar front end (the env's default radar gets most).
RADAR_SHARES = {"fmcw_dbf": 0.7, "dual2f": 0.15, "mfcw": 0.15}
N_ENVS = 16


def soak(radar: str, steps: int, seed: int = 0, n_envs: int = N_ENVS) -> dict[str, object]:
    """Step ``n_envs`` batched envs on random library scenarios for ``steps`` env steps."""
    rng = np.random.default_rng(seed)
    names = scenario_names()
    env = BatchedRadarBrakeEnv(n_envs, scenario=names, radar=radar)
    space = env.single_observation_space
    obs, _ = env.reset_lists(seed=seed)
    done_steps = episodes = nonfinite_obs = nonfinite_reward = out_of_box = 0
    errors: list[str] = []
    seen: set[str] = set()
    start = time.perf_counter()
    while done_steps < steps:
        actions = rng.uniform(-1.0, 1.0, size=(n_envs, 1)).astype(np.float32)
        try:
            obs, rewards, terminated, truncated, infos, final = env.step_lists(actions)
        except Exception:  # noqa: BLE001 - the soak's job is to count and report them
            errors.append(traceback.format_exc(limit=3))
            env = BatchedRadarBrakeEnv(n_envs, scenario=names, radar=radar)
            obs, _ = env.reset_lists(seed=seed + len(errors))
            continue
        done_steps += n_envs
        episodes += len(final)
        nonfinite_obs += int(np.sum(~np.isfinite(obs).all(axis=1)))
        nonfinite_reward += int(np.sum(~np.isfinite(rewards)))
        out_of_box += int(np.sum(((obs < space.low) | (obs > space.high)).any(axis=1)))
        seen.update(str(info.get("scenario", "")) for info in infos)
    wall = time.perf_counter() - start
    return {
        "radar": radar,
        "steps": done_steps,
        "episodes": episodes,
        "scenarios_seen": len(seen & set(names)),
        "scenarios_in_library": len(names),
        "exceptions": len(errors),
        "nonfinite_observations": nonfinite_obs,
        "nonfinite_rewards": nonfinite_reward,
        "observations_outside_box": out_of_box,
        "steps_per_s": done_steps / wall,
        "first_error": errors[0] if errors else None,
    }


def run(quick: bool = False) -> dict[str, object]:
    total = QUICK_STEPS if quick else TOTAL_STEPS
    rows = []
    for i, (radar, share) in enumerate(RADAR_SHARES.items()):
        rows.append(soak(radar, int(round(total * share)), seed=i))
    print(f"{'radar':9s} {'steps':>7s} {'episodes':>8s} {'scen.':>6s} {'exc.':>5s} "
          f"{'NaN obs':>7s} {'NaN rew':>7s} {'off-box':>7s} {'steps/s':>8s}")
    for r in rows:
        print(f"{r['radar']:9s} {r['steps']:7d} {r['episodes']:8d} {r['scenarios_seen']:6d} "
              f"{r['exceptions']:5d} {r['nonfinite_observations']:7d} "
              f"{r['nonfinite_rewards']:7d} {r['observations_outside_box']:7d} "
              f"{r['steps_per_s']:8.0f}")
        if r["first_error"]:
            print(r["first_error"])
    failures = sum(int(r["exceptions"]) + int(r["nonfinite_observations"])
                   + int(r["nonfinite_rewards"]) for r in rows)
    print(f"total steps {sum(int(r['steps']) for r in rows)}: "
          f"{'PASS' if failures == 0 else 'FAIL'} ({failures} failures)")
    return {"rows": rows, "failures": failures, "passed": failures == 0}
