"""What the learned policy reads besides the observation: the brake limit its own braking
shows (controller.capability.BrakeResponseEstimate) and confirmed tracks only; and the
teacher that probes the road before its onset."""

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
    """The car driven by brake fractions of its real limit, as the env maps them; the
    estimate after each cycle's measurement."""
    ego = EgoVehicle(params, 0.05, 20.0)
    out = []
    for f in fractions:
        out.append(est.observe(ego.decel_mps2, ego.speed_mps))
        est.commanded(f)
        ego.step(f * params.brake_limit_mps2)
    out.append(est.observe(ego.decel_mps2, ego.speed_mps))
    return out


@pytest.mark.parametrize("mu, cap", [(0.5, None), (0.3, None), (1.0, 6.0)])
def test_a_light_probe_shows_the_real_brake_limit_within_the_brake_delay(mu, cap):
    params = VehicleParams(mu=mu, actuator_tau_s=0.3, dead_time_s=0.15, max_brake_mps2=cap)
    limit = params.brake_limit_mps2
    est = BrakeResponseEstimate(VehicleCapability.nominal(params), 0.05)
    nominal = est.limit_mps2
    # Coasting teaches nothing: the nominal limit, unmeasured.
    assert drive(params, [0.0] * 10, est)[-1] == nominal and not est.measured
    est.reset(VehicleCapability.nominal(params))
    seen = drive(params, [0.05] * 8 + [0.0] * 4, est)  # 0.4 s at 5 % of the limit
    assert est.measured and seen[-1] == pytest.approx(limit, rel=1e-6)
    assert est.share == pytest.approx(limit / nominal, rel=1e-6)
    # The brake's dead time: nothing is known in the first cycles of the probe.
    assert seen[1] == nominal


def test_a_car_that_has_stopped_teaches_nothing_and_reset_forgets_the_road():
    params = VehicleParams(mu=0.5)
    est = BrakeResponseEstimate(VehicleCapability.nominal(params), 0.05)
    for _ in range(10):
        est.commanded(1.0)
    assert est.observe(4.9, 0.5) == est.capability.max_decel_mps2 and not est.measured
    est.reset(VehicleCapability.nominal(params))
    drive(params, [0.3] * 10, est)
    assert est.measured and est.share == pytest.approx(0.5, rel=1e-6)
    est.reset(VehicleCapability.nominal(params))
    assert not est.measured and est.share == 1.0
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


def test_the_teacher_probes_the_road_then_brakes_earlier_where_it_gives_less():
    teacher = ComfortTeacher(target_gap_m=1.5, onset_fraction=0.5, probe_fraction=0.05,
                             probe_onset_fraction=0.12)
    eps = {}
    for mu in (1.0, 0.3):
        sc = get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=5.0, mu=mu)
        eps[mu] = collect_episode(sc, 0, teacher, None, 1.0, np.random.default_rng(0),
                                  capability_input=True)
    for mu, ep in eps.items():
        label, share, measured = ep["label"], ep["obs"][:, -2], ep["obs"][:, -1]
        probe = brake_steps(label, 0.0)
        assert label[probe] == pytest.approx(0.05)  # a light probe comes first
        assert measured[probe] == 0.0 and measured[-1] == 1.0
        assert share[-1] == pytest.approx(mu, rel=1e-5)
        assert not ep["collision"] and 0.5 <= ep["final_gap_m"] <= 3.0
    # The real onset: much earlier on snow, once the probe has shown it.
    assert brake_steps(eps[0.3]["label"], 0.1) < brake_steps(eps[1.0]["label"], 0.1) - 10
    # Without the probe the onset is blind to the road, and snow is hit.
    blind = collect_episode(get_scenario("CCRs", ego_speed_kph=50.0, start_ttc_s=5.0, mu=0.3),
                            0, ComfortTeacher(onset_fraction=0.5), None, 1.0,
                            np.random.default_rng(0))
    assert blind["collision"] or blind["final_gap_m"] < 0.5
