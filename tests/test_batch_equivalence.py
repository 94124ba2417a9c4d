"""The batch path gives each frame and each environment what it would get alone."""

import numpy as np

from env.batched_env import BatchedRadarBrakeEnv
from env.brake_env import RadarBrakeEnv
from radar.registry import make_radar
from radar.scene import Scene, Target


def _scenes():
    car = Target(30.0, 0.2, -5.0, 0.0, 10.0, width_m=1.8, depth_m=4.5)
    post = Target(20.0, -3.0, -20.0, 0.0, -10.0)
    return [Scene([car, post]), Scene(), Scene([Target(60.0, 3.5, 2.0, 0.0, 10.0, width_m=1.8)])]


def test_per_scene_generators_give_each_frame_its_lone_observation():
    radar = make_radar("fmcw_dbf")
    scenes = _scenes()
    batch = radar.observe_batch(scenes, [np.random.default_rng(s) for s in (1, 2, 3)])
    for s, scene, dets in zip((1, 2, 3), scenes, batch, strict=True):
        alone = radar.observe(scene, np.random.default_rng(s))
        for field in ("range_m", "range_rate_mps", "azimuth_rad", "snr_db"):
            np.testing.assert_array_equal(getattr(dets, field), getattr(alone, field))


def test_per_scene_generators_need_one_each():
    radar = make_radar("fmcw_dbf")
    try:
        radar.observe_batch(_scenes(), [np.random.default_rng(0)])
    except ValueError as exc:
        assert "one generator per scene" in str(exc)
    else:
        raise AssertionError("a short generator list was accepted")


def test_batched_env_steps_each_env_as_a_lone_env_bit_for_bit():
    n = 3
    venv = BatchedRadarBrakeEnv(n, scenario="random")
    obs, _ = venv.reset(seed=5)
    singles = [RadarBrakeEnv(scenario="random") for _ in range(n)]
    lone = [e.reset(seed=5 + i)[0] for i, e in enumerate(singles)]
    assert all(np.array_equal(obs[i], lone[i]) for i in range(n))
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(120):
        acts = rng.uniform(-1.0, 0.4, (n, 1)).astype(np.float32)
        ob, rew, _, _, _, final = venv.step_lists(acts)
        for i, e in enumerate(singles):
            o, r, term, trunc, _ = e.step(acts[i])
            if term or trunc:
                ended += 1
                assert np.array_equal(final[i][0], o)
                o, _ = e.reset()
            assert np.array_equal(ob[i], o) and rew[i] == r
    assert ended > 0  # autoresets were exercised


def test_an_env_without_reward_runs_the_same_episode():
    runs = []
    for reward in (True, False):
        e = RadarBrakeEnv(scenario="CCRs", ego_speed_kph=50.0, with_reward=reward)
        obs, _ = e.reset(seed=3)
        steps = [(obs, None, None)]
        for k in range(200):
            obs, rew, term, trunc, info = e.step(np.array([0.8 if k > 30 else -1.0], np.float32))
            steps.append((obs, term or trunc, info["impact_speed_kph"], rew, info["reward_terms"]))
            if term or trunc:
                break
        runs.append(steps)
    rewarded, unrewarded = runs
    assert len(rewarded) == len(unrewarded) > 30
    for a, b in zip(rewarded[1:], unrewarded[1:], strict=True):
        assert np.array_equal(a[0], b[0]) and a[1:3] == b[1:3]
        assert b[3] == 0.0 and b[4] == {}
    assert any(a[3] != 0.0 for a in rewarded[1:])
    try:
        RadarBrakeEnv(with_reward="no")
    except ValueError as exc:
        assert "with_reward" in str(exc)
    else:
        raise AssertionError("a non-bool with_reward was accepted")
