"""Ego longitudinal dynamics with a brake actuator built in python-control.

The ego holds its set speed unless it brakes (there is no throttle model: once
an AEB intervention has slowed it, it does not speed up again, and once it has
stopped it stays stopped). The brake demand goes through an actuator: a
first-order lag (time constant ``actuator_tau_s``) in series with a Pade
approximation of the dead time (``dead_time_s``), converted to state space and
discretised with ``control.sample_system`` (zero-order hold) at the simulation
step. python-control is slow per call, so the discrete matrices are built once
per (actuator settings, dt) and cached; the hot loop steps them with numpy.

The order is the physical one. The demand (a deceleration, m/s^2) is what the
brake is asked for relative to the car's nominal capability, whatever the road:
it is capped only by the brake's own command range, the nominal limit
``VehicleParams.nominal_brake_limit_mps2`` (min(``max_brake_mps2``, 1 g)). The
actuator turns that demand into brake force (lag and dead time); the tyres
then transmit at most road friction ``mu * g``: the achieved deceleration is
the actuator output clipped to [0, ``brake_limit_mps2``] (friction saturation,
what ABS holds the wheels at), and a brake cannot push the car forward (the
Pade approximation's small initial undershoot is clipped away). So the same
demand gives the same deceleration on every road until the road's limit is
reached, a demand above ``mu * g`` saturates there (sooner the higher the
demand, as the brake force passes the tyres' limit sooner), and the road shows
itself only once the brake asks for more than it gives. The actuator state
follows the demand, not the saturated output: released from a demand above
``mu * g``, the brake force falls from the demanded level, and the deceleration
stays at the road's limit until it has fallen below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import control
import numpy as np

from radar.constants import G_MPS2
from radar.validation import require_int, require_positive, require_range, require_real


@dataclass(frozen=True)
class VehicleParams:
    """Ego vehicle and brake actuator settings.

    ``max_brake_mps2`` None means a brake that can lock the wheels on a dry road
    (its command range, the nominal limit, is 1 g); a number caps the brake's
    command range below that. The friction limit ``mu * g`` applies to what the
    tyres transmit, whatever the brake asks. ``pade_order`` is the order of the
    dead-time approximation (3 keeps the sampled step response within 2 % of a
    true dead time at the defaults).
    """

    mu: float = 1.0
    actuator_tau_s: float = 0.3
    dead_time_s: float = 0.1
    max_brake_mps2: float | None = None
    pade_order: int = 3

    def __post_init__(self) -> None:
        require_range("VehicleParams", "mu", self.mu, 0.05, 1.5)
        require_range("VehicleParams", "actuator_tau_s", self.actuator_tau_s, 0.005, 5.0)
        require_range("VehicleParams", "dead_time_s", self.dead_time_s, 0.0, 2.0)
        if self.max_brake_mps2 is not None:
            require_range("VehicleParams", "max_brake_mps2", self.max_brake_mps2, 0.1, 30.0)
        require_int("VehicleParams", "pade_order", self.pade_order, 1, 10)

    @property
    def friction_limit_mps2(self) -> float:
        """The deceleration the road can transmit, mu * g."""
        return float(self.mu) * G_MPS2

    @property
    def nominal_brake_limit_mps2(self) -> float:
        """The brake's command range, the car's nominal (dry-road) limit: min(max_brake, 1 g).

        What full demand (an env action of 1) asks for on every road; the road's
        friction is not in it.
        """
        if self.max_brake_mps2 is None:
            return G_MPS2
        return min(float(self.max_brake_mps2), G_MPS2)

    @property
    def brake_limit_mps2(self) -> float:
        """The largest deceleration the car reaches on this road: min(nominal, mu * g).

        Ground truth (the road's friction is in it): for the oracle, the reward and
        scoring, never for a deployable controller.
        """
        return min(self.nominal_brake_limit_mps2, self.friction_limit_mps2)


@dataclass(frozen=True)
class VehicleCapability:
    """What a controller's designer knows about the car: nominal, never the road.

    ``max_decel_mps2`` is the dry-road deceleration limit (the brake's own cap,
    or 1 g on a dry road, whichever is lower); ``dead_time_s`` and
    ``actuator_tau_s`` are the brake's delay. A deployable controller gets this
    once (construction or ``reset``); it is never told the road's friction.
    """

    max_decel_mps2: float = G_MPS2
    dead_time_s: float = 0.1
    actuator_tau_s: float = 0.3

    def __post_init__(self) -> None:
        require_range("VehicleCapability", "max_decel_mps2", self.max_decel_mps2, 0.1, 30.0)
        require_range("VehicleCapability", "dead_time_s", self.dead_time_s, 0.0, 2.0)
        require_range("VehicleCapability", "actuator_tau_s", self.actuator_tau_s, 0.0, 5.0)

    @property
    def brake_delay_s(self) -> float:
        """Dead time plus the lag constant: when most of a step demand has arrived."""
        return float(self.dead_time_s) + float(self.actuator_tau_s)

    @classmethod
    def nominal(cls, params: VehicleParams) -> VehicleCapability:
        """The car's nominal capability: ``params`` on a dry road (mu = 1)."""
        return cls(params.nominal_brake_limit_mps2, float(params.dead_time_s),
                   float(params.actuator_tau_s))


def actuator_transfer_function(params: VehicleParams) -> control.TransferFunction:
    """Continuous brake actuator: 1 / (tau s + 1) times a Pade dead time."""
    lag = control.tf([1.0], [float(params.actuator_tau_s), 1.0])
    if params.dead_time_s == 0.0:
        return lag
    num, den = control.pade(float(params.dead_time_s), int(params.pade_order))
    return lag * control.tf(num, den)


@lru_cache(maxsize=256)
def _discrete_step_matrix(
    tau_s: float, dead_time_s: float, pade_order: int, dt: float
) -> np.ndarray:
    params = VehicleParams(actuator_tau_s=tau_s, dead_time_s=dead_time_s, pade_order=pade_order)
    sysd = control.sample_system(
        control.tf2ss(actuator_transfer_function(params)), dt, method="zoh"
    )
    a, b, c, d = (
        np.atleast_2d(np.asarray(m, dtype=float)) for m in (sysd.A, sysd.B, sysd.C, sysd.D)
    )
    n = a.shape[0]
    # One matrix maps [z_k; u_k] to [z_{k+1}; y_{k+1}], with u held over the
    # step (zero-order hold): y_{k+1} = C z_{k+1} + D u_k = C A z_k + (C B + D) u_k.
    step = np.zeros((n + 1, n + 1))
    step[:n, :n] = a
    step[:n, n] = b[:, 0]
    step[n, :n] = (c @ a)[0]
    step[n, n] = (c @ b + d)[0, 0]
    step.setflags(write=False)
    return step


def actuator_step_matrix(params: VehicleParams, dt: float) -> np.ndarray:
    """The cached discrete actuator step matrix for ``params`` at step ``dt``.

    Shape (n+1, n+1) for an n-state actuator: ``M @ [z; u] = [z_next; y_next]``.
    """
    dt = require_range("EgoVehicle", "dt", dt, 1e-4, 1.0)
    return _discrete_step_matrix(
        float(params.actuator_tau_s), float(params.dead_time_s), int(params.pade_order), dt
    )


class EgoVehicle:
    """Longitudinal ego dynamics stepped at a fixed ``dt``.

    ``step(brake_demand_mps2)`` holds the demand over one step (zero-order
    hold), advances the actuator, and integrates speed and position with the
    mean of the deceleration at the start and end of the step. The demand is a
    deceleration magnitude (>= 0) capped at the brake's command range (the
    nominal limit); the achieved deceleration is the actuator's output capped at
    what the road transmits (``brake_limit_mps2``; module docstring).
    """

    def __init__(self, params: VehicleParams, dt: float, speed_mps: float) -> None:
        if not isinstance(params, VehicleParams):
            raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
        self.params = params
        self.dt = require_range("EgoVehicle", "dt", dt, 1e-4, 1.0)
        self._step_matrix = actuator_step_matrix(params, self.dt)
        self._command_cap = params.nominal_brake_limit_mps2  # the brake's command range
        self._limit = params.brake_limit_mps2  # what the tyres transmit on this road
        n = self._step_matrix.shape[0]
        # The actuator state followed by the held input, and the buffer its product
        # goes to (the two swap every step), and the actuator's output.
        self._zu = np.zeros(n)
        self._out = np.zeros(n)
        self._y = 0.0
        self.reset(speed_mps)

    def reset(self, speed_mps: float) -> None:
        """Back to steady driving at ``speed_mps`` with the brake released."""
        self.speed_mps = require_range("EgoVehicle", "speed_mps", speed_mps, 0.0, 100.0)
        self.position_m = 0.0
        self.accel_mps2 = 0.0
        self.time_s = 0.0
        self.brake_demand_mps2 = 0.0
        self._zu[:] = 0.0
        self._out[:] = 0.0
        self._y = 0.0

    @property
    def decel_mps2(self) -> float:
        """Deceleration now, >= 0 (positive when braking)."""
        return -self.accel_mps2

    @property
    def stopped(self) -> bool:
        return self.speed_mps == 0.0

    @property
    def actuator_output_mps2(self) -> float:
        """The actuator's output, the deceleration the brake force would give on a road
        with grip to spare (before the friction cap and standstill)."""
        return self._y

    def step(self, brake_demand_mps2: float) -> None:
        """Advance one ``dt`` with the brake demand (m/s^2, >= 0) held over it."""
        demand = brake_demand_mps2
        # The common case (a finite float >= 0, as the env and the rollouts pass) is
        # checked inline; anything else goes through the full validation.
        if not (type(demand) is float and 0.0 <= demand < math.inf):
            demand = self._checked_demand(brake_demand_mps2)
        if demand > self._command_cap:
            demand = self._command_cap
        self.brake_demand_mps2 = demand
        # [z; u] -> [z_next; y_next] into the other buffer, and the buffers swap: the
        # next step overwrites the held input (the last entry) before its product.
        zu, out = self._zu, self._out
        zu[-1] = demand
        np.dot(self._step_matrix, zu, out=out)
        self._zu, self._out = out, zu
        y = self._y = float(out[-1])
        decel_end = 0.0 if y < 0.0 else (self._limit if y > self._limit else y)

        dt = self.dt
        self.time_s += dt
        v = self.speed_mps
        if v == 0.0:
            self.accel_mps2 = 0.0
            return
        decel_mean = 0.5 * (-self.accel_mps2 + decel_end)
        v_next = v - decel_mean * dt
        if v_next <= 0.0:
            # Stops inside this step: cover v^2 / (2 a) and stay stopped.
            self.position_m += 0.5 * v * v / decel_mean
            self.speed_mps = 0.0
            self.accel_mps2 = 0.0
            return
        self.position_m += 0.5 * (v + v_next) * dt
        self.speed_mps = v_next
        self.accel_mps2 = -decel_end

    @staticmethod
    def _checked_demand(brake_demand_mps2: object) -> float:
        """``brake_demand_mps2`` as a finite float >= 0, or an error naming it."""
        demand = require_real("EgoVehicle", "brake_demand_mps2", brake_demand_mps2)
        if demand < 0.0:
            raise ValueError(
                "EgoVehicle.brake_demand_mps2 is a deceleration magnitude and must be >= 0, "
                f"got {brake_demand_mps2!r}"
            )
        return demand

    def clone(self) -> EgoVehicle:
        """An independent copy, actuator state included (for "what if" rollouts)."""
        return self.copy_as(EgoVehicle)

    def copy_as(self, cls: type[EgoVehicle]) -> EgoVehicle:
        """An independent copy as an instance of ``cls`` (EgoVehicle or a subclass that
        adds no state, such as the env's value-comparing snapshot)."""
        other = object.__new__(cls)
        other.__dict__.update(self.__dict__)
        other._zu = self._zu.copy()
        other._out = self._out.copy()
        return other

    def stopping_distance_m(self, brake_demand_mps2: float, max_time_s: float = 60.0) -> float:
        """Distance to standstill if ``brake_demand_mps2`` were held from now (a rollout)."""
        max_time_s = require_positive("EgoVehicle", "max_time_s", max_time_s)
        sim = self.clone()
        start = sim.position_m
        steps = int(math.ceil(max_time_s / self.dt))
        for _ in range(steps):
            if sim.stopped:
                return sim.position_m - start
            sim.step(brake_demand_mps2)
        return math.inf if not sim.stopped else sim.position_m - start

    def __repr__(self) -> str:
        return (
            f"EgoVehicle(speed_mps={self.speed_mps:.3f}, accel_mps2={self.accel_mps2:.3f}, "
            f"position_m={self.position_m:.3f}, t={self.time_s:.3f})"
        )
