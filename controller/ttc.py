"""Staged time-to-collision AEB: warning, two partial braking stages, full braking.

This follows the widely copied MATLAB "Autonomous Emergency Braking with
Sensor Fusion" example (REFERENCES.md, "Rule-based AEB practice"). With own
speed v, each stage has a stopping time, the time to stop from v at that
stage's deceleration, and a stage triggers when the time to collision of an
in-path track falls below its stopping time plus a margin (0.1 s):

    stage      deceleration a_s                 trigger: TTC <
    FCW        (warning only)                   t_react + v / a_driver + margin
    PB1        0.388 A (3.8 m/s^2 on 9.8)       L + v / a_PB1 + margin
    PB2        0.541 A (5.3 m/s^2 on 9.8)       L + v / a_PB2 + margin
    FB         A (the car's limit)              L + v / a_FB + margin

The stage decelerations are shares of the car's nominal (dry-road) limit A
from its ``VehicleCapability`` (the example's 3.8, 5.3 and 9.8 m/s^2 on a
9.8 m/s^2 car), and each stage demands its own deceleration on every road
(the env maps an action to a share of the nominal limit; the road caps what
is realised). For the stopping times each is capped at the limit the brake
really shows (``controller.capability``: the nominal limit until the car's
own braking saturates below it, e.g. PB1 on snow).

Unlike the example, whose brake acts at once, each stopping time also
includes the car's brake delay L (``VehicleCapability.brake_delay_s``: its
dead time + actuator lag constant, 0.1 + 0.3 s by default): the stage's deceleration
is only there after L. With the example's 0.1 s margin alone the stages came
too late whenever the cascade had no time to escalate: creeping up to a
stopped car at 1.5 m/s, PB1 triggered at TTC 0.5 s, 0.75 m out, and the
brake had not built up at contact.

The forward collision warning leaves the driver a reaction time (1.2 s) plus
the time to stop braking at a driver's deceleration a_driver (4 m/s^2 in the
example; a setting). Each stage's deceleration, and so its stopping time, is
capped at the brake limit the controller believes in (once the car's braking
has shown a slippery road, full braking is weaker and must start earlier).
As in the example, the stopping times use own speed, not closing speed, so a
slower lead triggers the stages earlier than strictly needed.

TTC = R / (-dR/dt) of a confirmed track that closes faster than
``min_closing_speed_mps`` and is in path: lateral offset |y| <= ``half_width_m``.
When the closing speed of the most threatening track grows (a lead that
brakes) faster than ``min_closing_accel_mps2``, the time to collision under
that constant relative acceleration a (the "enhanced TTC": the first t with
R + R' t + a t^2 / 2 = 0) is used when it is shorter. a is d(dR/dt)/dt of that
track, differenced over the radar cycle ``cycle_time_s`` and smoothed
(``accel_smoothing``), restarted when the most threatening track changes.
Plain TTC takes a braking lead for one at constant speed and reaches the
thresholds late: behind a lead braking at 0.3 g from 12 m (FMVSS 127) the
stages engaged at TTC 3.2 s with the closing speed still growing, PB1's
3.8 m/s^2 could not match the lead, and full braking came too late (contact
at 2-4 km/h at 50 and 80 km/h).

A track without a measured angle (``angle_valid`` = 0) is tested on the bound of
its lateral offset that the radar's beam sets (``env.observation``): it is in
path only where the whole beam is. ``half_width_m`` = 1.2 m: Euro NCAP's least overlap,
50 %, puts the target's centre line half the ego's width (0.9 m) off the
ego's, plus 0.3 m for the track's lateral error (0.1-0.3 m RMS, fmcw_dbf); a
car in the next lane (3.5 m) keeps its track beyond 1.8 m.

A structure the ego drives under (a stationary track the tracker flags
overhead) is left out of the observation (``env.observation.drivable_overhead``),
so it is never a candidate. The flag comes at about 45 m of a gantry 5.5 m up;
PB1's threshold (L + v / a_PB1 + margin: 4.9 s, 81 m at 60 km/h) comes before
it, so the AEB still brakes under a gantry until the flag releases it.

A stage counts once it held in 2 of the last 3 cycles (``persistence``,
``controller.persistence``): the highest stage reached in at least M of the
last N cycles. A threat that holds is acted on one cycle (50 ms) later; a
single-cycle excursion of a track (a wide car's detections wandering across
its face) never is. Braking stages latch (``controller.latch``): the stage
only escalates, and the brake holds until standstill or the threat is gone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.base import Controller, decel_to_action, register_controller
from controller.capability import BrakeResponseEstimate
from controller.latch import BrakeLatch, LatchConfig, threat_persists
from controller.persistence import Persistence, PersistenceConfig
from env.observation import DecodedObservation, decode
from env.vehicle import VehicleCapability
from radar.validation import bounded, nested, require_range, validate_fields

#: Stage numbers, in escalating order.
NONE, FCW, PB1, PB2, FB = 0, 1, 2, 3, 4
STAGE_NAMES = ("none", "fcw", "pb1", "pb2", "fb")


@dataclass(frozen=True)
class TtcAebConfig:
    """Settings of the staged AEB (defaults: the MATLAB example).

    pb1_share, pb2_share, fb_share: each braking stage's deceleration as a share
    of the car's nominal limit (3.8, 5.3 and 9.8 m/s^2 of the example's 9.8).
    """

    reaction_time_s: float = bounded(1.2, 0.0, 5.0)
    driver_decel_mps2: float = bounded(4.0, 0.0, 15.0, lo_open=True)
    pb1_share: float = bounded(3.8 / 9.8, 0.0, 1.0, lo_open=True)
    pb2_share: float = bounded(5.3 / 9.8, 0.0, 1.0, lo_open=True)
    fb_share: float = bounded(1.0, 0.0, 1.0, lo_open=True)
    time_margin_s: float = bounded(0.1, 0.0, 2.0)
    half_width_m: float = bounded(1.2, 0.0, 5.0, lo_open=True)
    min_closing_speed_mps: float = bounded(0.1, 0.0, 10.0)
    min_closing_accel_mps2: float = bounded(1.0, 0.0)
    accel_smoothing: float = bounded(0.3, 0.0, 1.0, lo_open=True)
    cycle_time_s: float = bounded(0.05, 0.0, 1.0, lo_open=True)
    latch: LatchConfig = nested(LatchConfig)
    persistence: PersistenceConfig = nested(PersistenceConfig)

    def __post_init__(self) -> None:
        validate_fields(self)
        # The stages escalate: each brakes at least as hard as the one before.
        require_range("TtcAebConfig", "pb2_share", self.pb2_share, self.pb1_share, 1.0)
        require_range("TtcAebConfig", "fb_share", self.fb_share, self.pb2_share, 1.0)

    def stage_decels(self, nominal_mps2: float, limit_mps2: float | None = None) -> np.ndarray:
        """Deceleration per braking stage (PB1, PB2, FB): shares of the nominal limit,
        capped at ``limit_mps2`` (the limit the brake shows; default the nominal)."""
        shares = np.array([self.pb1_share, self.pb2_share, self.fb_share])
        cap = nominal_mps2 if limit_mps2 is None else min(limit_mps2, nominal_mps2)
        return np.minimum(shares * nominal_mps2, cap)


def stage_thresholds(
    ego_speed_mps: float,
    config: TtcAebConfig,
    nominal_mps2: float,
    brake_delay_s: float = 0.0,
    limit_mps2: float | None = None,
) -> np.ndarray:
    """TTC thresholds (s) of FCW, PB1, PB2, FB at own speed ``ego_speed_mps``.

    ``nominal_mps2`` is the car's nominal limit, ``limit_mps2`` the believed
    one (``stage_decels``); ``brake_delay_s`` (the car's brake delay L) is
    added to the braking stages.
    """
    v = max(float(ego_speed_mps), 0.0)
    fcw = config.reaction_time_s + v / config.driver_decel_mps2
    braking = brake_delay_s + v / config.stage_decels(nominal_mps2, limit_mps2)
    return np.concatenate(([fcw], braking)) + config.time_margin_s


def time_to_collision(
    range_m: np.ndarray, range_rate_mps: np.ndarray, min_closing_speed_mps: float = 0.0
) -> np.ndarray:
    """R / closing speed; inf where the closing speed is at most the minimum."""
    r = np.asarray(range_m, dtype=float)
    closing = -np.asarray(range_rate_mps, dtype=float)
    out = np.full(np.broadcast(r, closing).shape, np.inf)
    ok = closing > max(min_closing_speed_mps, 0.0)
    np.divide(r, closing, out=out, where=ok)
    return out


def time_to_collision_accel(range_m: float, range_rate_mps: float, accel_mps2: float) -> float:
    """First t > 0 with R + R' t + a t^2 / 2 = 0 (inf if never), a = d(dR/dt)/dt.

    a = 0 is the plain TTC R / (-R'). A stopping lead is extrapolated past its
    stop, so the result errs early, on the safe side.
    """
    r, v, a = float(range_m), float(range_rate_mps), float(accel_mps2)
    if a == 0.0:
        return r / -v if v < 0.0 else math.inf
    disc = v * v - 2.0 * a * r
    if disc < 0.0:
        return math.inf  # the closing stops before contact
    root = math.sqrt(disc)
    # Roots (-v -+ root) / a; the smallest positive one.
    times = [t for t in ((-v - root) / a, (-v + root) / a) if t > 0.0]
    return min(times) if times else math.inf


class ClosingAcceleration:
    """Smoothed d(dR/dt)/dt of the most threatening track, from its range rate over cycles.

    A new object (its range more than ``jump_m`` from where the previous one
    was predicted to be) restarts the estimate at 0.
    """

    jump_m = 1.0

    def __init__(self, cycle_time_s: float, smoothing: float) -> None:
        self.dt = cycle_time_s
        self.smoothing = smoothing
        self.reset()

    def reset(self) -> None:
        self._prev: tuple[float, float] | None = None
        self.accel_mps2 = 0.0

    def update(self, range_m: float | None, range_rate_mps: float = 0.0) -> float:
        """This cycle's (range, range rate) of the threat, or None when there is none."""
        if range_m is None:
            self.reset()
            return 0.0
        prev = self._prev
        if prev is None or abs(range_m - (prev[0] + prev[1] * self.dt)) > self.jump_m:
            self.accel_mps2 = 0.0
        else:
            raw = (range_rate_mps - prev[1]) / self.dt
            self.accel_mps2 += self.smoothing * (raw - self.accel_mps2)
        self._prev = (float(range_m), float(range_rate_mps))
        return self.accel_mps2


def stage_for_ttc(ttc_s: float, thresholds: np.ndarray) -> int:
    """The highest stage whose threshold the TTC is below (0 when none)."""
    below = np.flatnonzero(ttc_s < np.asarray(thresholds))
    return int(below[-1]) + 1 if below.size else NONE


class TtcAebController(Controller):
    """Staged AEB on the smallest TTC among confirmed in-path tracks."""

    name = "ttc"

    def __init__(
        self, config: TtcAebConfig | None = None, capability: VehicleCapability | None = None
    ) -> None:
        super().__init__(capability)
        self.config = TtcAebConfig() if config is None else config
        self._latch = BrakeLatch(self.config.latch)
        self._persistence = Persistence(self.config.persistence)
        self._closing_accel = ClosingAcceleration(
            self.config.cycle_time_s, self.config.accel_smoothing
        )
        self.brake_estimate = BrakeResponseEstimate(self.capability, self.config.cycle_time_s)
        self.stage = NONE
        self.min_ttc_s = np.inf

    def reset(self, capability: VehicleCapability | None = None) -> None:
        super().reset(capability)
        self._latch.reset()
        self._persistence.reset()
        self._closing_accel.reset()
        self.brake_estimate.reset(self.capability)
        self.stage = NONE
        self.min_ttc_s = np.inf

    def candidates(self, o: DecodedObservation) -> np.ndarray:
        """Confirmed tracks in path (|y| <= half-width; for a track without angle, its bound)."""
        t = o.tracks
        confirmed = (t["present"] > 0.5) & (t["confirmed"] > 0.5)
        return confirmed & (np.abs(t["lateral_offset"]) <= self.config.half_width_m)

    def act(self, obs: np.ndarray) -> np.ndarray:
        cfg = self.config
        o = decode(obs)
        nominal = float(self.capability.max_decel_mps2)
        limit = self.brake_estimate.observe(o.ego_decel, o.ego_speed)
        candidate = self.candidates(o)
        ttc = time_to_collision(
            o.tracks["range"], o.tracks["range_rate"], cfg.min_closing_speed_mps
        )
        ttc = np.where(candidate, ttc, np.inf)
        threat = int(np.argmin(ttc)) if ttc.size and np.isfinite(ttc.min()) else None
        self.min_ttc_s = np.inf if threat is None else float(ttc[threat])
        if threat is None:
            self._closing_accel.update(None)
        else:
            r, rr = float(o.tracks["range"][threat]), float(o.tracks["range_rate"][threat])
            accel = self._closing_accel.update(r, rr)
            if accel < -cfg.min_closing_accel_mps2:
                self.min_ttc_s = min(self.min_ttc_s, time_to_collision_accel(r, rr, accel))
        thresholds = stage_thresholds(
            o.ego_speed, cfg, nominal, self.capability.brake_delay_s, limit
        )
        now = self._persistence.update(stage_for_ttc(self.min_ttc_s, thresholds))

        holding = threat_persists(o, cfg.latch)
        latched_before = self._latch.engaged
        braking = self._latch.update(now >= PB1, o.ego_speed, holding)
        if braking:
            self.stage = max(now, self.stage if latched_before else NONE, PB1)
        else:
            self.stage = now if now == FCW else NONE
        self.warning = self.stage >= FCW
        if self.stage < PB1:
            action = decel_to_action(0.0, nominal)
        else:
            # The stage's own demand, a share of the nominal limit (what the env maps an
            # action to); the road caps what it realises, and that cap shows the road.
            decel = float(cfg.stage_decels(nominal)[self.stage - PB1])
            action = decel_to_action(decel, nominal)
        self.brake_estimate.commanded(float(action[0]))
        return action


register_controller(
    "ttc", lambda capability=None, **kw: TtcAebController(TtcAebConfig(**kw), capability)
)
