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


def test_the_hold_acts_inside_the_controller_behind_a_braking_lead():
    """FMVSS 127 lead braking 0.3 g from 12 m at 80 km/h, seed 2: the student follows the
    braking lead about 1 m behind until the lead's track ends near the radar's minimum
    range. With the previous radar the student then released and touched the lead at
    2.8 km/h, which the hold avoided; with this release's radar the student stops in
    time on its own, so here the hold must engage in the controller (the track lost at
    near range while braking) and the run must stay without contact."""
    sc = get_scenario("FMVSS127_braking_80kph_12m_0.3g")
    env = RadarBrakeEnv(scenario=sc, with_reward=False)
    ctrl = LearnedController.load(MODELS)
    obs, info = env.reset(seed=2)
    ctrl.reset(sc.capability)
    engaged, done = False, False
    while not done:
        obs, _, terminated, truncated, info = env.step(ctrl.act(obs))
        engaged |= ctrl.hold.share > 0.0
        done = terminated or truncated
    assert engaged and not info["collision"]
    assert LearnedController.load(MODELS, brake_hold=False).hold is None
