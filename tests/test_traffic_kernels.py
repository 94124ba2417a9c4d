"""The compiled truth rollout (env.traffic_kernels) against the Python rollout, bit for bit."""

import math
import struct

import numpy as np

from benchmarks.env_speed import _action, _NullRadar
from controller.oracle import GroundTruth, rollout_gap, rollout_gap_python, rollout_min_gap
from env.brake_env import RadarBrakeEnv
from env.traffic import (
    LANE_WIDTH_M,
    Behaviour,
    Braking,
    ConstantSpeed,
    CutIn,
    CutOut,
    OvertakeCutIn,
    Traffic,
    car,
    oncoming_car,
    parked_car,
    post_row,
)
from env.traffic_kernels import BEHAVIOUR_CODES
from env.vehicle import EgoVehicle, VehicleParams

DT = 0.05


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _assert_same_rollouts(truth: GroundTruth, cases) -> None:
    for demand, wait in cases:
        compiled = rollout_gap(truth, demand, wait)
        python = rollout_gap_python(truth, demand, wait)
        assert _bits(compiled) == _bits(python), (demand, wait, compiled, python)


def _mixed_traffic() -> Traffic:
    """Every behaviour with a kernel code, triggered at different times."""
    return Traffic([
        car(60.0, 0.0, 40.0, Braking(start_s=0.5, decel_mps2=5.0, ramp_s=0.7,
                                     until_speed_mps=3.0)),
        car(25.0, LANE_WIDTH_M, 30.0, CutIn(headway_s=1.2, lane_change_s=1.5, target_y_m=0.2,
                                            brake_decel_mps2=6.0, brake_delay_s=0.3,
                                            brake_ramp_s=0.4)),
        car(12.0, 0.0, 45.0, CutOut(start_s=0.4, lane_change_s=1.8, target_y_m=-LANE_WIDTH_M)),
        car(-8.0, -LANE_WIDTH_M, 100.0, OvertakeCutIn(headway_s=0.6, lane_change_s=1.2,
                                                     target_y_m=0.0, brake_decel_mps2=4.0,
                                                     brake_delay_s=0.2)),
        car(90.0, 0.0, 0.0),  # stopped, in path
        car(40.0, 0.0, 20.0, ConstantSpeed()),
        oncoming_car(150.0, 50.0, lane=0),
        parked_car(30.0, 1, 1.2),
        *post_row(5.0, 60.0, 5.0, -2.0),
    ])


def test_every_behaviour_code_matches_the_python_rollout_along_a_run():
    traffic = _mixed_traffic()
    fixed = traffic.kernel_fixed(1.8)
    assert fixed is not None
    assert set(fixed[:, 3].astype(int)) == set(BEHAVIOUR_CODES.values())
    ego = EgoVehicle(VehicleParams(), DT, 22.0)
    full = float(ego.params.nominal_brake_limit_mps2)
    triggered = 0
    for k in range(120):
        truth = GroundTruth(ego, traffic, 4.5, 1.8)
        if k % 4 == 0:
            _assert_same_rollouts(truth, ((full, 0), (full, 10), (0.0, 0), (2.5, 3), (50.0, 1)))
        traffic.step(DT, ego.position_m, ego.speed_mps)
        ego.step(1.5 if 40 <= k < 60 else 0.0)
        triggered = sum(s.t_trigger is not None for s in traffic._states.values())
    assert triggered == 3  # the cut-in, the cut-out and the overtaker all moved over


def test_env_states_of_the_training_distribution_match():
    env = RadarBrakeEnv(scenario="random", radar=_NullRadar(), with_reward=False)
    env.reset(seed=3)
    checked = 0
    for k in range(900):
        _, _, term, trunc, _ = env.step(_action(k))
        if k % 7 == 0:
            sc = env._sc
            truth = GroundTruth(env._ego, env._traffic, sc.ego_length_m, sc.ego_width_m)
            full = float(env._ego.params.nominal_brake_limit_mps2)
            _assert_same_rollouts(truth, ((full, 10), (full, 1), (0.0, 0)))
            checked += 1
        if term or trunc:
            env.reset()
    assert checked > 100


def test_rollout_leaves_the_truth_untouched():
    traffic = _mixed_traffic()
    ego = EgoVehicle(VehicleParams(), DT, 20.0)
    for _ in range(30):
        traffic.step(DT, ego.position_m, ego.speed_mps)
        ego.step(2.0)
    before = (list(traffic.x), list(traffic.y), traffic.time_s, ego.speed_mps,
              ego.position_m, ego._zu.copy())
    rollout_min_gap(GroundTruth(ego, traffic, 4.5, 1.8), 5)
    after = (list(traffic.x), list(traffic.y), traffic.time_s, ego.speed_mps,
             ego.position_m, ego._zu.copy())
    assert before[:5] == after[:5]
    assert np.array_equal(before[5], after[5])


class _Wobble(Behaviour):
    """A user's behaviour without a kernel code: constant speed with a sideways drift."""

    type = "wobble"

    def advance(self, s, t, dt, ego_x, ego_v):
        s.x += s.vx * dt
        s.y = 0.3 * math.sin(t)


def test_a_behaviour_without_a_kernel_code_keeps_the_python_rollout():
    traffic = Traffic([car(30.0, 0.0, 10.0, _Wobble()), car(50.0, 0.0, 0.0)])
    assert traffic.kernel_fixed(1.8) is None
    ego = EgoVehicle(VehicleParams(), DT, 25.0)
    truth = GroundTruth(ego, traffic, 4.5, 1.8)
    full = float(ego.params.nominal_brake_limit_mps2)
    assert rollout_gap(truth, full, 4) == rollout_gap_python(truth, full, 4)
    assert math.isfinite(rollout_gap(truth, full, 4))
