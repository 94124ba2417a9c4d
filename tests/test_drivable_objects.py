"""FMVSS 127's trench plate and an overhead gantry: seen by the radar, driven over or under."""

import numpy as np
import pytest

from env.scenarios import get_scenario, suite
from env.traffic import Agent, Stationary, Traffic


@pytest.mark.parametrize("name", ["FMVSS127_plate_80kph", "FA_gantry_60kph"])
def test_drivable_object_is_never_contact_nor_lead_but_the_radar_sees_it(name):
    import gymnasium as gym

    import env  # noqa: F401

    e = gym.make("env:RadarBrake-v0", scenario=name)
    e.reset(seed=0)
    detections, gaps = [], []
    done = False
    while not done:
        _, _, term, trunc, info = e.step(np.zeros(1, np.float32))
        done = term or trunc
        detections.append(len(info["detections"].range_m))
        gaps.append(info["truth"]["gap_m"])
    assert not info["collision"]
    assert np.all(np.isinf(gaps))  # never the lead
    assert sum(detections) > 5  # a strong stationary return while far
    assert sum(detections[-20:]) == 0  # gone once passed (out of the elevation beam, then behind)


def test_plate_and_gantry_are_in_the_suites_and_their_heights_reach_the_radar():
    assert "FMVSS127_plate_80kph" in {s.name for s in suite("fmvss127")}
    assert {"FA_gantry_60kph", "FA_gantry_100kph"} <= {s.name for s in suite("false_activation")}
    sc = get_scenario("FA_gantry_60kph")
    assert not sc.threat_expected
    tr = Traffic(sc.agents)
    scene = tr.scene(ego_front_x=0.0, ego_speed_mps=16.7, max_range_m=110.0)
    (t,) = list(scene)
    assert t.z_m == 5.5 and t.width_m == 16.0
    assert not tr.overlaps_laterally(0, 1.8)
    with pytest.raises(ValueError, match="width_m"):
        Agent(x_m=10.0, width_m=16.0, kind="plate", behaviour=Stationary())


def test_a_clone_knows_the_drivable_objects():
    tr = Traffic(get_scenario("FA_gantry_60kph").agents)
    twin = tr.clone()
    assert twin.lead(0.0, 16.7, 4.5, 1.8).gap_m == tr.lead(0.0, 16.7, 4.5, 1.8).gap_m
    assert twin.return_height == tr.return_height and twin.drivable == [True]
