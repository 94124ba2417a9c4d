"""Brake controllers: the patent rule, staged TTC AEB, the oracle, the learned policy."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import (
    NO_BRAKE,
    LatchConfig,
    OracleController,
    StoppingDistanceConfig,
    StoppingDistanceController,
    TtcAebConfig,
    TtcAebController,
    action_to_decel,
    controller_names,
    decel_to_action,
    in_path,
    make_controller,
    require_capability,
    stopping_distance,
)
from controller.persistence import Persistence, PersistenceConfig
from controller.stopping_distance import contact_offset_sigma
from controller.ttc import (
    FB,
    FCW,
    NONE,
    PB1,
    PB2,
    stage_thresholds,
    time_to_collision,
    time_to_collision_accel,
)
from env.observation import EGO_DECEL, EGO_SPEED, EMPTY_RANGE_M, obs_size, track_index

MAX_BRAKE = 9.81
#: The rules alone: act on the first cycle a threat holds (no M-of-N persistence).
NOW = PersistenceConfig(m=1, n=1)


def make_obs(ego_speed: float, tracks: list[dict], k: int = 4, ego_decel: float = 0.0):
    """An observation vector with the given tracks (x, y, vx, vy relative; flags)."""
    obs = np.zeros(obs_size(k), dtype=np.float32)
    obs[EGO_SPEED] = ego_speed
    obs[EGO_DECEL] = ego_decel
    for slot in range(k):
        obs[track_index(slot, "range")] = EMPTY_RANGE_M
    for slot, t in enumerate(tracks):
        x, y = t["x"], t.get("y", 0.0)
        vx, vy = t.get("vx", 0.0), t.get("vy", 0.0)
        r = math.hypot(x, y)
        rr = (x * vx + y * vy) / r
        # d theta / dR along the relative motion: (d theta/dt) / (dR/dt)
        dtheta_dt = (x * vy - y * vx) / (r * r)
        dtheta_dr = dtheta_dt / rr if rr != 0 else 0.0
        angle = t.get("angle_valid", True)
        bound = t.get("beam_half_angle", math.pi / 2)  # without angle: the beam's bound
        values = {
            "present": 1.0,
            "confirmed": float(t.get("confirmed", True)),
            "range": r,
            "range_rate": rr,
            "lateral_offset": y if angle else r * math.sin(bound),
            "lateral_speed": vy if angle else 0.0,
            "azimuth": math.atan2(y, x) if angle else bound,
            "dtheta_dr": dtheta_dr if angle else 0.0,
            "angle_valid": float(angle),
        }
        for name, value in values.items():
            obs[track_index(slot, name)] = value
    return obs




# --- action mapping ------------------------------------------------------------------


def test_action_mapping_round_trips_and_no_brake_is_minus_one():
    assert decel_to_action(0.0, MAX_BRAKE)[0] == NO_BRAKE
    a = decel_to_action(4.905, MAX_BRAKE)
    assert a.dtype == np.float32 and a.shape == (1,)
    assert action_to_decel(a, MAX_BRAKE) == pytest.approx(4.905, rel=1e-6)
    assert decel_to_action(30.0, MAX_BRAKE)[0] == 1.0
    with pytest.raises(ValueError, match="max_brake_mps2"):
        decel_to_action(1.0, 0.0)


def test_capability_is_the_nominal_dry_road_car_and_never_the_friction():
    from env.scenarios import get_scenario
    from env.vehicle import VehicleCapability, VehicleParams

    wet = get_scenario("CCRs", mu=0.5, dead_time_s=0.2, actuator_tau_s=0.25)
    assert wet.capability == VehicleCapability(9.81, 0.2, 0.25)  # mu plays no part
    assert VehicleCapability.nominal(VehicleParams(max_brake_mps2=7.0)).max_decel_mps2 == 7.0
    assert VehicleCapability.nominal(VehicleParams(max_brake_mps2=12.0)).max_decel_mps2 == 9.81
    assert VehicleCapability().brake_delay_s == pytest.approx(0.4)
    assert require_capability("X", None) == VehicleCapability()
    with pytest.raises(ValueError, match="X.capability"):
        require_capability("X", {"max_decel_mps2": 9.81})
    with pytest.raises(ValueError, match="max_decel_mps2"):
        VehicleCapability(max_decel_mps2=0.0)
    c = TtcAebController(capability=VehicleCapability(6.0, 0.1, 0.3))
    assert c.capability.max_decel_mps2 == 6.0
    c.reset(VehicleCapability(8.0, 0.1, 0.3))
    assert c.capability.max_decel_mps2 == 8.0 and c.brake_estimate.limit_mps2 == 8.0


def test_registry_builds_each_controller_by_name():
    assert set(controller_names()) >= {"stopping_distance", "ttc", "oracle", "learned"}
    assert isinstance(make_controller("ttc", half_width_m=1.0), TtcAebController)
    assert make_controller("stopping_distance", alpha_mps2=4.0).config.alpha_mps2 == 4.0
    assert make_controller("oracle").deployable is False
    with pytest.raises(ValueError, match="controller name"):
        make_controller("autopilot")


# --- the patent's stopping distance ------------------------------------------------


def test_stopping_distance_hand_computed():
    # Stationary object: Va^2 / (2 alpha) = 20^2 / 10 = 40 m.
    assert stopping_distance(20.0, 20.0, 5.0) == pytest.approx(40.0)
    # Moving object, Va = 20, Vr = 10: 10 (40 - 10) / 10 = 30 m.
    assert stopping_distance(20.0, 10.0, 5.0) == pytest.approx(30.0)
    # Va = 25, Vr = 5, alpha = 8: 5 * 45 / 16 = 14.0625 m.
    assert stopping_distance(25.0, 5.0, 8.0) == pytest.approx(14.0625)
    # Within the stationary tolerance the stationary form applies: 40, not 19.5*20.5/10.
    assert stopping_distance(20.0, 19.5, 5.0, stationary_tolerance=1.0) == pytest.approx(40.0)
    assert stopping_distance(20.0, 18.0, 5.0, stationary_tolerance=1.0) == pytest.approx(39.6)
    # Oncoming (Vr > Va): own braking distance.
    assert stopping_distance(20.0, 30.0, 5.0) == pytest.approx(40.0)
    ra = stopping_distance(np.array([20.0, 20.0]), np.array([20.0, 10.0]), 5.0)
    np.testing.assert_allclose(ra, [40.0, 30.0])
    with pytest.raises(ValueError, match="alpha"):
        stopping_distance(20.0, 10.0, 0.0)


def test_the_two_forms_join_at_vr_equal_va():
    va = 22.0
    below = stopping_distance(va, np.nextafter(va, 0.0), 6.0)  # moving form
    at = stopping_distance(va, va, 6.0)  # stationary form
    assert below == pytest.approx(at, rel=1e-12)
    assert at == pytest.approx(va * va / 12.0)


@settings(max_examples=60, deadline=None)
@given(
    va=st.floats(1.0, 60.0),
    frac=st.floats(0.0, 0.999),
    alpha=st.floats(1.0, 10.0),
)
def test_moving_form_is_own_minus_object_braking_distance(va, frac, alpha):
    vr = frac * va
    own = va * va / (2 * alpha)
    obj = (va - vr) ** 2 / (2 * alpha)  # the object's ground speed is Va - Vr
    assert stopping_distance(va, vr, alpha) == pytest.approx(own - obj, rel=1e-9, abs=1e-9)


# --- the in-path tests ---------------------------------------------------------------


def _geometry(x, y):
    r = math.hypot(x, y)
    theta = math.atan2(y, x)
    dtheta_dr = -y / (x * r)  # approaching along x at fixed y
    return theta, dtheta_dr, r


def test_in_path_rejects_a_stopped_car_in_the_adjacent_lane_and_accepts_one_ahead():
    adjacent = _geometry(40.0, 3.5)
    ahead = _geometry(40.0, 0.3)
    assert not in_path(*adjacent, l_path=1.2)
    assert in_path(*ahead, l_path=1.2)
    # Each test alone: the adjacent car fails both.
    theta, dth, r = adjacent
    assert abs(theta) > 1.2 / r and abs(dth) > 1.2 / r**2


def test_contact_test_tolerates_lateral_speed_noise_but_not_a_target_leaving():
    # A stopped car at 50 % overlap (centre line 0.9 m off), 30 m ahead at 15 m/s
    # (TTC 2 s). A lateral speed error of +0.3 m/s (the tracker's RMS) moves the
    # offset extrapolated to contact to 1.5 m: the bare patent test (l = 1.2 m)
    # vetoes it; with the tolerance (2 sigma of the extrapolation, 1.3 m) it passes.
    x, y, v = 30.0, 0.9, 15.0
    r = math.hypot(x, y)
    theta = math.atan2(y, x)

    def dtheta_dr(vy):
        return (x * vy - y * -v) / (r * r * ((x * -v + y * vy) / r))

    sig = contact_offset_sigma(r, v, 0.2, 0.3)
    assert sig == pytest.approx(math.hypot(0.2, r / v * 0.3))
    noisy = dtheta_dr(0.3)
    assert not in_path(theta, noisy, r, 1.2)
    assert in_path(theta, noisy, r, 1.2, 2.0 * sig)
    # Really leaving the path at 1.5 m/s: extrapolated 3.9 m off, rejected either way.
    assert not in_path(theta, dtheta_dr(1.5), r, 1.2, 2.0 * sig)
    # The tolerance never admits an object outside the corridor now (the position test).
    assert not in_path(math.atan2(3.5, x), 0.0, math.hypot(x, 3.5), 1.2, 10.0)
    # Not closing: nothing to extrapolate, sigma_y alone.
    assert contact_offset_sigma(30.0, -1.0, 0.2, 0.3) == pytest.approx(0.2)


def test_patent_rule_with_tolerance_brakes_for_a_50pct_overlap_car_despite_noise():
    # 22 m ahead at 15 m/s: inside Ra + margin = 24.5 m; +0.3 m/s of lateral speed
    # error extrapolates the 0.9 m offset to 1.34 m at contact.
    obs = make_obs(15.0, [{"x": 22.0, "y": 0.9, "vx": -15.0, "vy": 0.3}])
    bare = StoppingDistanceConfig(path_sigmas=0.0, persistence=NOW)
    assert not StoppingDistanceController(bare).assess(obs)[1].any()  # noise vetoes
    tolerant = StoppingDistanceConfig(persistence=NOW)
    danger, _ = StoppingDistanceController(tolerant).assess(obs)
    assert danger.any()


def test_persistence_is_the_mth_largest_level_of_the_window():
    p = Persistence(PersistenceConfig(m=2, n=3))
    assert [p.update(x) for x in (4, 0, 0, 3, 2, 0, 1, 1)] == [0, 0, 0, 0, 2, 2, 1, 1]
    p.reset()
    assert p.update(True) == 0 and p.update(True) == 1
    with pytest.raises(ValueError, match="PersistenceConfig.m"):
        PersistenceConfig(m=4, n=3)


def test_rules_ignore_a_single_cycle_threat_and_act_on_one_that_holds():
    danger = make_obs(20.0, [{"x": 30.0, "vx": -20.0}])  # TTC 1.5 s, inside Ra + margin
    clear = make_obs(20.0, [{"x": 30.0, "y": 3.5, "vx": -20.0}])
    for make in (
        lambda: StoppingDistanceController(StoppingDistanceConfig()),
        lambda: TtcAebController(TtcAebConfig()),
    ):
        c = make()
        assert [c.act(o)[0] > 0 for o in (danger, clear, clear, danger, clear)] == [
            False] * 5
        c = make()
        assert [c.act(o)[0] > 0 for o in (danger, danger, clear)] == [False, True, True]


def test_patent_rule_brakes_for_the_car_ahead_not_the_one_in_the_next_lane():
    cfg = StoppingDistanceConfig(
        alpha_mps2=5.0, include_brake_delay=False, l_path_m=1.2, margin_m=2.0, persistence=NOW
    )
    # Ego 20 m/s: Ra = 40 m, danger inside 42 m.
    for y, expect in ((3.5, False), (0.3, True)):
        c = StoppingDistanceController(cfg)
        a = c.act(make_obs(20.0, [{"x": 40.0, "y": y, "vx": -20.0}]))
        assert bool(a[0] > 0) is expect and c.warning is expect
    # Outside the stopping distance: no danger.
    c = StoppingDistanceController(cfg)
    assert c.act(make_obs(20.0, [{"x": 45.0, "y": 0.0, "vx": -20.0}]))[0] == NO_BRAKE
    # An unconfirmed track is ignored.
    c = StoppingDistanceController(cfg)
    obs = make_obs(20.0, [{"x": 30.0, "vx": -20.0, "confirmed": False}])
    assert c.act(obs)[0] == NO_BRAKE


def test_rules_do_not_claim_a_track_without_angle_in_path_beyond_its_beam():
    # A range-only track 40 m ahead closing at 20 m/s: in danger range, but the radar
    # cannot tell which lane it is in, so neither rule brakes for it.
    far = {"x": 40.0, "y": 3.5, "vx": -20.0, "angle_valid": False}
    assert StoppingDistanceController(StoppingDistanceConfig(persistence=NOW)).act(
        make_obs(20.0, [far]))[0] == NO_BRAKE
    assert TtcAebController(TtcAebConfig(persistence=NOW)).act(
        make_obs(20.0, [{**far, "x": 20.0}]))[0] == NO_BRAKE
    # With a 10 deg beam, at 6 m the whole beam (+-1.04 m) is inside the path: both brake.
    near = {"x": 6.0, "y": 0.0, "vx": -10.0, "angle_valid": False,
            "beam_half_angle": math.radians(10.0)}
    assert StoppingDistanceController(StoppingDistanceConfig(persistence=NOW)).act(
        make_obs(10.0, [near]))[0] > 0
    assert TtcAebController(TtcAebConfig(persistence=NOW)).act(make_obs(10.0, [near]))[0] > 0


def test_patent_rule_uses_the_moving_form_for_a_slower_lead():
    cfg = StoppingDistanceConfig(
        alpha_mps2=5.0, include_brake_delay=False, margin_m=0.0, persistence=NOW
    )
    # Va = 20, lead at 10 m/s (Vr = 10): Ra = 30 m. At 31 m no danger, at 29 m danger.
    assert (
        StoppingDistanceController(cfg).act(make_obs(20.0, [{"x": 31.0, "vx": -10.0}]))[0] < 0
    )
    assert (
        StoppingDistanceController(cfg).act(make_obs(20.0, [{"x": 29.0, "vx": -10.0}]))[0] > 0
    )


def test_patent_rule_latches_until_standstill_for_a_stopped_car():
    cfg = StoppingDistanceConfig(
        alpha_mps2=5.0, include_brake_delay=False, margin_m=2.0, persistence=NOW
    )
    c = StoppingDistanceController(cfg)
    assert c.act(make_obs(20.0, [{"x": 40.0, "vx": -20.0}]))[0] > 0
    # Braking hard: now Ra = 5^2/10 = 2.5 m << 20 m, but the latch holds.
    assert c.act(make_obs(5.0, [{"x": 20.0, "vx": -5.0}]))[0] > 0
    assert c.act(make_obs(0.3, [{"x": 15.0, "vx": -0.3}]))[0] > 0
    assert c.act(make_obs(0.0, [{"x": 15.0, "vx": 0.0}]))[0] == NO_BRAKE
    c.reset()
    assert not c.warning


def test_patent_rule_releases_once_a_slower_lead_is_matched():
    cfg = StoppingDistanceConfig(
        persistence=NOW, latch=LatchConfig(release_cycles=2)
    )
    c = StoppingDistanceController(cfg)
    assert c.act(make_obs(20.0, [{"x": 20.0, "vx": -10.0}]))[0] > 0
    matched = make_obs(10.1, [{"x": 12.0, "vx": -0.1}])
    assert c.act(matched)[0] > 0  # one clear cycle: still held
    assert c.act(matched)[0] == NO_BRAKE  # second: released


def test_latch_holds_while_the_track_wanders_but_not_for_the_next_lane():
    cfg = StoppingDistanceConfig(
        persistence=NOW, latch=LatchConfig(release_cycles=2)
    )
    c = StoppingDistanceController(cfg)
    assert c.act(make_obs(20.0, [{"x": 40.0, "y": 0.2, "vx": -20.0}]))[0] > 0
    # Close in, the track of a wide car wanders 1.6 m sideways: outside the trigger
    # corridor (l_path 1.2 m) but inside the hold corridor (2.5 m): still braking.
    wander = make_obs(15.0, [{"x": 20.0, "y": 1.6, "vx": -15.0}])
    assert not c.assess(wander)[0].any()
    for _ in range(4):
        assert c.act(wander)[0] > 0
    # Only a car in the adjacent lane left: released after two clear cycles.
    adjacent = make_obs(15.0, [{"x": 20.0, "y": 3.5, "vx": -15.0}])
    assert c.act(adjacent)[0] > 0
    assert c.act(adjacent)[0] == NO_BRAKE


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="alpha_mps2"):
        StoppingDistanceConfig(alpha_mps2=-1.0)
    with pytest.raises(ValueError, match="l_path_m"):
        StoppingDistanceConfig(l_path_m=0.0)
    with pytest.raises(ValueError, match="pb2_share"):
        TtcAebConfig(pb1_share=0.6, pb2_share=0.5)
    with pytest.raises(ValueError, match="release_cycles"):
        LatchConfig(release_cycles=0)


# --- staged TTC AEB -----------------------------------------------------------------


def test_stage_thresholds_hand_computed():
    cfg = TtcAebConfig()
    # v = 20 m/s on a 9.8 m/s^2 car: FCW 1.2 + 20/4 + 0.1 = 6.3; PB1 20/3.8 + 0.1;
    # PB2 20/5.3 + 0.1; FB 20/9.8 + 0.1 (the stages are shares of the nominal limit).
    expected = [6.3, 20 / 3.8 + 0.1, 20 / 5.3 + 0.1, 20 / 9.8 + 0.1]
    np.testing.assert_allclose(stage_thresholds(20.0, cfg, 9.8), expected)
    # Once the brake has shown a slippery road (limit 5 m/s^2), the stages are capped
    # there and full braking must start earlier.
    assert stage_thresholds(20.0, cfg, 9.8, 0.0, 5.0)[3] == pytest.approx(20 / 5.0 + 0.1)
    np.testing.assert_allclose(cfg.stage_decels(9.8, 5.0), [3.8, 5.0, 5.0])
    np.testing.assert_allclose(time_to_collision([40.0, 40.0], [-20.0, 1.0]), [2.0, np.inf])


def test_stage_thresholds_include_the_brake_delay():
    cfg = TtcAebConfig()
    plain = stage_thresholds(20.0, cfg, 9.81)
    delayed = stage_thresholds(20.0, cfg, 9.81, 0.4)
    np.testing.assert_allclose(delayed - plain, [0.0, 0.4, 0.4, 0.4])  # FCW: the driver's


def test_enhanced_ttc_solves_constant_relative_acceleration():
    # R = 20 m, closing at 5 m/s and closing faster by 2 m/s^2: 20 - 5 t - t^2 = 0.
    assert time_to_collision_accel(20.0, -5.0, -2.0) == pytest.approx((-5 + math.sqrt(105)) / 2)
    assert time_to_collision_accel(20.0, -5.0, 0.0) == pytest.approx(4.0)
    assert time_to_collision_accel(20.0, -5.0, 1.0) == math.inf  # closing stops at 12.5 m
    # Closing slows by 0.5 m/s^2 but not enough: 20 - 5 t + t^2 / 4 = 0, t = 10 - 2 sqrt(5).
    assert time_to_collision_accel(20.0, -5.0, 0.5) == pytest.approx(10.0 - 2.0 * math.sqrt(5.0))


def test_ttc_sees_a_braking_lead_coming_through_its_closing_acceleration():
    # Both at 20 m/s, 15 m apart; the lead brakes at 4 m/s^2. The range rate grows
    # by 0.2 m/s per cycle: plain TTC (R / closing) stays above PB1's threshold
    # (5.4 s) for 0.5 s, the enhanced TTC crosses it within a few cycles.
    cfg = TtcAebConfig(persistence=NOW)
    plain = TtcAebController(replace(cfg, min_closing_accel_mps2=1e9))
    enhanced = TtcAebController(cfg)
    first = {}
    x, closing = 15.0, 0.0
    for k in range(12):
        obs = make_obs(20.0, [{"x": x, "vx": -closing}])
        for c in (plain, enhanced):
            if c.act(obs)[0] > 0:
                first.setdefault(c, k)
        closing += 4.0 * 0.05
        x -= closing * 0.05
    assert enhanced in first and first[enhanced] <= 5
    assert plain not in first


def test_ttc_stages_trigger_in_order_on_a_closing_track():
    cfg = TtcAebConfig()
    c = TtcAebController(cfg)
    v, dt = 20.0, 0.05
    thresholds = stage_thresholds(v, cfg, MAX_BRAKE, c.capability.brake_delay_s)
    first_ttc = {}
    stages = []
    decel = 0.0  # the car's own measured deceleration: what the last action achieved
    for k in range(400):
        x = 150.0 - v * dt * k
        if x <= 1.0:
            break
        decel = action_to_decel(c.act(make_obs(v, [{"x": x, "vx": -v}], ego_decel=decel)),
                                MAX_BRAKE)
        stages.append(c.stage)
        first_ttc.setdefault(c.stage, x / v)
    assert stages == sorted(stages)  # only escalates
    assert [s for s in (FCW, PB1, PB2, FB) if s in first_ttc] == [FCW, PB1, PB2, FB]
    # Each stage holds from the cycle its threshold is crossed; 2-of-3 persistence
    # acts on the second such cycle, dt later.
    lag = (cfg.persistence.m - 1) * dt
    for stage in (FCW, PB1, PB2, FB):
        ttc = first_ttc[stage]
        assert thresholds[stage - 1] - dt - lag <= ttc < thresholds[stage - 1] - lag
    # Demands follow the stages: FB is the car's full limit.
    assert action_to_decel(c.act(make_obs(v, [{"x": 5.0, "vx": -v}])), MAX_BRAKE) == (
        pytest.approx(9.81)
    )


def test_ttc_ignores_the_adjacent_lane_and_warns_before_braking():
    cfg = TtcAebConfig(persistence=NOW)
    c = TtcAebController(cfg)
    assert c.act(make_obs(20.0, [{"x": 30.0, "y": 3.5, "vx": -20.0}]))[0] == NO_BRAKE
    assert c.stage == NONE and not c.warning
    # TTC 6 s < 6.3 s: warning only, no brake.
    assert c.act(make_obs(20.0, [{"x": 120.0, "y": 0.5, "vx": -20.0}]))[0] == NO_BRAKE
    assert c.stage == FCW and c.warning


def test_ttc_latch_holds_then_releases_when_the_track_is_gone():
    cfg = TtcAebConfig(
        latch=LatchConfig(release_cycles=3), persistence=NOW
    )
    c = TtcAebController(cfg)
    c.act(make_obs(20.0, [{"x": 70.0, "vx": -20.0}]))  # TTC 3.5 s: PB2
    assert c.stage == PB2
    # TTC back up to 5 s (still closing on a stopped car): stays at PB2.
    c.act(make_obs(15.0, [{"x": 75.0, "vx": -15.0}]))
    assert c.stage == PB2
    empty = make_obs(15.0, [])
    for _ in range(2):
        assert c.act(empty)[0] > 0
    assert c.act(empty)[0] == NO_BRAKE and c.stage == NONE


# --- the oracle ------------------------------------------------------------------------


def test_oracle_says_it_is_not_deployable():
    assert OracleController.deployable is False
    assert "NOT DEPLOYABLE" in (OracleController.__doc__ or "")


# --- the learned policy ---------------------------------------------------------------


class _ToyBrakeEnv:
    """Stand-in env factory (gymnasium) with the real observation size."""

    @staticmethod
    def make():
        import gymnasium as gym

        class Toy(gym.Env):
            observation_space = gym.spaces.Box(-300.0, 300.0, (obs_size(),), np.float32)
            action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

            def reset(self, seed=None, options=None):
                super().reset(seed=seed)
                self._t = 0
                return self._obs(), {}

            def _obs(self):
                o = self.np_random.normal(0.0, 1.0, obs_size()).astype(np.float32)
                o[EGO_SPEED] = self.np_random.uniform(0.0, 30.0)
                self._last = o
                return o

            def step(self, action):
                # Brake in proportion to own speed: something learnable.
                target = self._last[EGO_SPEED] / 15.0 - 1.0
                reward = -float((action[0] - target) ** 2)
                self._t += 1
                return self._obs(), reward, False, self._t >= 16, {}

        return Toy()


def _train_tiny(tmp_path, algo):
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(1)  # a tiny MLP: extra threads only fight the other processes
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([_ToyBrakeEnv.make]), clip_obs=5.0)
    if algo == "ppo":
        model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
        model.set_logger(Logger(None, []))  # no empty /tmp/SB3-<time> dir per learn()
        model.learn(256)
    else:
        model = SAC("MlpPolicy", venv, learning_starts=32, batch_size=16, seed=0, device="cpu")
        model.set_logger(Logger(None, []))
        model.learn(48)
    model.save(tmp_path / "model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    venv.training = False
    return model, venv


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_learned_controller_saves_reloads_and_acts_like_the_policy(tmp_path, algo):
    from controller.learned import LearnedController, detect_algo

    model, venv = _train_tiny(tmp_path, algo)
    assert detect_algo(tmp_path / "model.zip") == algo
    with pytest.warns(UserWarning, match="unpickling"):  # an SB3 pickle: ours, and it says so
        ctrl = LearnedController.load(tmp_path, trust_pickle=True)
    assert ctrl.algo == algo
    rng = np.random.default_rng(1)
    for _ in range(5):
        obs = rng.normal(0.0, 20.0, obs_size()).astype(np.float32)
        obs[EGO_SPEED] = rng.uniform(0.0, 30.0)
        # The manual transform equals VecNormalize's own (frozen) one, clip included.
        np.testing.assert_allclose(
            ctrl.normalize(obs), venv.normalize_obs(obs), rtol=1e-5, atol=1e-5
        )
        a = ctrl.act(obs)
        assert a.shape == (1,) and a.dtype == np.float32 and -1.0 <= a[0] <= 1.0
        expect, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        assert a[0] == pytest.approx(float(np.clip(expect, -1, 1)[0]), abs=1e-5)
        np.testing.assert_array_equal(ctrl.act(obs), a)  # deterministic


def test_learned_controller_loads_from_the_zip_and_by_name_and_needs_statistics(tmp_path):
    from controller.learned import LearnedController

    _train_tiny(tmp_path, "ppo")
    with pytest.warns(UserWarning, match="unpickling"):
        by_zip = LearnedController.load(tmp_path / "model.zip", algo="ppo", trust_pickle=True)
    with pytest.warns(UserWarning, match="unpickling"):
        by_name = make_controller("learned", path=tmp_path, trust_pickle=True)
    obs = make_obs(20.0, [{"x": 30.0, "vx": -20.0}])
    np.testing.assert_array_equal(by_zip.act(obs), by_name.act(obs))
    (tmp_path / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="vecnormalize"), pytest.warns(UserWarning):
        LearnedController.load(tmp_path, trust_pickle=True)
    with pytest.warns(UserWarning, match="unpickling"):
        raw = LearnedController.load(tmp_path, normalize=False, trust_pickle=True)
    np.testing.assert_array_equal(raw.normalize(obs), obs)


# --- closed loop on ground-truth tracks (no radar): the oracle and the rules -----------


def _simulate(ctrl, v0_kph, gap0_m, lead_kph=0.0, lead_decel=0.0, lead_brake_at_s=0.0, t_max=12.0,
              mu=1.0):
    """Ego (env.vehicle) behind one lead (env.traffic); tracks are the truth (a perfect
    tracker). The oracle gets the GroundTruth, the others the observation only."""
    from controller.oracle import GroundTruth
    from env.traffic import Braking, Traffic, car
    from env.vehicle import EgoVehicle, VehicleParams
    from train.scoring import EpisodeTrace

    dt = 0.05
    ego = EgoVehicle(VehicleParams(mu=mu), dt, v0_kph / 3.6)
    behaviour = Braking(start_s=lead_brake_at_s, decel_mps2=lead_decel) if lead_decel else None
    traffic = Traffic([car(gap0_m, 0.0, lead_kph, behaviour)])
    ctrl.reset()
    rows = []
    t = 0.0
    while t < t_max:
        lead = traffic.lead(ego.position_m, ego.speed_mps, 4.5, 1.8)
        gap, closing = lead.gap_m, lead.closing_speed_mps
        ttc = lead.ttc_s
        obs = make_obs(ego.speed_mps, [{"x": gap, "vx": -closing}], ego_decel=ego.decel_mps2)
        if ctrl.reads_ground_truth:
            a = ctrl.act_with_truth(obs, GroundTruth(ego.clone(), traffic, 4.5, 1.8))
        else:
            a = ctrl.act(obs)
        demand = action_to_decel(a, ego.params.brake_limit_mps2)
        rows.append(
            dict(
                time_s=t,
                gap_m=gap,
                closing_speed_mps=closing,
                ttc_s=ttc,
                ego_speed_mps=ego.speed_mps,
                decel_mps2=ego.decel_mps2,
                brake_demand_mps2=demand,
                warning=ctrl.warning,
            )
        )
        if gap <= 0.0 or ego.stopped:
            break
        traffic.step(dt, ego.position_m, ego.speed_mps)
        ego.step(demand)
        t += dt
    return EpisodeTrace.from_steps(rows)


def test_oracle_brakes_at_the_analytic_last_moment_for_a_stopped_car():
    from env.vehicle import VehicleParams

    p = VehicleParams()
    v0, dt, margin = 50.0 / 3.6, 0.05, 0.5
    a_max, tau, td = p.brake_limit_mps2, p.actuator_tau_s, p.dead_time_s
    # Full brake from t = 0 through dead time Td and lag tau (stop long after tau):
    # distance = v Td + v tau + v^2 / (2 A) - A tau^2 / 2.
    d_stop = v0 * td + v0 * tau + v0 * v0 / (2 * a_max) - a_max * tau * tau / 2
    assert d_stop == pytest.approx(14.95, abs=0.01)
    oracle = OracleController()
    trace = _simulate(oracle, 50.0, gap0_m=60.0)
    onset = int(np.flatnonzero(trace.brake_demand_mps2 > 0)[0])
    gap_at_onset = trace.gap_m[onset]
    final_gap = trace.gap_m[-1]
    # It waits while waiting one more cycle keeps the margin: the onset gap lies in
    # [d + margin, d + margin + v dt), the final gap in [margin, margin + v dt);
    # 0.3 m allows for the Pade dead time and the discrete steps.
    tol = 0.3
    assert d_stop + margin - tol <= gap_at_onset < d_stop + margin + v0 * dt + tol
    assert margin - tol <= final_gap < margin + v0 * dt + tol
    assert trace.ego_speed_mps[-1] == 0.0
    assert oracle.rollouts < 15  # the analytic bound skips the far-off cycles


def test_oracle_keeps_its_margin_behind_a_braking_lead():
    trace = _simulate(OracleController(), 50.0, 12.0, lead_kph=50.0, lead_decel=6.0)
    assert trace.gap_m.min() >= 0.5 - 0.3


@pytest.mark.parametrize("v0_kph", [30.0, 50.0, 80.0])
def test_rules_avoid_a_stopped_car_and_the_oracle_brakes_last(v0_kph):
    from train.scoring import episode_record

    gap0 = 4.0 * v0_kph / 3.6  # Euro NCAP runs start at TTC 4 s
    records = {}
    for ctrl in (
        StoppingDistanceController(),
        TtcAebController(),
        OracleController(),
    ):
        trace = _simulate(ctrl, v0_kph, gap0)
        records[ctrl.name] = episode_record(trace, "CCRs", ctrl.name, threat_expected=True)
    for name, rec in records.items():
        assert not rec["collided"], name
        assert rec["brake_onset_ttc_s"] is not None, name
    oracle_onset = records["oracle"]["brake_onset_ttc_s"]
    assert oracle_onset < records["stopping_distance"]["brake_onset_ttc_s"]
    assert oracle_onset < records["ttc"]["brake_onset_ttc_s"]
    # The staged AEB warns before it brakes.
    assert records["ttc"]["warning_ttc_s"] >= records["ttc"]["brake_onset_ttc_s"]


# --- through the radar and the tracker ---------------------------------------------------


@pytest.mark.parametrize(
    "scenario", ["FA_adjacent_stopped_80kph", "FA_abreast_60kph", "FA_parked_cars_80kph"]
)
def test_rules_do_not_brake_for_cars_beside_the_path_seen_by_the_radar(scenario):
    # The whole chain (fmcw_dbf radar, tracker, observation). The run is driven
    # without braking and both rules are asked every cycle: if neither ever
    # brakes, that is the run each of them would have had. Cars in the next
    # lane used to become phantom tracks at |y| ~ 1 m (a wide car's detections
    # spread over its face, taken for its centre), and the staged AEB braked.
    from env.brake_env import RadarBrakeEnv

    env = RadarBrakeEnv(scenario=scenario)
    rules = [StoppingDistanceController(), TtcAebController()]
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        for rule in rules:
            assert rule.act(obs)[0] == NO_BRAKE, (rule.name, info["time_s"])
        obs, _, terminated, truncated, info = env.step(np.array([NO_BRAKE], np.float32))
        done = terminated or truncated
    assert not info["collision"]


def test_patent_rule_avoids_a_50pct_overlap_stopped_car_seen_by_the_radar():
    # CCRs at 55 km/h, 50 % overlap: the track used to sit on the target's outer
    # half (0.5 m off its centre line, outside the 1.2 m corridor) and the rule
    # braked too late (impact at 20-50 km/h).
    from env.brake_env import RadarBrakeEnv

    env = RadarBrakeEnv(scenario="CCRs_55kph_50pct")
    rule = StoppingDistanceController()
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(rule.act(obs))
        done = terminated or truncated
    assert not info["collision"]
    assert info["truth"]["ego_speed_mps"] == 0.0


# --- the contract: observation only; the oracle's truth; the brake estimate ------------


def test_deployable_controllers_act_on_the_observation_alone_and_the_oracle_on_truth():
    import inspect

    for ctrl in (StoppingDistanceController(), TtcAebController()):
        assert list(inspect.signature(ctrl.act).parameters) == ["obs"]
        assert ctrl.deployable and not ctrl.reads_ground_truth
    with pytest.raises(TypeError, match="act_with_truth"):
        OracleController().act(make_obs(20.0, []))
    with pytest.raises(ValueError, match="GroundTruth"):
        OracleController().act_with_truth(make_obs(20.0, []), {"gap_m": 10.0})


def test_brake_estimate_learns_a_wet_road_only_once_the_brake_saturates():
    from controller import BrakeResponseEstimate
    from env.vehicle import EgoVehicle, VehicleCapability, VehicleParams

    cap = VehicleCapability()  # 9.81 m/s^2, 0.1 s + 0.3 s
    wet = VehicleParams(mu=0.5)  # gives 4.905 m/s^2

    def run(fraction: float, cycles: int = 30) -> BrakeResponseEstimate:
        est, car = BrakeResponseEstimate(cap, 0.05), EgoVehicle(wet, 0.05, 25.0)
        for _ in range(cycles):
            est.observe(car.decel_mps2, car.speed_mps)
            est.commanded(fraction)
            car.step(fraction * cap.max_decel_mps2)  # the env's mapping: a share of nominal
        est.observe(car.decel_mps2, car.speed_mps)
        return est

    # Asking for less than the road gives shows nothing but a lower bound.
    for fraction in (0.2, 0.45):
        est = run(fraction)
        assert est.limit_mps2 == 9.81 and not est.measured
        assert est.lower_bound_mps2 == pytest.approx(fraction * 9.81, rel=0.02)
    # Full demand saturates 0.3 s after onset (dead time + tau ln 2): the plateau is mu g.
    est = run(1.0, cycles=4)
    assert not est.measured and est.limit_mps2 == 9.81
    est = run(1.0, cycles=8)
    assert est.measured and est.limit_mps2 == pytest.approx(4.905, rel=0.01)
    # A stopping car teaches nothing.
    est = BrakeResponseEstimate(cap, 0.05)
    for _ in range(20):
        est.commanded(1.0)
    assert est.observe(0.0, 0.5) == 9.81 and not est.measured


def test_oracle_brakes_for_the_stopped_car_a_cut_out_reveals():
    # The nearest in-path object (the lead) leaves; the stopped car beyond it is the
    # threat. An oracle that looked only at the nearest in-path object braked too late.
    from controller.oracle import WorldMirror
    from env.brake_env import RadarBrakeEnv

    for name in ("CutOut_80kph", "CutOut_50kph"):
        env = RadarBrakeEnv(scenario=name)
        oracle = OracleController()
        obs, info = env.reset(seed=0)
        mirror = WorldMirror(env.scenario, env.dt)
        truth = mirror.reset(info)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(oracle.act_with_truth(obs, truth))
            done = terminated or truncated
            if not done:
                truth = mirror.step(info)  # raises if the mirror left the env's truth
        assert not info["collision"], name
        assert info["truth"]["ego_speed_mps"] == 0.0 and 0.2 < info["truth"]["gap_m"] < 2.0


def test_a_stopped_car_too_close_to_stop_for_is_physically_unavoidable():
    from controller.oracle import GroundTruth, physically_unavoidable
    from env.traffic import Traffic, car
    from env.vehicle import EgoVehicle, VehicleParams

    v = 50.0 / 3.6  # full braking from now needs about 15 m (see the analytic test)
    for gap, expect in ((10.0, True), (20.0, False)):
        truth = GroundTruth(EgoVehicle(VehicleParams(), 0.05, v), Traffic([car(gap)]), 4.5, 1.8)
        assert physically_unavoidable(truth) is expect
    # On a wet road (mu 0.5) 20 m is no longer enough.
    wet = GroundTruth(EgoVehicle(VehicleParams(mu=0.5), 0.05, v), Traffic([car(20.0)]), 4.5, 1.8)
    assert physically_unavoidable(wet)


def test_ttc_stage_demands_its_own_deceleration_and_escalates_once_snow_shows():
    # PB1 asks for 3.8 m/s^2 (its share of the nominal limit) on every road. On snow
    # (2.94 m/s^2) the tyres saturate, the car's own deceleration shows the limit, and the
    # stopping times computed with it put the same TTC (5 s at 20 m/s) in full braking;
    # on a dry road PB1 holds.
    from env.vehicle import EgoVehicle, VehicleParams

    stages = {}
    for mu in (1.0, 0.3):
        c = TtcAebController(TtcAebConfig(persistence=NOW))
        car = EgoVehicle(VehicleParams(mu=mu), 0.05, 20.0)
        fractions = []
        for _ in range(40):
            a = c.act(make_obs(20.0, [{"x": 100.0, "vx": -20.0}], ego_decel=car.decel_mps2))
            fractions.append(float(a[0]))
            car.step(action_to_decel(a, MAX_BRAKE))
        assert fractions[0] == pytest.approx(3.8 / 9.8, rel=1e-3)
        stages[mu] = c.stage
        if mu == 0.3:
            assert c.brake_estimate.measured
            assert c.brake_estimate.limit_mps2 == pytest.approx(0.3 * MAX_BRAKE, rel=0.01)
            assert fractions[-1] == 1.0
        else:
            assert not c.brake_estimate.measured
            assert car.decel_mps2 == pytest.approx(3.8 / 9.8 * MAX_BRAKE, rel=5e-3)
    assert stages == {1.0: PB1, 0.3: FB}
