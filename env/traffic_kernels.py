"""The truth rollout in one compiled call: the ego and the traffic stepped together.

``controller.oracle.rollout_gap`` (the oracle's question, and the reward's
early-brake test) steps clones of the ego and of the traffic cycle by cycle,
about a hundred cycles a rollout, and in Python each cycle costs the ego's
actuator product, every moving agent's behaviour and a scan for the in-path
lead. ``rollout_gap`` here runs the same cycles in one numba call and returns
the same closest gap, bit for bit:

- the kinematic primitives (``brake_accel``, ``integrate``, ``lane_change``)
  are defined once, here, as plain functions of floats: ``env.traffic``'s
  behaviours call them in Python and the kernel calls their compiled twins
  (so a change of the physics changes both; this file holds both, so numba's
  cache, keyed on this file, never runs a stale copy);
- each behaviour's ``advance`` is mirrored by one branch of ``_advance``
  (its code in ``BEHAVIOUR_CODES``, its fields in ``params``, in
  declaration order); a behaviour without a code (a user's subclass) keeps
  the Python rollout;
- the ego's actuator product is ``np.dot`` in both (the same BLAS call, the
  same bits), its integration the same expressions as ``EgoVehicle.step``.

Only the agents that can be the lead are carried (``Traffic.may_overlap``:
the moving ones and the stationary ones in the ego's path), in that order,
so the scan meets them as ``Traffic.lead_gap`` does.
``tests/test_traffic_kernels.py`` compares this with the Python rollout on
recorded and synthetic states.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import radar.compile_cache  # noqa: F401  (numba's cache keyed on the source version)

#: A speed this close above a braking floor snaps to it (``integrate``).
STOPPED_MPS = 1e-9

#: Kernel code of each behaviour type (0: does not move).
BEHAVIOUR_CODES: dict[str, int] = {
    "stationary": 0,
    "constant_speed": 1,
    "braking": 2,
    "cut_in": 3,
    "cut_out": 4,
    "overtake_cut_in": 5,
}
#: Columns of the per-agent state table the kernel reads and updates.
STATE_COLUMNS = ("x", "y", "vx", "vy", "ax", "t_trigger", "y_start")
#: Columns of the per-agent fixed table: footprint, flags, behaviour code, its fields.
N_PARAMS = 6
FIXED_COLUMNS = ("length", "width", "drivable", "code") + tuple(f"p{k}" for k in range(N_PARAMS))


# --------------------------------------------------------------------------- primitives


def brake_accel(v: float, tau: float, decel: float, ramp: float, floor: float) -> float:
    """Acceleration of a brake applied tau seconds ago (ramped), zero at or below ``floor``."""
    if tau <= 0.0 or v <= floor + STOPPED_MPS:
        return 0.0
    scale = 1.0 if ramp <= 0.0 else min(1.0, tau / ramp)
    return -decel * scale


def integrate(x: float, v0: float, accel: float, dt: float,
              floor: float) -> tuple[float, float, float]:
    """(x, vx, ax) after constant acceleration over dt, stopping exactly at ``floor`` speed
    when braking (NaN: no floor).

    A speed that would end within ``STOPPED_MPS`` of the floor snaps to it, so
    rounding never leaves a braking agent creeping a hair above its floor.
    """
    v1 = v0 + accel * dt
    if v1 < floor + STOPPED_MPS:  # False for a NaN floor
        t_stop = (v0 - floor) / -accel
        if t_stop < 0.0:
            t_stop = 0.0
        if t_stop > dt:
            t_stop = dt
        return (x + (v0 * t_stop + 0.5 * accel * t_stop * t_stop + floor * (dt - t_stop)),
                floor, 0.0)
    return x + (v0 * dt + 0.5 * accel * dt * dt), v1, accel


def lane_change(tau: float, duration: float, target_y: float,
                y_start: float) -> tuple[float, float]:
    """(y, vy) of a half-cosine lateral move from y_start to target_y, tau seconds into it."""
    if tau >= duration - 1e-9:  # (tolerates the rounding of accumulated time)
        return target_y, 0.0
    phase = math.pi * tau / duration
    dy = target_y - y_start
    return (y_start + dy * 0.5 * (1.0 - math.cos(phase)),
            dy * 0.5 * math.pi / duration * math.sin(phase))


_brake_accel = njit(brake_accel)
_integrate = njit(integrate)
_lane_change = njit(lane_change)


# --------------------------------------------------------------------------- the kernel


@njit
def _merge_in(s: np.ndarray, t: float, dt: float, lane_change_s: float,
              target_y: float, brake_decel: float, brake_delay: float, ramp: float) -> None:
    """``env.traffic._merge_in`` on a state row (t_trigger NaN: not triggered)."""
    accel = 0.0
    triggered = not math.isnan(s[5])
    if triggered and brake_decel > 0.0:
        brake_from = s[5] + lane_change_s + brake_delay
        accel = _brake_accel(s[2], t + 0.5 * dt - brake_from, brake_decel, ramp, 0.0)
    s[0], s[2], s[4] = _integrate(s[0], s[2], accel, dt, 0.0 if accel < 0 else math.nan)
    if triggered:
        s[1], s[3] = _lane_change(t + dt - s[5], lane_change_s, target_y, s[6])


@njit
def _advance(s: np.ndarray, code: int, p: np.ndarray, t: float, dt: float, ego_x: float,
             ego_v: float) -> None:
    """One agent's ``Behaviour.advance`` from t to t + dt, on its state row."""
    if code == 1:  # ConstantSpeed
        s[0], s[2], s[4] = _integrate(s[0], s[2], 0.0, dt, math.nan)
    elif code == 2:  # Braking(start_s, decel_mps2, ramp_s, until_speed_mps)
        accel = _brake_accel(s[2], t + 0.5 * dt - p[0], p[1], p[2], p[3])
        s[0], s[2], s[4] = _integrate(s[0], s[2], accel, dt, p[3] if accel < 0 else math.nan)
    elif code == 3:  # CutIn(headway_s, lane_change_s, target_y_m, brake_*, brake_ramp_s)
        if math.isnan(s[5]):
            gap = s[0] - ego_x
            if ego_v > 0.1 and 0.0 <= gap <= p[0] * ego_v:
                s[5] = t
                s[6] = s[1]
        _merge_in(s, t, dt, p[1], p[2], p[3], p[4], p[5])
    elif code == 4:  # CutOut(start_s, lane_change_s, target_y_m)
        s[0], s[2], s[4] = _integrate(s[0], s[2], 0.0, dt, math.nan)
        if t + dt > p[0]:
            if math.isnan(s[5]):
                s[5] = p[0]
                s[6] = s[1]
            s[1], s[3] = _lane_change(t + dt - s[5], p[1], p[2], s[6])
    elif code == 5:  # OvertakeCutIn(headway_s, lane_change_s, target_y_m, brake_*)
        if math.isnan(s[5]) and s[0] - ego_x >= p[0] * (0.1 if 0.1 > ego_v else ego_v):
            s[5] = t
            s[6] = s[1]
        _merge_in(s, t, dt, p[1], p[2], p[3], p[4], 0.0)


@njit(cache=True)
def _rollout(state: np.ndarray, fixed: np.ndarray, t: float, step_matrix: np.ndarray,
             zu: np.ndarray, speed: float, position: float, accel: float, limit: float,
             dt: float, demand: float, wait_steps: int, n_steps: int, ego_length: float,
             ego_width: float) -> float:
    """The closest in-path gap of ``controller.oracle.rollout_gap`` (see there); ``state``
    and ``zu`` are the caller's copies and are overwritten."""
    n = state.shape[0]
    closest = math.inf
    for k in range(n_steps):
        # The traffic sees the ego before its step (Traffic.step, then EgoVehicle.step).
        for i in range(n):
            code = int(fixed[i, 3])
            if code != 0:
                _advance(state[i], code, fixed[i, 4:], t, dt, position, speed)
        t = t + dt
        # EgoVehicle.step with a checked demand (capped by the caller).
        zu[-1] = demand if k >= wait_steps else 0.0
        zu = np.dot(step_matrix, zu)
        y = zu[-1]
        decel_end = 0.0 if y < 0.0 else (limit if y > limit else y)
        if speed != 0.0:
            decel_mean = 0.5 * (-accel + decel_end)
            v_next = speed - decel_mean * dt
            if v_next <= 0.0:
                position += 0.5 * speed * speed / decel_mean
                speed = 0.0
                accel = 0.0
            else:
                position += 0.5 * (speed + v_next) * dt
                speed = v_next
                accel = -decel_end
        else:
            accel = 0.0
        # Traffic.lead_gap: the nearest agent ahead overlapping the ego's width.
        rear = position - ego_length
        gap = math.inf
        for i in range(n):
            g = state[i, 0] - position
            if (g < gap and state[i, 0] + fixed[i, 0] > rear and fixed[i, 2] == 0.0
                    and abs(state[i, 1]) < 0.5 * (fixed[i, 1] + ego_width)):
                gap = g
        if gap < closest:
            closest = gap
            if closest <= 0.0:
                return closest
        if speed <= 0.0:
            break
    return closest


def rollout_gap(state: np.ndarray, fixed: np.ndarray, t: float, step_matrix: np.ndarray,
                zu: np.ndarray, speed: float, position: float, accel: float, limit: float,
                dt: float, demand: float, wait_steps: int, n_steps: int, ego_length: float,
                ego_width: float) -> float:
    """The compiled rollout (``_rollout``) on copies of ``state`` and ``zu``."""
    return _rollout(state.copy(), fixed, float(t), step_matrix, zu.copy(), float(speed),
                    float(position), float(accel), float(limit), float(dt), float(demand),
                    int(wait_steps), int(n_steps), float(ego_length), float(ego_width))
