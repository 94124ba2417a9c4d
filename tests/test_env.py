"""RadarBrake-v0: API checks, determinism, vector modes, truth isolation, kinematics, reward."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import env  # noqa: F401  (registers RadarBrake-v0)
from env.batched_env import BatchedRadarBrakeEnv
from env.brake_env import RadarBrakeEnv, RewardConfig
from env.observation import (
    EMPTY_RANGE_M,
    N_EGO,
    N_TRACK_FIELDS,
    decode,
    obs_size,
    threat_order,
    tracks_to_observation,
)
from env.scenarios import Scenario, get_scenario
from env.traffic import Agent, Braking, G, Traffic, car
from env.traffic import kph_to_mps as kph
from radar.base import RadarFrontEnd
from radar.detections import Detections
from radar.tracking import KalmanTracker, Tracks

NO_BRAKE = np.array([-1.0], np.float32)
FULL_BRAKE = np.array([1.0], np.float32)


class BlindRadar(RadarFrontEnd):
    """A radar that never detects anything (for kinematics and truth-isolation tests)."""

    signal_ndim = 1

    @property
    def cycle_time_s(self) -> float:
        return 1e-3

    half_field_of_view_rad = 0.17

    def _synthesize_batch(self, scenes, rng):
        return np.zeros((len(scenes), 4), np.complex64)

    def _process_batch(self, signals, return_intermediate):
        return [Detections.empty() for _ in range(signals.shape[0])]


def run_episode(e, action, seed=0, options=None, max_steps=10_000):
    """[(obs, reward, terminated, truncated, info)] from reset to the end (or max_steps)."""
    obs, info = e.reset(seed=seed, options=options)
    history = [(obs, 0.0, False, False, info)]
    while len(history) <= max_steps:
        out = e.step(action(len(history), obs) if callable(action) else action)
        history.append(out)
        obs = out[0]
        if out[2] or out[3]:
            break
    return history


def test_gymnasium_check_env_passes_without_warnings():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make("env:RadarBrake-v0", scenario="CCRs_50kph_100pct",
                           render_mode="rgb_array").unwrapped)
        check_env(gym.make("env:RadarBrake-v0", scenario="random").unwrapped)
    assert [str(w.message) for w in caught] == []


def test_sb3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(RadarBrakeEnv(scenario="random"), warn=True)
    assert [str(w.message) for w in caught] == []


def test_make_resolves_family_and_speed():
    e = gym.make("env:RadarBrake-v0", scenario="CCRs", ego_speed_kph=50.0, radar="fmcw_dbf")
    obs, info = e.reset(seed=0)
    assert info["scenario"] == "CCRs_50kph_100pct" and obs.shape == (obs_size(4),)
    assert obs.dtype == np.float32 and obs[0] == pytest.approx(kph(50))
    assert info["truth"]["ttc_s"] == pytest.approx(4.0) and info["threat_expected"]
    with pytest.raises(ValueError, match="unknown scenario"):
        RadarBrakeEnv(scenario="CCRz")
    with pytest.raises(ValueError, match="unknown radar"):
        RadarBrakeEnv(radar="lidar")


def test_same_seed_same_episode_bit_for_bit():
    def actions(k, obs):
        return np.array([math.sin(0.3 * k)], np.float32)

    def run(e, seed):
        return run_episode(e, actions, seed=seed, max_steps=40)

    runs = [run(RadarBrakeEnv(scenario="random"), 7) for _ in range(2)]
    again = RadarBrakeEnv(scenario="random")
    run(again, 1)
    runs.append(run(again, 7))  # reseeding resets everything
    a = runs[0]
    for b in runs[1:]:
        assert len(a) == len(b)
        for (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) in zip(a, b, strict=True):
            assert np.array_equal(o1, o2) and r1 == r2 and (t1, u1) == (t2, u2)
            assert i1 == i2  # detections, tracks and the ego snapshot compare by value
    other = run(RadarBrakeEnv(scenario="random"), 8)
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(a, other, strict=False))


def test_the_public_two_phase_step_is_the_step():
    """advance_world + the radar + finish_step (and the reset pair) give what step gives."""
    whole, split = RadarBrakeEnv(scenario="random"), RadarBrakeEnv(scenario="random")
    ref = run_episode(whole, lambda k, obs: np.array([0.4 * math.sin(0.2 * k)], np.float32),
                      seed=11, max_steps=30)
    gym.Env.reset(split, seed=11)
    scene = split.begin_reset(None)
    obs, info = split.finish_reset(split.radar.observe(scene, split.np_random))
    assert np.array_equal(obs, ref[0][0]) and info == ref[0][4]
    for k, (o, r, t, u, i) in enumerate(ref[1:], start=1):
        scene = split.advance_world(np.array([0.4 * math.sin(0.2 * k)], np.float32))
        out = split.finish_step(split.radar.observe(scene, split.np_random))
        assert np.array_equal(out[0], o) and out[1:4] == (r, t, u) and out[4] == i


def test_step_hooks_are_overridable():
    """The step reads as hooks (highway-env's shape): a subclass changes one of them."""

    class ShortEpisodes(RadarBrakeEnv):
        def _is_truncated(self) -> bool:
            return self.elapsed_steps >= 3

        def _reward_terms(self) -> dict[str, float]:
            return {"constant": 1.0}

    e = ShortEpisodes(scenario="CCRs", radar=BlindRadar())
    history = run_episode(e, NO_BRAKE)
    assert len(history) == 4 and history[-1][3] and not history[-1][2]
    assert [h[1] for h in history[1:]] == [1.0, 1.0, 1.0]
    assert history[-1][4]["reward_terms"] == {"constant": 1.0}


@pytest.mark.parametrize("name", ["fmcw_dbf", "mfcw", "dual2f"])
def test_the_tracker_takes_the_radar_s_measurement_noise(name):
    from radar.registry import make_radar
    from radar.tracking import TrackerConfig

    e = RadarBrakeEnv(scenario="CCRs", radar=name)
    assert e.tracker.config == TrackerConfig.for_radar(make_radar(name).measurement_noise())
    mine = TrackerConfig(confirm_m=2)
    assert RadarBrakeEnv(scenario="CCRs", radar=name, tracker_config=mine).tracker.config == mine


def test_make_vec_sync_and_async_agree():
    kwargs = dict(scenario="CCRs", ego_speed_kph=40.0)
    out = {}
    for mode in ("sync", "async"):
        venv = gym.make_vec("env:RadarBrake-v0", num_envs=2, vectorization_mode=mode, **kwargs)
        obs, _ = venv.reset(seed=3)
        seq = [obs]
        for _ in range(5):
            obs, rew, term, trunc, info = venv.step(np.full((2, 1), 0.2, np.float32))
            seq.append(obs)
        assert obs.shape == (2, obs_size(4)) and rew.shape == (2,)
        assert info["truth"]["gap_m"].shape == (2,)
        venv.close()
        out[mode] = np.stack(seq)
    assert np.array_equal(out["sync"], out["async"])
    assert not np.array_equal(out["sync"][:, 0], out["sync"][:, 1])  # envs seeded 3 and 4


def test_observation_is_a_function_of_detections_and_own_sensors_only():
    """Replay the detections alone through a fresh tracker: the same observations, bit for bit."""
    e = RadarBrakeEnv(scenario="CutIn_80kph_50kph")
    hist = run_episode(e, lambda k, obs: np.array([0.3 if k > 40 else 0.0], np.float32), seed=2,
                       max_steps=60)
    tracker = KalmanTracker(dt=e.dt)
    for obs, *_, info in hist:
        tracks = tracker.update(info["detections"])
        replay = tracks_to_observation(tracks, info["truth"]["ego_speed_mps"],
                                       -info["truth"]["ego_accel_mps2"], e.k_tracks)
        assert np.array_equal(obs, replay)
    assert any(decode(o).tracks["confirmed"].any() for o, *_ in hist)


def test_a_blind_radar_leaves_the_observation_empty_while_the_truth_has_a_lead():
    e = RadarBrakeEnv(scenario="CCRs_50kph_100pct", radar=BlindRadar())
    hist = run_episode(e, NO_BRAKE)
    for obs, *_, info in hist:
        d = decode(obs)
        assert not d.tracks["present"].any() and np.all(d.tracks["range"] == EMPTY_RANGE_M)
        assert info["truth"]["lead_present"]
    assert hist[-1][-1]["collision"]


def test_labels_and_unseen_agents_do_not_change_the_observation():
    base = get_scenario("CCRs", ego_speed_kph=40.0, start_ttc_s=1.5)
    behind = car(-60.0, 0.0, 30.0, label="behind")  # slower, behind the radar: never seen
    relabelled = Scenario(**{**base.__dict__, "name": "other", "threat_expected": False,
                             "agents": (*base.agents, behind), "family": "", "params": ()})
    runs = [run_episode(RadarBrakeEnv(scenario=s), NO_BRAKE, seed=5) for s in (base, relabelled)]
    assert len(runs[0]) == len(runs[1])
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a[0], b[0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise(bad):
    e = RadarBrakeEnv(scenario="CCRs_20kph_100pct", radar=BlindRadar())
    e.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        e.step(np.array([bad], np.float32))
    with pytest.raises(ValueError, match="shape"):
        e.step(np.zeros(2, np.float32))


@pytest.mark.parametrize("name, impact_kph", [("CCRs_50kph_100pct", 50.0), ("CCRm_50kph", 30.0)])
def test_no_brake_collision_time_and_impact_speed_match_kinematics(name, impact_kph):
    e = RadarBrakeEnv(scenario=name, radar=BlindRadar())
    hist = run_episode(e, NO_BRAKE)
    obs, reward, terminated, truncated, info = hist[-1]
    assert terminated and not truncated and info["collision"]
    assert info["time_s"] == pytest.approx(4.0, abs=e.dt + 1e-9)  # started at TTC 4 s
    assert info["impact_speed_kph"] == pytest.approx(impact_kph, abs=1e-6)
    cfg = RewardConfig()
    assert info["reward_terms"]["collision"] == pytest.approx(
        -(cfg.collision_base + cfg.collision_per_kph * impact_kph))
    assert not any(h[-1]["collision"] for h in hist[:-1])


def test_impact_speed_is_interpolated_to_the_contact_instant():
    """Braking lead: compare with a fine-step truth-only run (dt = 1 ms)."""
    sc = get_scenario("CCRb_50kph_12m_6mps2")
    e = RadarBrakeEnv(scenario=sc, radar=BlindRadar())
    info = run_episode(e, NO_BRAKE)[-1][-1]
    tr, v, dt, k = Traffic(sc.agents), sc.ego_speed_mps, 1e-3, 0
    while not tr.contacts(v * k * dt, sc.ego_length_m, sc.ego_width_m):
        tr.step(dt, v * k * dt, v)
        k += 1
    expected_kph = 3.6 * (v - tr.vx[0])
    assert info["collision"] and info["impact_speed_kph"] == pytest.approx(expected_kph, abs=0.1)
    assert info["time_s"] == pytest.approx(k * dt, abs=e.dt)


def test_full_brake_from_ttc_4s_at_50kph_stops_short_of_the_car():
    e = RadarBrakeEnv(scenario="CCRs_50kph_100pct", radar=BlindRadar())
    hist = run_episode(e, FULL_BRAKE)
    obs, reward, terminated, truncated, info = hist[-1]
    assert terminated and not info["collision"] and info["truth"]["ego_speed_mps"] == 0.0
    assert info["truth"]["gap_m"] > 0.0
    peak = max(-h[-1]["truth"]["ego_accel_mps2"] for h in hist)
    assert 0.95 * G < peak <= G  # the lagged actuator nears the friction limit (mu = 1)
    assert info["brake_demand_mps2"] == pytest.approx(G)
    # Stopped ~40 m short: the short-stop price applies and is capped.
    cfg = RewardConfig()
    gap = info["truth"]["gap_m"]
    assert gap > cfg.stop_gap_max_m
    assert info["reward_terms"]["stop"] == pytest.approx(
        -min(cfg.short_stop_cap, cfg.short_stop_per_m * (gap - cfg.stop_gap_max_m)))


@pytest.mark.parametrize("action", [0.3, 0.5, 1.0])
def test_an_action_demands_the_same_deceleration_on_every_road_and_the_road_caps_it(action):
    # The action is a share of the car's nominal limit (1 g here), not of the road's
    # mu g: on snow and on a dry road the same action demands the same deceleration, and
    # the realised deceleration settles at min(demand, mu g). (The env used to map an
    # action to a share of min(brake cap, mu g), so a light brake revealed mu at once.)
    settled = {}
    for mu in (0.3, 1.0):
        sc = get_scenario("CCRs", ego_speed_kph=80.0, start_ttc_s=8.0, mu=mu)
        e = RadarBrakeEnv(scenario=sc, radar=BlindRadar(), with_reward=False)
        e.reset(seed=0)
        for _ in range(44):  # 2.2 s: the brake (0.1 s + 0.3 s lag) has settled to 0.1 %
            info = e.step(np.array([action], np.float32))[-1]
        assert info["brake_demand_mps2"] == pytest.approx(action * G, rel=1e-6)
        settled[mu] = -info["truth"]["ego_accel_mps2"]
        assert settled[mu] == pytest.approx(min(action * G, mu * G), rel=2e-3)
    assert settled[1.0] > settled[0.3] or action * G <= 0.3 * G


def test_ccrm_ends_when_the_ego_drops_below_the_target_speed():
    e = RadarBrakeEnv(scenario="CCRm_60kph", radar=BlindRadar())
    obs, reward, terminated, truncated, info = run_episode(e, FULL_BRAKE)[-1]
    assert terminated and not info["collision"]
    assert info["truth"]["ego_speed_mps"] < kph(20) <= info["truth"]["ego_speed_mps"] + G * e.dt


def test_false_activation_scene_truncates_and_penalises_braking_for_nothing():
    e = RadarBrakeEnv(scenario="FA_adjacent_stopped_80kph", radar=BlindRadar())
    hist = run_episode(e, NO_BRAKE)
    obs, reward, terminated, truncated, info = hist[-1]
    assert truncated and not terminated and not info["collision"]
    assert info["time_s"] == pytest.approx(e.scenario.duration_s, abs=e.dt)
    assert not info["threat_expected"] and not any(h[-1]["truth"]["lead_present"] for h in hist)
    ret = sum(h[1] for h in hist)
    assert ret == pytest.approx(0.5 * info["time_s"], rel=1e-6)  # speed term only
    braked = run_episode(e, lambda k, o: np.array([0.3 if k < 20 else 0.0], np.float32))
    terms = [h[-1]["reward_terms"] for h in braked[1:]]
    assert sum(t["early_brake"] for t in terms) < 0.0 and sum(t["decel"] for t in terms) < 0.0
    assert sum(h[1] for h in braked) < ret


def test_episode_returns_are_bounded_by_the_collision_price():
    e = RadarBrakeEnv(scenario="random", radar=BlindRadar())
    rets = []
    for seed in range(12):
        hist = run_episode(e, NO_BRAKE if seed % 2 else FULL_BRAKE, seed=seed)
        rets.append(sum(h[1] for h in hist))
    cfg = RewardConfig()
    worst = cfg.collision_base + cfg.collision_per_kph * 130.0 + cfg.short_stop_cap
    assert max(abs(r) for r in rets) < worst and max(abs(r) for r in rets) > 1.0


def test_reward_config_validates():
    with pytest.raises(ValueError, match="speed_weight"):
        RewardConfig(speed_weight=-1.0)
    with pytest.raises(ValueError, match="jerk_scale_mps3"):
        RewardConfig(jerk_scale_mps3=0.0)


def test_scenario_choice_per_reset():
    e = RadarBrakeEnv(scenario="false_activation", radar=BlindRadar())
    names = {e.reset(seed=s)[1]["scenario"] for s in range(30)}
    assert len(names) > 3 and all(n.startswith(("FA_", "CutIn", "FMVSS127_plate")) for n in names)
    _, info = e.reset(seed=0, options={"scenario": "CCRb_50kph_40m_2mps2"})
    assert info["scenario"] == "CCRb_50kph_40m_2mps2"
    r = RadarBrakeEnv(scenario="random", radar=BlindRadar(), random_families=["CutOut"])
    assert {r.reset(seed=s)[1]["scenario"] for s in range(4)} == {"random:CutOut"}
    assert RadarBrakeEnv(scenario=["CCRs_10kph_50pct"], ego_speed_kph=30.0,
                         radar=BlindRadar()).reset(seed=0)[1]["scenario"] == "CCRs_30kph_50pct"


def test_threat_order_puts_in_path_closing_tracks_first():
    n = 4
    f = np.zeros(n)
    tracks = Tracks(
        id=np.arange(n), x=np.array([30.0, 20.0, 60.0, 25.0]), y=np.array([3.5, 3.5, 0.2, 0.0]),
        vx=f, vy=np.array([0.0, -2.0, 0.0, 0.0]), range_m=np.array([30.0, 20.0, 60.0, 25.0]),
        range_rate_mps=np.array([-20.0, -5.0, -20.0, 0.0]), azimuth_rad=f, dtheta_dr=f,
        age=np.ones(n, int), hits=np.ones(n, int), misses=np.zeros(n, int),
        confirmed=np.array([True, True, True, False]), has_azimuth=np.ones(n, bool),
        covariance=np.zeros((n, 4, 4)))
    # 2: in path, TTC 3 s; 1: cutting in (reaches |y| < 1.75 within 2 s); 3: tentative; 0: adjacent
    assert threat_order(tracks) == [2, 1, 3, 0]
    obs = tracks_to_observation(tracks, 20.0, 1.0, k=2)
    d = decode(obs)
    assert d.ego_speed == 20.0 and list(d.tracks["range"]) == [60.0, 20.0]
    assert obs.shape == (N_EGO + 2 * N_TRACK_FIELDS,)
    # The derived closing features: TTC 60 / 20 = 3 s, 20^2 / (2 * 60) m/s^2; 5^2 / (2 * 20).
    assert d.tracks["ttc"] == pytest.approx([3.0, 4.0])
    assert d.tracks["required_decel"] == pytest.approx([400.0 / 120.0, 25.0 / 40.0])


def test_render_draws_a_birds_eye_view():
    e = RadarBrakeEnv(scenario="FA_parked_cars_80kph", render_mode="rgb_array")
    e.reset(seed=0)
    for _ in range(10):
        e.step(NO_BRAKE)
    img = e.render()
    assert img.dtype == np.uint8 and img.shape == (300, 800, 3) and img.std() > 10
    assert RadarBrakeEnv(scenario="CCRs").render() is None


def test_batched_env_is_deterministic_autoresets_and_calls_the_radar_once_per_step():
    kw = dict(scenario=get_scenario("CCRs", ego_speed_kph=20.0, start_ttc_s=1.0))
    a, b = BatchedRadarBrakeEnv(3, **kw), BatchedRadarBrakeEnv(3, **kw)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    assert np.array_equal(oa, ob) and oa.shape == (3, obs_size(4))
    radar = a.envs[0].radar
    assert all(e.radar is radar for e in a.envs)
    calls = []
    original = radar.observe_batch
    radar.observe_batch = lambda scenes, rng: calls.append(len(scenes)) or original(scenes, rng)
    ended_at = []
    for k in range(30):
        ra, rb = a.step(np.zeros((3, 1), np.float32)), b.step(np.zeros((3, 1), np.float32))
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert np.array_equal(x, y)
        if "final_obs" in ra[4]:
            ended = ra[4]["_final_obs"]
            assert ended.all() and ra[4]["final_info"]["collision"].all()
            assert (ra[2] == ended).all() and ra[4]["time_s"].max() == 0.0  # reset in the step
            ended_at.append(k)
    # Contact after 1 s = 20 steps (gap 0 at step 20, to rounding), all three together.
    assert ended_at in ([19], [20])
    # One radar call per step, plus one for the three resets of step 20.
    assert calls == [3] * 31


def test_sb3_trains_on_the_batched_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecMonitor

    from env.sb3_vec import SB3BatchedVecEnv

    venv = VecMonitor(SB3BatchedVecEnv(2, scenario="CCRs", ego_speed_kph=20.0,
                                       radar=BlindRadar()))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.set_logger(Logger(None, []))  # SB3 default: an empty /tmp/SB3-<time> dir per learn()
    model.learn(128)
    obs = venv.reset()
    acts, _ = model.predict(obs, deterministic=True)
    obs, rew, dones, infos = venv.step(acts)
    assert obs.shape == (2, obs_size(4)) and rew.shape == (2,) and len(infos) == 2
    for _ in range(100):
        obs, rew, dones, infos = venv.step(np.full((2, 1), -1.0, np.float32))
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            assert infos[i]["terminal_observation"].shape == (obs_size(4),)
            assert infos[i]["collision"] and not infos[i]["TimeLimit.truncated"]
            break
    else:
        raise AssertionError("no episode ended")
    venv.close()


def test_radar_noise_offset_reaches_the_radar():
    e = RadarBrakeEnv(scenario=get_scenario("CCRs", noise_figure_offset_db=6.0))
    e.reset(seed=0)
    base = RadarBrakeEnv(scenario="CCRs")
    base.reset(seed=0)
    assert e.radar.config.noise_figure_db == base.radar.config.noise_figure_db + 6.0


def test_braking_lead_agent_helper_is_consistent_with_the_env_truth():
    lead = Agent(30.0, 0.0, 15.0, behaviour=Braking(start_s=0.0, decel_mps2=5.0))
    sc = Scenario("brake", 54.0, (lead,), duration_s=2.0)
    e = RadarBrakeEnv(scenario=sc, radar=BlindRadar())
    hist = run_episode(e, NO_BRAKE)
    accels = [h[-1]["truth"]["lead_accel_mps2"] for h in hist[1:]]
    assert accels[0] == -5.0
    speeds = [h[-1]["truth"]["lead_speed_mps"] for h in hist]
    assert speeds[-1] == pytest.approx(15.0 - 5.0 * hist[-1][-1]["time_s"])
