"""The Nissan patent's stopping-distance rule (US 4,110,754, FIG. 8; PATENT_NOTES.md §1).

For each confirmed track, with own speed Va and closing speed Vr = -dR/dt:

- the stopping distance Ra = Va^2 / (2 alpha) when the object is stationary
  (Vr ~= Va), and Ra = Vr (2 Va - Vr) / (2 alpha) when Va > Vr (a moving
  object: own braking distance minus the object's, both braking at alpha; the
  two forms join at Vr = Va);
- the in-path tests |theta| <= l_path / R and |d theta / dR| <= l_path / R^2
  (both say "lateral offset within +-l_path": the first now, the second at
  contact, since R d theta/dR - theta R is minus the lateral offset that the
  relative motion extrapolates to R = 0);
- danger when both in-path tests hold and R <= Ra + margin. The OCR of the
  patent reads "R >= Ra"; physically the danger is the range at or inside the
  stopping distance, so this module implements R <= Ra (PATENT_NOTES.md says
  the same).

On danger the controller warns and brakes at ``brake_decel_mps2`` (the car's
full brake by default: full demand, which the road caps at what it gives); a
latch (``controller.latch``) holds the brake until standstill or until the
threat is gone, because the memoryless rule would release as soon as braking
harder than alpha made R > Ra again.

Settings, and why (defaults):

- ``l_path_m`` = 1.2 m. Euro NCAP's least overlap, 50 %, puts the target's
  centre line half the ego's width (0.9 m) off the ego's; the corridor adds
  0.3 m for the track's lateral error (0.1-0.3 m RMS, fmcw_dbf). It stays
  well inside the 3.5 m of a car in the next lane, whose track keeps
  |y| >= 1.8 m (p99 lateral error 1.3 m in FA_abreast).
- The contact test tolerates the extrapolation's noise: the predicted offset
  at contact, y + vy R / Vr, carries sigma^2 = sigma_y^2 + (R / Vr)^2 sigma_vy^2
  from the track's lateral position and speed errors (``lateral_sigma_m``
  0.2 m, ``lateral_speed_sigma_mps`` 0.3 m/s: the tracker's RMS errors on
  fmcw_dbf; the observation carries no covariance), so the test reads
  |d theta / dR| <= (l_path + k sigma) / R^2 with k = ``path_sigmas`` (2). A
  lateral speed error of 0.3 m/s moves the extrapolated offset 0.6 m at TTC
  2 s, which vetoed a 50 % overlap target (0.9 m) under the bare test half
  the time; a target really leaving the path (1 m/s sideways) still fails.
  The position test, which is what keeps adjacent-lane objects out, has no
  tolerance.
- Danger must hold in 2 of the last 3 cycles (``persistence``,
  ``controller.persistence``) before the brake engages: one cycle (50 ms)
  later for a real threat, never for a single-cycle excursion of a track.
- ``alpha`` comes from the car, not a constant: ``alpha_fraction`` (0.5) of the
  brake limit the controller believes in, which is the nominal (dry-road)
  limit from ``VehicleCapability`` until the car's own braking saturates below
  it (``controller.capability``): 4.9 m/s^2 on the default car, where the patent
  example's fixed 5 m/s^2 was more than a wet road (mu 0.5) gives. Half the
  limit leaves room for the 2-of-3 persistence and ``margin_m`` 2 m.
- The brake acts only after its delay L (dead time + lag constant, 0.4 s on
  the default car, from ``VehicleCapability``), during which the car covers
  Va L: with ``include_brake_delay`` (default) that is added to Ra. Without
  it, on a wet road (mu 0.5, limit 4.9 m/s^2 = alpha) nothing was left for the
  delay, and the rule collided at 72 and 95 km/h.

Tracks whose angle the radar did not measure (``angle_valid`` = 0, e.g. a
range-only multi-frequency CW radar) go through the same in-path tests, on
what the observation states for them: the bound of their azimuth that the
radar's beam sets (``env.observation``). The rule cannot claim such a track
in path unless the whole beam is inside the path at its range, so it does
not brake for the adjacent-lane or oncoming objects that a range-only radar
cannot tell from its own lane's.

A structure the ego drives under (a sign gantry: a stationary track the tracker
flags overhead from its echo level against range) never reaches the rule: the
observation leaves it out of its slots (``env.observation.drivable_overhead``,
the one predicate every controller shares). The flag needs its level to have
fallen along the elevation beam, which takes the ego to about 45 m of a gantry
5.5 m up; the rule's own braking range at higher speeds (92 m at 100 km/h)
comes before that, and it brakes until the flag arrives.

Objects closing faster than own speed (oncoming, Vr > Va) use the stationary
form Va^2 / (2 alpha), the own braking distance; the patent does not cover
them. Objects that are not closing (Vr <= 0) are never a danger.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.base import Controller, decel_to_action, register_controller
from controller.capability import BrakeResponseEstimate
from controller.latch import BrakeLatch, LatchConfig, threat_persists
from controller.persistence import Persistence, PersistenceConfig
from env.observation import DecodedObservation, decode
from env.vehicle import VehicleCapability
from radar.validation import bounded, flag, nested, optional_bounded, require_range, validate_fields


def stopping_distance(
    va: np.ndarray | float,
    vr: np.ndarray | float,
    alpha: float,
    stationary_tolerance: float = 0.0,
) -> np.ndarray:
    """Ra (m) for own speed ``va`` and closing speed ``vr`` (m/s), deceleration ``alpha``.

    Stationary form Va^2 / (2 alpha) when vr >= va - stationary_tolerance (and
    for vr > va, see the module docstring); moving form Vr (2 Va - Vr) / (2 alpha)
    otherwise. Vectorised over va and vr.
    """
    va_a = np.asarray(va, dtype=float)
    vr_a = np.asarray(vr, dtype=float)
    alpha = require_range("stopping_distance", "alpha", alpha, 0.0, np.inf, lo_open=True)
    stationary = vr_a >= va_a - stationary_tolerance
    ra_stationary = va_a * va_a / (2.0 * alpha)
    ra_moving = vr_a * (2.0 * va_a - vr_a) / (2.0 * alpha)
    return np.where(stationary, ra_stationary, ra_moving)


def in_path(
    theta: np.ndarray | float,
    dtheta_dr: np.ndarray | float,
    r: np.ndarray | float,
    l_path: float,
    contact_tolerance_m: np.ndarray | float = 0.0,
) -> np.ndarray:
    """The patent's two in-path tests: |theta| <= l/R and |dtheta/dR| <= (l + tol)/R^2.

    ``contact_tolerance_m`` widens only the second (contact) test, by the
    uncertainty of the extrapolated offset at contact; 0 is the patent's form.
    """
    th = np.asarray(theta, dtype=float)
    dth = np.asarray(dtheta_dr, dtype=float)
    rr = np.asarray(r, dtype=float)
    tol = np.asarray(contact_tolerance_m, dtype=float)
    with np.errstate(divide="ignore"):
        return (np.abs(th) <= l_path / rr) & (np.abs(dth) <= (l_path + tol) / (rr * rr))


def contact_offset_sigma(
    r: np.ndarray | float,
    closing_speed_mps: np.ndarray | float,
    lateral_sigma_m: float,
    lateral_speed_sigma_mps: float,
) -> np.ndarray:
    """One sigma (m) of the lateral offset extrapolated to contact, y + vy R / Vr.

    sqrt(sigma_y^2 + (R / Vr)^2 sigma_vy^2); sigma_y where the object is not
    closing (nothing to extrapolate to).
    """
    rr, vr = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(closing_speed_mps, float))
    ttc = np.divide(rr, vr, out=np.zeros(rr.shape), where=vr > 0.0)
    return np.sqrt(lateral_sigma_m**2 + (ttc * lateral_speed_sigma_mps) ** 2)


@dataclass(frozen=True)
class StoppingDistanceConfig:
    """Settings of the patent rule.

    alpha_mps2: the deceleration assumed in Ra (lower = earlier warning); None =
    alpha_fraction x the brake limit the controller believes in (module docstring).
    include_brake_delay: add own speed x the car's brake delay to Ra.
    l_path_m: the lateral half-width of the path for the in-path tests.
    margin_m: danger when R <= Ra + margin_m (covers actuator lag).
    stationary_tolerance_mps: Vr within this of Va counts as a stationary object.
    lateral_sigma_m, lateral_speed_sigma_mps, path_sigmas: the contact test's
    tolerance, path_sigmas x the sigma of the extrapolated offset at contact
    (module docstring); path_sigmas = 0 is the patent's bare test.
    brake_decel_mps2: braking applied on danger; None = the car's full brake.
    cycle_time_s: the radar cycle (for the brake-capability estimate's window).
    persistence: danger must hold in M of the last N cycles before braking.
    """

    alpha_mps2: float | None = optional_bounded(0.0, 15.0, lo_open=True)
    alpha_fraction: float = bounded(0.5, 0.0, 1.0, lo_open=True)
    include_brake_delay: bool = flag(True)
    l_path_m: float = bounded(1.2, 0.0, 5.0, lo_open=True)
    margin_m: float = bounded(2.0, 0.0, 50.0)
    stationary_tolerance_mps: float = bounded(1.0, 0.0, 10.0)
    lateral_sigma_m: float = bounded(0.2, 0.0, 5.0)
    lateral_speed_sigma_mps: float = bounded(0.3, 0.0, 10.0)
    path_sigmas: float = bounded(2.0, 0.0, 10.0)
    brake_decel_mps2: float | None = optional_bounded(0.0, 30.0, lo_open=True)
    cycle_time_s: float = bounded(0.05, 0.0, 1.0, lo_open=True)
    latch: LatchConfig = nested(LatchConfig)
    persistence: PersistenceConfig = nested(PersistenceConfig)

    def __post_init__(self) -> None:
        validate_fields(self)


class StoppingDistanceController(Controller):
    """Warn and brake when an in-path track is inside the stopping distance."""

    name = "stopping_distance"

    def __init__(
        self,
        config: StoppingDistanceConfig | None = None,
        capability: VehicleCapability | None = None,
    ) -> None:
        super().__init__(capability)
        self.config = StoppingDistanceConfig() if config is None else config
        self._latch = BrakeLatch(self.config.latch)
        self._persistence = Persistence(self.config.persistence)
        self.brake_estimate = BrakeResponseEstimate(self.capability, self.config.cycle_time_s)
        self.danger = False

    def reset(self, capability: VehicleCapability | None = None) -> None:
        super().reset(capability)
        self._latch.reset()
        self._persistence.reset()
        self.brake_estimate.reset(self.capability)
        self.danger = False

    @property
    def alpha_mps2(self) -> float:
        """The deceleration in Ra now: the setting, or a share of the believed limit."""
        if self.config.alpha_mps2 is not None:
            return float(self.config.alpha_mps2)
        return self.config.alpha_fraction * self.brake_estimate.limit_mps2

    def assess(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per track slot: (danger, in-path candidate) boolean arrays."""
        return self._assess(decode(obs))

    def _assess(self, o: DecodedObservation) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        t = o.tracks
        confirmed = (t["present"] > 0.5) & (t["confirmed"] > 0.5)
        r = t["range"]
        vr = -t["range_rate"]
        tol = cfg.path_sigmas * contact_offset_sigma(
            r, vr, cfg.lateral_sigma_m, cfg.lateral_speed_sigma_mps
        )
        path = in_path(t["azimuth"], t["dtheta_dr"], r, cfg.l_path_m, tol)
        candidate = confirmed & path
        ra = stopping_distance(o.ego_speed, vr, self.alpha_mps2, cfg.stationary_tolerance_mps)
        if cfg.include_brake_delay:
            ra = ra + max(o.ego_speed, 0.0) * self.capability.brake_delay_s
        danger = candidate & (vr > 0.0) & (r <= ra + cfg.margin_m)
        return danger, candidate

    def act(self, obs: np.ndarray) -> np.ndarray:
        cfg = self.config
        o = decode(obs)
        self.brake_estimate.observe(o.ego_decel, o.ego_speed)  # alpha follows the road
        nominal = float(self.capability.max_decel_mps2)  # what an action of 1 demands
        danger, _ = self._assess(o)
        self.danger = bool(danger.any())
        confirmed_danger = bool(self._persistence.update(self.danger))
        threat = threat_persists(o, cfg.latch)
        braking = self._latch.update(confirmed_danger, o.ego_speed, threat)
        self.warning = braking
        if not braking:
            action = decel_to_action(0.0, nominal)
        else:
            decel = nominal if cfg.brake_decel_mps2 is None else cfg.brake_decel_mps2
            action = decel_to_action(decel, nominal)
        self.brake_estimate.commanded(float(action[0]))
        return action


register_controller(
    "stopping_distance",
    lambda capability=None, **kw: StoppingDistanceController(
        StoppingDistanceConfig(**kw), capability
    ),
)
