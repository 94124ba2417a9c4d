"""The reward of RadarBrake-v0: each term prices what it says, and collisions dominate."""

import numpy as np
import pytest
from test_env import FULL_BRAKE, NO_BRAKE, BlindRadar, run_episode

from controller.oracle import OracleConfig, OracleController, WorldMirror
from env.brake_env import RadarBrakeEnv, RewardConfig
from env.scenarios import get_scenario

CFG = RewardConfig()


def totals(history):
    """Each reward term summed over the episode's steps."""
    out: dict[str, float] = {}
    for step in history[1:]:
        for k, v in step[4]["reward_terms"].items():
            out[k] = out.get(k, 0.0) + v
    return out


def oracle_run(scenario, margin_m=1.5, delay_steps=0):
    """The true oracle driving (optionally ``delay_steps`` late in releasing its onset)."""
    e = RadarBrakeEnv(scenario=scenario, radar=BlindRadar())
    oracle = OracleController(OracleConfig(margin_m=margin_m))
    obs, info = e.reset(seed=0)
    oracle.reset(scenario.capability)
    mirror = WorldMirror(scenario, e.dt)
    truth = mirror.reset(info)
    history, late = [(obs, 0.0, False, False, info)], 0
    while True:
        action = oracle.act_with_truth(obs, truth)
        if action[0] > 0 and late < delay_steps:
            late += 1
            action = NO_BRAKE
        out = e.step(action)
        history.append(out)
        obs, info = out[0], out[4]
        if out[2] or out[3]:
            return history
        truth = mirror.step(info)


def test_a_full_stop_in_the_window_behind_a_stopped_car_earns_the_bonus():
    hist = oracle_run(get_scenario("CCRs", ego_speed_kph=30.0), margin_m=1.5)
    info = hist[-1][4]
    assert not info["collision"] and info["truth"]["ego_speed_mps"] == 0.0
    assert CFG.stop_gap_min_m <= info["truth"]["gap_m"] <= CFG.stop_gap_max_m
    assert info["reward_terms"]["stop"] == pytest.approx(CFG.stop_bonus)


def test_braking_at_the_last_safe_onset_is_not_early_but_braking_seconds_before_is():
    sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=8.0)
    at_limit = totals(oracle_run(sc))
    assert at_limit["early_brake"] == 0.0
    early = run_episode(RadarBrakeEnv(scenario=sc, radar=BlindRadar()), FULL_BRAKE)
    assert totals(early)["early_brake"] < -1.0
    # The stop far short is priced too, capped.
    assert early[-1][4]["reward_terms"]["stop"] == pytest.approx(-CFG.short_stop_cap)


def test_braking_for_nothing_is_early_braking():
    e = RadarBrakeEnv(scenario="FA_parked_cars_80kph", radar=BlindRadar())
    hist = run_episode(e, np.array([0.2], np.float32))
    t = totals(hist)
    assert t["early_brake"] < 0.0
    assert sum(h[1] for h in hist) < sum(h[1] for h in run_episode(e, NO_BRAKE))


def test_creeping_toward_a_stopped_car_is_priced_every_second_and_at_truncation():
    sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=8.0)
    e = RadarBrakeEnv(scenario=sc, radar=BlindRadar())
    slow = {"v": False}

    def creep(k, obs):
        slow["v"] = slow["v"] or obs[0] < 5.0  # obs[0]: own speed; the lag slows it on
        return NO_BRAKE if slow["v"] else FULL_BRAKE

    hist = run_episode(e, creep)
    info = hist[-1][4]
    assert hist[-1][3] and not info["collision"] and info["truth"]["ego_speed_mps"] > 0.0
    t = totals(hist)
    # Every slow cycle but the last, which is priced by its outcome instead.
    slow_steps = sum(1 for h in hist[1:-1] if 0.0 < h[4]["truth"]["ego_speed_mps"]
                     < CFG.creep_speed_mps)
    assert t["creep"] == pytest.approx(-CFG.creep_weight * e.dt * slow_steps)
    assert slow_steps * e.dt > 5.0
    gap = info["truth"]["gap_m"]
    assert info["reward_terms"]["stop"] == pytest.approx(
        -min(CFG.short_stop_cap, CFG.short_stop_per_m * (gap - CFG.stop_gap_max_m)))


def test_comfort_terms_price_deceleration_and_jerk():
    sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=8.0)
    e = RadarBrakeEnv(scenario=sc, radar=BlindRadar())
    hard = totals(run_episode(e, FULL_BRAKE))
    gentle = totals(run_episode(e, np.array([0.3], np.float32)))
    assert hard["decel"] < gentle["decel"] < 0.0
    assert hard["jerk"] < gentle["jerk"] < 0.0


def test_any_collision_returns_less_than_any_of_the_bad_non_colliding_runs():
    sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=8.0)
    e = RadarBrakeEnv(scenario=sc, radar=BlindRadar())
    slightly_late = oracle_run(sc, margin_m=0.5, delay_steps=3)
    assert slightly_late[-1][4]["collision"]
    assert slightly_late[-1][4]["impact_speed_kph"] < 20.0
    bad = [run_episode(e, FULL_BRAKE), run_episode(e, np.array([0.1], np.float32))]
    bad.append(run_episode(e, lambda k, o: NO_BRAKE if o[0] < 5.0 or k > 200 else FULL_BRAKE))
    for hist in bad:
        assert not hist[-1][4]["collision"]
    worst_ok = min(sum(h[1] for h in hist) for hist in bad)
    assert sum(h[1] for h in slightly_late) < worst_ok


def test_reward_config_rejects_an_empty_success_window():
    with pytest.raises(ValueError, match="stop_gap_max_m"):
        RewardConfig(stop_gap_min_m=3.0, stop_gap_max_m=2.0)


def test_a_stop_behind_a_lead_still_braking_to_a_stop_is_priced_by_the_gap_it_will_leave():
    """FMVSS 127's lead braking 0.3 g from 12 m: the ego brakes fully once 8 m behind and
    stands before the lead does. The stop is priced by the gap once the lead stands
    (gap + v^2 / 2|a|), not as a standstill for nothing (which taught rolling on)."""
    e = RadarBrakeEnv(scenario="FMVSS127_braking_80kph_12m_0.3g", radar=BlindRadar())
    obs, info = e.reset(seed=0)
    while True:
        action = FULL_BRAKE if info["truth"]["gap_m"] < 8.0 else NO_BRAKE
        obs, _, terminated, truncated, info = e.step(action)
        if terminated or truncated:
            break
    t = info["truth"]
    assert not info["collision"] and t["ego_speed_mps"] == 0.0 and t["lead_speed_mps"] > 0.5
    final_gap = t["gap_m"] + t["lead_speed_mps"] ** 2 / (2.0 * -t["lead_accel_mps2"])
    expected = (CFG.stop_bonus if final_gap <= CFG.stop_gap_max_m
                else -min(CFG.short_stop_cap, CFG.short_stop_per_m * (final_gap - 3.0)))
    assert info["reward_terms"]["stop"] == pytest.approx(expected)
    assert expected > -CFG.short_stop_cap
