"""The learned controller's brake hold (controller.learned.BrakeHold): an automatic
application is not released because its object vanished inside the radar's blind zone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.learned import BrakeHold, LearnedController
from env.brake_env import RadarBrakeEnv
from env.observation import EMPTY_RANGE_M, FIELD, N_EGO, N_TRACK_FIELDS, observation_bounds
from env.scenarios import get_scenario

MODELS = Path(__file__).resolve().parents[1] / "train" / "models"


def _obs(track_range: float | None, lateral: float = 0.0) -> np.ndarray:
    """An observation with at most one track (slot 0), the ego at 8 m/s."""
    low, _ = observation_bounds()
    o = np.zeros(low.shape, np.float32)
    o[0] = 8.0
    slots = o[N_EGO:].reshape(-1, N_TRACK_FIELDS)
    slots[:, FIELD["range"]] = EMPTY_RANGE_M
    if track_range is not None:
        slots[0, FIELD["present"]] = 1.0
        slots[0, FIELD["range"]] = track_range
        slots[0, FIELD["lateral_offset"]] = lateral
    return o


def test_the_hold_keeps_a_firm_brake_when_its_object_vanishes_near_and_releases_later():
    hold = BrakeHold()
    assert hold.apply(_obs(3.0), 0.6) == 0.6
    assert hold.apply(_obs(1.2), 0.7) == 0.7
    assert hold.apply(_obs(None), -1.0) == pytest.approx(0.7)  # lost at 1.2 m: held
    assert hold.apply(_obs(None), 0.2) == pytest.approx(0.7)
    assert hold.apply(_obs(1.8), -1.0) == pytest.approx(0.7)  # seen again, still near
    assert hold.apply(_obs(4.0), -1.0) == -1.0  # the path shows beyond: the policy decides


@pytest.mark.parametrize("case", ["far", "aside", "light"])
def test_the_hold_does_not_start_on_a_far_or_aside_loss_or_a_light_brake(case):
    hold = BrakeHold()
    rng, lateral, share = {"far": (6.0, 0.0, 0.8), "aside": (1.0, 2.5, 0.8),
                           "light": (1.0, 0.0, 0.2)}[case]
    hold.apply(_obs(rng, lateral), share)
    assert hold.apply(_obs(None), -1.0) == -1.0


def test_the_hold_avoids_the_fmvss127_braking_lead_whose_track_ends_at_near_range():
    """FMVSS 127 lead braking 0.3 g from 12 m at 80 km/h, seed 2: the shipped student,
    acting alone, releases once the lead's track ends at 0.9 m and touches it; with the
    hold it stops behind it."""
    sc = get_scenario("FMVSS127_braking_80kph_12m_0.3g")
    outcome = {}
    for hold in (False, True):
        env = RadarBrakeEnv(scenario=sc, with_reward=False)
        ctrl = LearnedController.load(MODELS, brake_hold=hold)
        obs, info = env.reset(seed=2)
        ctrl.reset(sc.capability)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(ctrl.act(obs))
            done = terminated or truncated
        outcome[hold] = info["collision"]
    assert outcome == {False: True, True: False}
