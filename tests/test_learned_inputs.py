"""What the learned policy reads besides the observation: the brake limit its own braking
shows (controller.capability.BrakeResponseEstimate) and confirmed tracks only; and the
teacher whose light probe cannot show the road."""

from __future__ import annotations

import numpy as np
import pytest

from controller.capability import BrakeResponseEstimate
from controller.learned import CAPABILITY_FEATURES, capability_features, confirmed_tracks
from env.observation import EMPTY_RANGE_M, FIELD, N_EGO, N_TRACK_FIELDS, TTC_CAP_S, obs_size
from env.scenarios import get_scenario
from env.vehicle import EgoVehicle, VehicleCapability, VehicleParams
from train.distill import ComfortTeacher, collect_episode


def drive(params: VehicleParams, fractions: list[float], est: BrakeResponseEstimate) -> list:
    """The car driven by brake fractions of its nominal limit, as the env maps them; the
    estimate after each cycle's measurement."""
    ego = EgoVehicle(params, 0.05, 20.0)
    nominal = params.nominal_brake_limit_mps2
    out = []
    for f in fractions:
        out.append(est.observe(ego.decel_mps2, ego.speed_mps))
        est.commanded(f)
        ego.step(f * nominal)
    out.append(est.observe(ego.decel_mps2, ego.speed_mps))
    return out


@pytest.mark.parametrize("mu, cap", [(0.5, None), (0.3, None), (0.3, 6.0)])
def test_a_light_brake_on_a_wet_road_reveals_nothing(mu, cap):
    # The same light demand gives the same deceleration on any road with grip to spare:
    # the estimate keeps the nominal limit, unmeasured, and learns only a lower bound.
    # (Under the old mapping, action x the road's limit, a 5 % probe showed mu at once.)
    params = VehicleParams(mu=mu, actuator_tau_s=0.3, dead_time_s=0.15, max_brake_mps2=cap)
    est = BrakeResponseEstimate(VehicleCapability.nominal(params), 0.05)
    nominal = est.limit_mps2
    assert drive(params, [0.0] * 10, est)[-1] == nominal and not est.measured
    for fraction in (0.05, 0.2):  # 0.49 and 1.96 m/s^2 on the default car: below 0.3 g
        est.reset(VehicleCapability.nominal(params))
        seen = drive(params, [fraction] * 30 + [0.0] * 4, est)
        assert not est.measured and set(seen) == {nominal} and est.share == 1.0
        assert est.lower_bound_mps2 == pytest.approx(fraction * nominal, rel=0.02)


@pytest.mark.parametrize("mu, cap", [(0.5, None), (0.3, None), (0.3, 6.0), (0.7, None)])
def test_a_hard_brake_reveals_mu_g_once_it_saturates(mu, cap):
    # Full demand saturates the tyres within tau ln(nominal / (nominal - mu g)) after
    # the dead time; from the next measurement the estimate is mu g to 1 %.
    params = VehicleParams(mu=mu, actuator_tau_s=0.3, dead_time_s=0.15, max_brake_mps2=cap)
    limit, nominal = params.brake_limit_mps2, params.nominal_brake_limit_mps2
    est = BrakeResponseEstimate(VehicleCapability.nominal(params), 0.05)
    seen = drive(params, [1.0] * 20 + [0.0] * 10, est)  # the release keeps the estimate
    assert est.measured and seen[-1] == pytest.approx(limit, rel=0.01)
    assert est.share == pytest.approx(limit / nominal, rel=0.01)
    saturates_s = 0.15 + 0.3 * np.log(nominal / (nominal - limit))
    first = next(k for k, v in enumerate(seen) if v != nominal)
    assert first * 0.05 <= saturates_s + 0.1 + 1e-9
    assert seen[first] == pytest.approx(limit, rel=0.01)
    # The brake's dead time: nothing is known in the first cycles.
    assert seen[1] == nominal


def test_a_dry_road_never_saturates_and_a_stopped_car_teaches_nothing():
    dry = VehicleParams(mu=1.0)
    est = BrakeResponseEstimate(VehicleCapability.nominal(dry), 0.05)
    drive(dry, [1.0] * 30, est)
    assert not est.measured and est.share == 1.0
    assert est.lower_bound_mps2 == pytest.approx(dry.brake_limit_mps2, rel=0.01)
    params = VehicleParams(mu=0.5)
    est = BrakeResponseEstimate(VehicleCapability.nominal(params), 0.05)
    for _ in range(10):
        est.commanded(1.0)
    assert est.observe(4.9, 0.5) == est.capability.max_decel_mps2 and not est.measured
    est.reset(VehicleCapability.nominal(params))
    drive(params, [1.0] * 10, est)
    assert est.measured and est.share == pytest.approx(0.5, rel=0.01)
    est.reset(VehicleCapability.nominal(params))
    assert not est.measured and est.share == 1.0 and est.lower_bound_mps2 == 0.0
    with pytest.raises(ValueError, match="cycle_time_s"):
        BrakeResponseEstimate(VehicleCapability(), 0.0)


def test_capability_features_are_the_share_and_the_measured_flag():
    est = BrakeResponseEstimate(VehicleCapability(), 0.05)
    obs = np.zeros(obs_size(), np.float32)
    obs[0] = 20.0
    np.testing.assert_array_equal(capability_features(est, obs), [1.0, 0.0])
    assert len(CAPABILITY_FEATURES) == 2


def slot(obs: np.ndarray, i: int) -> np.ndarray:
    return obs[N_EGO + i * N_TRACK_FIELDS:N_EGO + (i + 1) * N_TRACK_FIELDS]


def test_only_confirmed_tracks_reach_the_policy_in_their_threat_order():
    obs = np.zeros(obs_size(4), np.float32)
    obs[:2] = (16.7, 0.0)
    for i, (conf, rng) in enumerate([(0.0, 20.0), (1.0, 30.0), (0.0, 40.0), (1.0, 50.0)]):
        s = slot(obs, i)
        s[FIELD["present"]], s[FIELD["confirmed"]], s[FIELD["range"]] = 1.0, conf, rng
        s[FIELD["range_rate"]], s[FIELD["required_decel"]] = -55.0, 50.0
    seen = confirmed_tracks(obs)
    assert [slot(seen, i)[FIELD["range"]] for i in range(4)] == [30.0, 50.0, EMPTY_RANGE_M,
                                                                EMPTY_RANGE_M]
    for i in (2, 3):
        assert slot(seen, i)[FIELD["present"]] == 0.0 and slot(seen, i)[FIELD["ttc"]] == TTC_CAP_S
        assert slot(seen, i)[FIELD["required_decel"]] == 0.0
    np.testing.assert_array_equal(seen[:N_EGO], obs[:N_EGO])
    assert slot(obs, 0)[FIELD["range"]] == 20.0  # the caller's observation is untouched


def brake_steps(label: np.ndarray, level: float) -> int:
    return int(np.argmax(label > level))


def test_the_teachers_light_probe_shows_no_road_and_its_real_braking_shows_snow():
    # Under the env's mapping (an action is a share of the nominal limit) a 5 % probe
    # asks for 0.49 m/s^2, which snow gives too: it shows nothing, so the onset is the
    # same on both roads. The road shows once the real braking saturates on snow.
    # (Under the old mapping, a share of the road's limit, the probe showed mu and the
    # teacher braked 10+ cycles earlier on snow; this test asserted that artefact.)
    teacher = ComfortTeacher(target_gap_m=1.5, onset_fraction=0.5, probe_fraction=0.05,
                             probe_onset_fraction=0.12)
    eps = {}
    for mu in (1.0, 0.3):
        sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=5.0, mu=mu)
        eps[mu] = collect_episode(sc, 0, teacher, None, 1.0, np.random.default_rng(0),
                                  capability_input=True)
    onsets = {}
    for mu, ep in eps.items():
        label, measured = ep["label"], ep["obs"][:, -1]
        probe = brake_steps(label, 0.0)
        assert label[probe] == pytest.approx(0.05)  # a light probe comes first
        onsets[mu] = brake_steps(label, 0.1)
        assert measured[onsets[mu]] == 0.0  # the probe has shown nothing
    assert onsets[0.3] == onsets[1.0]
    assert eps[1.0]["obs"][-1, -1] == 0.0 and eps[1.0]["obs"][-1, -2] == 1.0
    assert not eps[1.0]["collision"] and 0.5 <= eps[1.0]["final_gap_m"] <= 3.0
    snow = eps[0.3]["obs"]
    assert snow[-1, -1] == 1.0 and snow[-1, -2] == pytest.approx(0.3, rel=0.01)
    # The teacher without the estimate is as blind, and snow is hit too.
    blind = collect_episode(get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=5.0, mu=0.3),
                            0, ComfortTeacher(onset_fraction=0.5), None, 1.0,
                            np.random.default_rng(0))
    assert blind["collision"] or blind["final_gap_m"] < 0.5
