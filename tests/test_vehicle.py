"""Ego vehicle and brake actuator: lag + dead time, friction limit, standstill."""

import math

import numpy as np
import pytest

from env.vehicle import G_MPS2, EgoVehicle, VehicleParams, actuator_step_matrix


def fopdt_step(t: np.ndarray, tau: float, dead: float) -> np.ndarray:
    """Continuous first-order-plus-dead-time unit step response."""
    return np.where(t > dead, 1.0 - np.exp(-(t - dead) / tau), 0.0)


def fopdt_stopping_distance(v: float, decel: float, tau: float, dead: float) -> float:
    """Exact distance to stop under a FOPDT brake step, when the stop comes well after tau.

    v(s) = v - D (s - tau (1 - exp(-s/tau))) after the dead time; integrating to
    the stop gives v^2/(2D) + v (dead + tau) - D tau^2 / 2 (exponential terms of
    order exp(-v / (D tau)) dropped).
    """
    return v * v / (2 * decel) + v * (dead + tau) - decel * tau * tau / 2


@pytest.mark.parametrize(
    "tau, dead, order, tol",
    [
        (0.3, 0.1, 3, 0.02),  # the defaults: Pade(3) within 2 % of the step
        (0.5, 0.05, 3, 0.01),
        (0.15, 0.2, 8, 0.035),  # dead time long against the lag needs a higher order
        (0.5, 0.0, 3, 1e-9),  # no dead time: zero-order hold of a lag is exact
    ],
)
def test_step_response_matches_first_order_plus_dead_time(tau, dead, order, tol):
    dt = 0.01
    params = VehicleParams(mu=1.0, actuator_tau_s=tau, dead_time_s=dead, pade_order=order)
    car = EgoVehicle(params, dt, 30.0)
    demand = 5.0
    decel = []
    for _ in range(300):
        car.step(demand)
        decel.append(car.decel_mps2)
    t = dt * np.arange(1, 301)
    expected = demand * fopdt_step(t, tau, dead)
    assert np.max(np.abs(np.array(decel) - expected)) < tol * demand
    assert min(decel) >= 0.0  # the Pade undershoot is clipped: brakes never push


def test_higher_pade_order_tracks_the_dead_time_better():
    errors = []
    for order in (1, 3, 6):
        car = EgoVehicle(VehicleParams(pade_order=order), 0.01, 30.0)
        out = []
        for _ in range(200):
            car.step(1.0)
            out.append(car.actuator_output_mps2)
        errors.append(
            np.max(np.abs(np.array(out) - fopdt_step(0.01 * np.arange(1, 201), 0.3, 0.1)))
        )
    assert errors[0] > errors[1] > errors[2]


def test_holds_set_speed_without_braking():
    car = EgoVehicle(VehicleParams(), 0.05, 22.0)
    for _ in range(100):
        car.step(0.0)
    assert car.speed_mps == 22.0
    assert car.accel_mps2 == 0.0
    assert car.position_m == pytest.approx(22.0 * 5.0)


@pytest.mark.parametrize("mu", [0.3, 0.6, 1.0])
def test_deceleration_is_limited_by_friction(mu):
    car = EgoVehicle(VehicleParams(mu=mu), 0.05, 40.0)
    peak = 0.0
    for _ in range(60):
        car.step(50.0)
        peak = max(peak, car.decel_mps2)
        if car.stopped:
            break
    assert peak <= mu * G_MPS2 + 1e-9
    assert peak == pytest.approx(mu * G_MPS2, rel=1e-3)
    # The command saturates at the brake's command range (the nominal 1 g), not at the
    # road's mu g: the road caps what the tyres transmit, not what the brake is asked.
    assert car.brake_demand_mps2 == pytest.approx(G_MPS2)


def test_the_tyres_cap_the_actuators_output_which_follows_the_demand_on_any_road():
    # The physical order: the actuator builds the demanded brake force on every road,
    # the tyres transmit at most mu g of it. Same demand, same actuator output; the
    # achieved deceleration is min(output, mu g) at every cycle, so a demand above the
    # road's limit reaches it sooner than a demand at the limit would.
    dt, demand = 0.05, G_MPS2
    cars = {mu: EgoVehicle(VehicleParams(mu=mu), dt, 30.0) for mu in (0.3, 1.0)}
    at_limit = EgoVehicle(VehicleParams(mu=0.3), dt, 30.0)
    for k in range(30):
        for car in cars.values():
            car.step(demand)
        at_limit.step(0.3 * G_MPS2)
        out = cars[1.0].actuator_output_mps2
        assert cars[0.3].actuator_output_mps2 == out
        for mu, car in cars.items():
            assert car.decel_mps2 == pytest.approx(min(max(out, 0.0), mu * G_MPS2), abs=1e-12)
        if k == 5:  # 0.3 s: full demand has saturated snow, a demand of mu g has not
            assert cars[0.3].decel_mps2 == pytest.approx(0.3 * G_MPS2)
            assert at_limit.decel_mps2 < 0.8 * 0.3 * G_MPS2


def test_max_brake_caps_below_friction():
    params = VehicleParams(mu=1.0, max_brake_mps2=6.0)
    assert params.brake_limit_mps2 == 6.0
    assert VehicleParams(mu=0.3, max_brake_mps2=6.0).brake_limit_mps2 == pytest.approx(0.3 * G_MPS2)
    car = EgoVehicle(params, 0.05, 40.0)
    for _ in range(60):
        car.step(20.0)
    assert car.decel_mps2 == pytest.approx(6.0, rel=1e-3)


def saturated_stopping_distance(v: float, demand: float, limit: float, tau: float,
                                dead: float) -> float:
    """Distance to stop under a FOPDT brake step to ``demand`` whose deceleration the
    tyres cap at ``limit`` < ``demand``: the lag's rise until it reaches the limit at
    s_s = tau ln(demand / (demand - limit)) after the dead time, then the limit held."""
    s_s = tau * math.log(demand / (demand - limit))
    rise = 1.0 - math.exp(-s_s / tau)
    v1 = v - demand * (s_s - tau * rise)
    x1 = v * s_s - demand * (s_s * s_s / 2 - tau * s_s + tau * tau * rise)
    return v * dead + x1 + v1 * v1 / (2 * limit)


@pytest.mark.parametrize("v, mu", [(13.9, 1.0), (22.2, 1.0), (22.2, 0.5), (30.0, 0.8)])
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_stopping_distance_matches_the_analytic_value(v, mu, dt):
    params = VehicleParams(mu=mu)
    tau, dead = params.actuator_tau_s, params.dead_time_s
    car = EgoVehicle(params, dt, v)
    steps = 0
    while not car.stopped:
        car.step(1e3)  # saturates at the brake's command range, the nominal 1 g
        steps += 1
        assert steps < 10_000
    d = mu * G_MPS2
    if mu == 1.0:
        expected = fopdt_stopping_distance(v, d, tau, dead)
    else:  # full demand (1 g) reaches the road's mu g before the lag has settled
        expected = saturated_stopping_distance(v, G_MPS2, d, tau, dead)
    assert car.position_m == pytest.approx(expected, abs=0.05)
    # and that is the v^2 / (2 mu g) plus v * (dead time + up to tau): the whole lag on a
    # dry road, only its rise to mu g on a slippery one
    overhead = car.position_m - v * v / (2 * d)
    if mu == 1.0:
        assert overhead == pytest.approx(v * (dead + tau), rel=0.15)
    else:
        assert v * dead < overhead < v * (dead + tau)


def test_long_dead_time_still_gives_the_right_stopping_distance():
    # The Pade shape is rough when the dead time is long against the lag, but
    # its mean delay is exact, so the distance lost to the delay is right to
    # within the clipped undershoot/overshoot (about 0.5 % here).
    params = VehicleParams(actuator_tau_s=0.15, dead_time_s=0.3)
    car = EgoVehicle(params, 0.01, 25.0)
    while not car.stopped:
        car.step(1e3)
    assert car.position_m == pytest.approx(
        fopdt_stopping_distance(25.0, G_MPS2, 0.15, 0.3), rel=0.01
    )


def test_speed_never_negative_and_stays_stopped():
    car = EgoVehicle(VehicleParams(), 0.05, 5.0)
    speeds = []
    for k in range(200):
        car.step(9.0 if k < 60 else 0.0)
        speeds.append(car.speed_mps)
        assert car.decel_mps2 >= 0.0
    assert min(speeds) == 0.0
    assert all(s >= 0.0 for s in speeds)
    assert speeds[-1] == 0.0 and car.accel_mps2 == 0.0
    position = car.position_m
    car.step(0.0)
    assert car.position_m == position  # no creeping, no reversing


def test_clone_is_independent_and_carries_actuator_state():
    car = EgoVehicle(VehicleParams(), 0.05, 25.0)
    for _ in range(4):  # brake pressure building up, still inside the lag
        car.step(8.0)
    twin = car.clone()
    assert twin.speed_mps == car.speed_mps and twin.accel_mps2 == car.accel_mps2
    # Releasing now: the clone still decelerates for a while (pressure in the
    # actuator), exactly like the original would.
    probe = car.clone()
    twin.step(0.0)
    probe.step(0.0)
    assert twin.decel_mps2 > 0.0
    assert twin.speed_mps == probe.speed_mps
    # Mutating the clone leaves the original alone.
    for _ in range(50):
        twin.step(9.0)
    assert car.speed_mps > twin.speed_mps
    assert car.time_s == pytest.approx(0.2)
    before = car.speed_mps
    car.step(8.0)
    fresh = EgoVehicle(VehicleParams(), 0.05, 25.0)
    for _ in range(5):
        fresh.step(8.0)
    assert car.speed_mps == fresh.speed_mps < before


def test_stopping_distance_rollout_leaves_the_car_alone():
    car = EgoVehicle(VehicleParams(), 0.05, 20.0)
    d = car.stopping_distance_m(1e3)
    assert d == pytest.approx(fopdt_stopping_distance(20.0, G_MPS2, 0.3, 0.1), abs=0.2)
    assert car.speed_mps == 20.0 and car.position_m == 0.0
    assert math.isinf(car.stopping_distance_m(0.0, max_time_s=2.0))


def test_reset_restores_steady_driving():
    car = EgoVehicle(VehicleParams(), 0.05, 20.0)
    for _ in range(30):
        car.step(9.0)
    car.reset(15.0)
    assert (car.speed_mps, car.position_m, car.accel_mps2, car.time_s) == (15.0, 0.0, 0.0, 0.0)
    car.step(0.0)
    assert car.accel_mps2 == 0.0  # no leftover brake pressure


def test_discrete_matrices_are_cached_and_read_only():
    a = actuator_step_matrix(VehicleParams(), 0.05)
    b = actuator_step_matrix(VehicleParams(mu=0.4), 0.05)
    assert a is b  # friction does not change the actuator
    assert not a.flags.writeable
    assert actuator_step_matrix(VehicleParams(), 0.02) is not a


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("mu", dict(mu=0.0)),
        ("mu", dict(mu=float("nan"))),
        ("actuator_tau_s", dict(actuator_tau_s=-0.1)),
        ("dead_time_s", dict(dead_time_s=-0.01)),
        ("dead_time_s", dict(dead_time_s="0.1")),
        ("max_brake_mps2", dict(max_brake_mps2=0.0)),
        ("pade_order", dict(pade_order=0)),
        ("pade_order", dict(pade_order=2.5)),
    ],
)
def test_bad_params_name_the_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        VehicleParams(**kwargs)


@pytest.mark.parametrize(
    "field, args",
    [("dt", (0.0, 10.0)), ("dt", (float("inf"), 10.0)), ("speed_mps", (0.05, -1.0))],
)
def test_bad_vehicle_arguments_name_the_field(field, args):
    with pytest.raises(ValueError, match=field):
        EgoVehicle(VehicleParams(), *args)


@pytest.mark.parametrize("demand", [float("nan"), float("inf"), -1.0, None])
def test_bad_brake_demand_is_rejected(demand):
    car = EgoVehicle(VehicleParams(), 0.05, 10.0)
    with pytest.raises(ValueError, match="brake_demand_mps2"):
        car.step(demand)


def test_params_must_be_vehicle_params():
    with pytest.raises(ValueError, match="VehicleParams"):
        EgoVehicle({"mu": 1.0}, 0.05, 10.0)


def _reference_trajectory(params: VehicleParams, dt: float, v0: float, demands) -> list:
    """The ego's step written out plainly: [z; u] -> M [z; u], the demand capped at the
    command range, the output clipped to [0, road limit], mean-deceleration integration."""
    m = actuator_step_matrix(params, dt)
    z = np.zeros(m.shape[0] - 1)
    v, x, accel, out = v0, 0.0, 0.0, []
    for d in demands:
        u = min(float(d), params.nominal_brake_limit_mps2)
        nxt = np.dot(m, np.concatenate([z, [u]]))
        z, y = nxt[:-1], float(nxt[-1])
        decel_end = min(max(y, 0.0), params.brake_limit_mps2)
        if v > 0.0:
            mean = 0.5 * (-accel + decel_end)
            v_next = v - mean * dt
            if v_next <= 0.0:
                x, v, accel = x + 0.5 * v * v / mean, 0.0, 0.0
            else:
                x, v, accel = x + 0.5 * (v + v_next) * dt, v_next, -decel_end
        else:
            accel = 0.0
        out.append((v, x, accel, y))
    return out


@pytest.mark.parametrize("mu, v0", [(1.0, 25.0), (0.3, 12.0)])
def test_step_is_the_plain_matrix_recursion_bit_for_bit(mu, v0):
    # The step's fast path (Python floats, swapped buffers, inline checks) must give the
    # numbers of the plain recursion exactly, whatever numeric type the demand comes in.
    params = VehicleParams(mu=mu)
    demands = [0.0] * 3 + [4.0, np.float64(9.5), 12, 30.0, 0.0, 2.5] + [9.0] * 120
    car = EgoVehicle(params, 0.05, v0)
    got = []
    for d in demands:
        car.step(d)
        got.append((car.speed_mps, car.position_m, car.accel_mps2, car.actuator_output_mps2))
        assert type(car.speed_mps) is float and type(car.accel_mps2) is float
    assert got == _reference_trajectory(params, 0.05, v0, demands)
    assert car.stopped


def test_copy_as_gives_an_independent_copy_of_the_given_type():
    class Snapshot(EgoVehicle):
        pass

    car = EgoVehicle(VehicleParams(), 0.05, 20.0)
    for _ in range(6):
        car.step(7.0)
    snap = car.copy_as(Snapshot)
    assert type(snap) is Snapshot and vars(snap).keys() == vars(car).keys()
    assert type(car.clone()) is EgoVehicle
    for _ in range(3):
        car.step(7.0)
        snap.step(7.0)
    assert (snap.speed_mps, snap.actuator_output_mps2) == (car.speed_mps,
                                                            car.actuator_output_mps2)
    snap.step(0.0)
    assert snap.speed_mps != car.speed_mps or snap.position_m != car.position_m
