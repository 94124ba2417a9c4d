"""Pure scoring functions for the benchmark: one record per episode, and the rates.

An episode is scored from its per-step trace (``EpisodeTrace``: time, true gap,
closing speed, TTC, ego speed, achieved deceleration, brake demand, warning
flag). ``episode_record`` returns the record (``RECORD_FIELDS``); values that
do not exist for an episode (no warning, never closing) are None, so a record
is JSON as it stands. The definitions, as a Euro NCAP or FMVSS 127 reader
would check them:

- ``brake_onset_time_s`` / ``brake_onset_ttc_s``: the first cycle whose brake
  demand is >= ``BRAKE_ONSET_MPS2`` (0.5 m/s^2).
- ``stop_gap_m``: the true gap to the in-path object at standstill (None when
  the ego did not stop, collided, or had nothing ahead).
- ``speed_loss_kph``: start speed minus the lowest speed of the run.
- ``max_decel_mps2`` / ``mean_decel_mps2``: peak and mean achieved
  deceleration, the mean over the cycles braking at >= 0.5 m/s^2 (0 if none);
  ``max_jerk_mps3`` / ``mean_jerk_mps3`` likewise for |d decel / dt| while moving.
- ``false_activation``: where no threat is expected, a peak deceleration of at
  least 0.25 g, exactly ``FALSE_ACTIVATION_DECEL_MPS2`` = 0.25 x 9.81 =
  2.4525 m/s^2 (FMVSS 127's false-activation criterion).
- ``unavoidable``: full braking from the first cycle still touches an object
  (the benchmark works it out on the ground truth); no controller could avoid it.
- ``onset_vs_oracle_s`` and ``nuisance_braking`` need the oracle's run of the
  same scenario and seed and are filled in by ``compare_with_oracle``:
  brake onset minus the oracle's (negative = earlier), and, in threat scenes,
  whether the ego braked at >= ``NUISANCE_DECEL_MPS2`` (1 m/s^2, achieved)
  more than ``NUISANCE_LEAD_S`` (1 s) before the oracle's onset (or at all,
  when the oracle never had to brake).

Aggregates: the Wilson score interval for rates, Euro NCAP-style points from
the relative impact speed, the NeuroNCAP score and the composite
(``composite_score``) that ranks the controllers.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from env.vehicle import G_MPS2
from radar.validation import require_choice, require_int, require_range

#: The fields of one benchmark record, in order (DESIGN.md).
RECORD_FIELDS: tuple[str, ...] = (
    "scenario",
    "controller",
    "collided",
    "impact_speed_kph",
    "min_ttc_s",
    "min_gap_m",
    "warning_ttc_s",
    "brake_onset_ttc_s",
    "max_decel_mps2",
    "max_jerk_mps3",
    "false_activation",
    "brake_onset_time_s",
    "onset_vs_oracle_s",
    "stop_gap_m",
    "speed_loss_kph",
    "mean_decel_mps2",
    "mean_jerk_mps3",
    "nuisance_braking",
    "unavoidable",
    "decel_1mps2_time_s",
)

#: The per-step quantities a trace holds.
TRACE_FIELDS: tuple[str, ...] = (
    "time_s",
    "gap_m",
    "closing_speed_mps",
    "ttc_s",
    "ego_speed_mps",
    "decel_mps2",
    "brake_demand_mps2",
    "warning",
)

MPS_TO_KPH = 3.6
#: FMVSS 127 false activation: automatic braking of 0.25 g or more (0.25 x 9.81 = 2.4525 m/s^2).
FALSE_ACTIVATION_DECEL_MPS2 = 0.25 * G_MPS2
#: A brake demand at or above this counts as brake onset (ignores numerical dribble).
BRAKE_ONSET_MPS2 = 0.5
#: Nuisance braking: achieved deceleration at or above this ...
NUISANCE_DECEL_MPS2 = 1.0
#: ... more than this long before the oracle's brake onset, in a threat scene.
NUISANCE_LEAD_S = 1.0


@dataclass(frozen=True)
class EpisodeTrace:
    """Per-step arrays of one episode, all the same length (>= 1).

    ``gap_m`` is the true bumper-to-bumper gap to the in-path lead (inf if none),
    ``ttc_s`` inf when not closing; the others are finite. ``time_s`` increases.
    """

    time_s: np.ndarray
    gap_m: np.ndarray
    closing_speed_mps: np.ndarray
    ttc_s: np.ndarray
    ego_speed_mps: np.ndarray
    decel_mps2: np.ndarray
    brake_demand_mps2: np.ndarray
    warning: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in TRACE_FIELDS:
            dtype = bool if name == "warning" else float
            arr = np.asarray(getattr(self, name), dtype=dtype).reshape(-1)
            if n is None:
                n = arr.size
            if arr.size != n or n == 0:
                raise ValueError(
                    f"EpisodeTrace.{name} has {arr.size} samples; all fields need the same "
                    f"number, at least 1 (time_s has {n})"
                )
            if dtype is float:
                bad = np.isnan(arr) if name in ("gap_m", "ttc_s") else ~np.isfinite(arr)
                if bad.any():
                    raise ValueError(
                        f"EpisodeTrace.{name} has invalid values at {np.flatnonzero(bad)[:5]}"
                    )
            object.__setattr__(self, name, arr)
        if np.any(np.diff(self.time_s) <= 0):
            raise ValueError("EpisodeTrace.time_s must increase strictly")

    def __len__(self) -> int:
        return int(self.time_s.size)

    @classmethod
    def from_steps(cls, steps: Iterable[Mapping[str, Any]]) -> EpisodeTrace:
        """Build from one mapping per step holding the ``TRACE_FIELDS``."""
        rows = list(steps)
        return cls(**{name: [row[name] for row in rows] for name in TRACE_FIELDS})


def _none_if_not_finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def first_contact_index(trace: EpisodeTrace) -> int | None:
    """Index of the first step with gap <= 0, or None."""
    hit = np.flatnonzero(trace.gap_m <= 0.0)
    return int(hit[0]) if hit.size else None


def min_ttc_s(trace: EpisodeTrace) -> float | None:
    """Smallest TTC seen (None if the lead never closed)."""
    return _none_if_not_finite(float(np.min(trace.ttc_s)))


def ttc_at_first(trace: EpisodeTrace, mask: np.ndarray) -> float | None:
    """TTC at the first step where ``mask`` holds (None if never, or not closing then)."""
    idx = np.flatnonzero(np.asarray(mask, dtype=bool))
    return None if idx.size == 0 else _none_if_not_finite(float(trace.ttc_s[idx[0]]))


def max_jerk_mps3(trace: EpisodeTrace) -> float:
    """Largest |d decel / dt| between consecutive steps while the ego moves.

    Steps ending at standstill are left out: the deceleration drops to zero when
    the car stops, a step the brake system does not make (nobody feels it as a jerk).
    """
    if len(trace) < 2:
        return 0.0
    rate = np.abs(np.diff(trace.decel_mps2)) / np.diff(trace.time_s)
    moving = (trace.ego_speed_mps[:-1] > 0.0) & (trace.ego_speed_mps[1:] > 0.0)
    rate = rate[moving]
    return float(rate.max()) if rate.size else 0.0


def mean_jerk_mps3(trace: EpisodeTrace, braking_mps2: float = BRAKE_ONSET_MPS2) -> float:
    """Mean |d decel / dt| over the moving steps where either end brakes at >= braking_mps2."""
    if len(trace) < 2:
        return 0.0
    rate = np.abs(np.diff(trace.decel_mps2)) / np.diff(trace.time_s)
    moving = (trace.ego_speed_mps[:-1] > 0.0) & (trace.ego_speed_mps[1:] > 0.0)
    braking = (trace.decel_mps2[:-1] >= braking_mps2) | (trace.decel_mps2[1:] >= braking_mps2)
    rate = rate[moving & braking]
    return float(rate.mean()) if rate.size else 0.0


def time_at_first(trace: EpisodeTrace, mask: np.ndarray) -> float | None:
    """Time of the first step where ``mask`` holds (None if never)."""
    idx = np.flatnonzero(np.asarray(mask, dtype=bool))
    return None if idx.size == 0 else float(trace.time_s[idx[0]])


def stop_gap_m(trace: EpisodeTrace, collided: bool) -> float | None:
    """Gap at standstill to the in-path object (None: no stop, a collision, nothing ahead)."""
    if collided or trace.ego_speed_mps[-1] > 0.0:
        return None
    return _none_if_not_finite(float(trace.gap_m[-1]))


def is_false_activation(
    max_decel_mps2: float,
    threat_expected: bool,
    threshold_mps2: float = FALSE_ACTIVATION_DECEL_MPS2,
) -> bool:
    """Peak braking >= threshold where no collision was coming."""
    return (not threat_expected) and max_decel_mps2 >= threshold_mps2


def episode_record(
    trace: EpisodeTrace,
    scenario: str,
    controller: str,
    threat_expected: bool,
    collided: bool | None = None,
    impact_speed_kph: float | None = None,
    brake_onset_mps2: float = BRAKE_ONSET_MPS2,
    false_activation_mps2: float = FALSE_ACTIVATION_DECEL_MPS2,
    unavoidable: bool = False,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The benchmark record of one episode (``RECORD_FIELDS`` first, then ``extra``).

    ``collided`` / ``impact_speed_kph`` from the env win when given; otherwise a
    contact is the first step with gap <= 0 and the impact speed is the closing
    speed there. ``min_gap_m`` is clipped at 0.
    """
    contact = first_contact_index(trace)
    hit = (contact is not None) if collided is None else bool(collided)
    if not hit:
        impact = 0.0
    elif impact_speed_kph is not None:
        impact = float(impact_speed_kph)
    elif contact is not None:
        impact = max(float(trace.closing_speed_mps[contact]), 0.0) * MPS_TO_KPH
    else:
        impact = 0.0
    max_decel = float(np.max(trace.decel_mps2))
    braking = trace.decel_mps2[trace.decel_mps2 >= brake_onset_mps2]
    record: dict[str, Any] = {
        "scenario": str(scenario),
        "controller": str(controller),
        "collided": hit,
        "impact_speed_kph": impact,
        "min_ttc_s": min_ttc_s(trace),
        "min_gap_m": _none_if_not_finite(max(float(np.min(trace.gap_m)), 0.0)),
        "warning_ttc_s": ttc_at_first(trace, trace.warning),
        "brake_onset_ttc_s": ttc_at_first(trace, trace.brake_demand_mps2 >= brake_onset_mps2),
        "max_decel_mps2": max_decel,
        "max_jerk_mps3": max_jerk_mps3(trace),
        "false_activation": is_false_activation(max_decel, threat_expected, false_activation_mps2),
        "brake_onset_time_s": time_at_first(trace, trace.brake_demand_mps2 >= brake_onset_mps2),
        "onset_vs_oracle_s": None,
        "stop_gap_m": stop_gap_m(trace, hit),
        "speed_loss_kph": float(trace.ego_speed_mps[0] - trace.ego_speed_mps.min()) * MPS_TO_KPH,
        "mean_decel_mps2": float(braking.mean()) if braking.size else 0.0,
        "mean_jerk_mps3": mean_jerk_mps3(trace, brake_onset_mps2),
        "nuisance_braking": None,
        "unavoidable": bool(unavoidable),
        "decel_1mps2_time_s": time_at_first(trace, trace.decel_mps2 >= NUISANCE_DECEL_MPS2),
    }
    if extra:
        clash = set(extra) & set(record)
        if clash:
            raise ValueError(f"episode_record.extra may not override {sorted(clash)}")
        record.update(extra)
    return record


def compare_with_oracle(
    records: list[dict[str, Any]], oracle: str = "oracle"
) -> list[dict[str, Any]]:
    """Fill ``onset_vs_oracle_s`` and ``nuisance_braking`` from the oracle's run of the same
    scenario, seed and radar-fault condition (module docstring); records without one keep
    None. In place; returned."""
    def key(r: Mapping[str, Any]) -> tuple:
        return r["scenario"], r.get("seed"), r.get("faults", "none")

    ref = {key(r): r for r in records if r["controller"] == oracle}
    for r in records:
        o = ref.get(key(r))
        if o is None:
            continue
        onset, o_onset = r["brake_onset_time_s"], o["brake_onset_time_s"]
        r["onset_vs_oracle_s"] = (
            None if onset is None or o_onset is None else float(onset - o_onset)
        )
        if not r["threat_expected"]:
            r["nuisance_braking"] = None
            continue
        first = r["decel_1mps2_time_s"]
        r["nuisance_braking"] = bool(
            first is not None and (o_onset is None or first < o_onset - NUISANCE_LEAD_S)
        )
    return records


#: Composite weights: avoidance (NeuroNCAP / 5 over avoidable threat runs),
#: no false activation, no nuisance braking. They sum to 1; see ``composite_score``.
COMPOSITE_WEIGHTS: tuple[float, float, float] = (0.6, 0.25, 0.15)


def composite_score(records: Iterable[Mapping[str, Any]]) -> float | None:
    """One number in [0, 100] that ranks controllers over the same runs (higher is better).

    100 x (0.6 A + 0.25 (1 - F) + 0.15 (1 - N)), where A is the mean NeuroNCAP
    score / 5 over the threat runs that were not physically unavoidable (1 =
    every collision avoided; a collision scores less the harder the impact), F
    the false-activation rate over no-threat runs and N the nuisance-braking
    rate over threat runs that have an oracle to compare with. A missing part
    (no such runs) takes its weight out and the rest are renormalised; None
    when there is nothing to score.
    """
    rs = list(records)
    parts: list[tuple[float, float]] = []
    avoidable = [r for r in rs if r["threat_expected"] and not r.get("unavoidable", False)]
    scores = [r["neuroncap_score"] for r in avoidable if r.get("neuroncap_score") is not None]
    if scores:
        parts.append((COMPOSITE_WEIGHTS[0], float(np.mean(scores)) / 5.0))
    benign = [r for r in rs if not r["threat_expected"]]
    if benign:
        fa = float(np.mean([bool(r["false_activation"]) for r in benign]))
        parts.append((COMPOSITE_WEIGHTS[1], 1.0 - fa))
    nuisance = [r["nuisance_braking"] for r in rs if r.get("nuisance_braking") is not None]
    if nuisance:
        parts.append((COMPOSITE_WEIGHTS[2], 1.0 - float(np.mean(nuisance))))
    if not parts:
        return None
    total = sum(w for w, _ in parts)
    return 100.0 * sum(w * v for w, v in parts) / total


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a proportion (95 % by default); (0, 1) when n = 0."""
    n = require_int("wilson_interval", "n", n, 0)
    k = require_int("wilson_interval", "successes", successes, 0, n)
    z = require_range("wilson_interval", "z", z, 0.0, 10.0, lo_open=True)
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: the bounds touch 0 / 1
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


#: Euro NCAP CCRs at 50 km/h: relative impact speed below 5/15/30/40 km/h scores
#: 1.0/0.75/0.5/0.25 (REFERENCES.md). Expressed as fractions of the relative test
#: speed (5/50 ... 40/50) so other test speeds scale the same way (our choice).
NCAP_BANDS: tuple[tuple[float, float], ...] = ((0.1, 1.0), (0.3, 0.75), (0.6, 0.5), (0.8, 0.25))


def scenario_kind(scenario: str) -> str | None:
    """ "CCRs", "CCRm" or "CCRb" when the scenario name starts with one, else None."""
    low = scenario.lower()
    for kind in ("CCRs", "CCRm", "CCRb"):
        if low.startswith(kind.lower()):
            return kind
    return None


def euroncap_points(
    kind: str,
    ego_speed_kph: float,
    impact_speed_kph: float,
    collided: bool,
    target_speed_kph: float = 0.0,
) -> float:
    """Euro NCAP-style points (0..1) for one run.

    Full avoidance scores 1. CCRb and CCRs at <= 20 km/h score only full
    avoidance. Otherwise the relative impact speed is banded by the fractions in
    ``NCAP_BANDS`` of the relative test speed (ego minus target speed): exactly
    the published CCRs 50 km/h bands, scaled to other speeds.
    """
    require_choice("euroncap_points", "kind", kind, ("CCRs", "CCRm", "CCRb"))
    ego = require_range("euroncap_points", "ego_speed_kph", ego_speed_kph, 0.0, 300.0)
    impact = require_range("euroncap_points", "impact_speed_kph", impact_speed_kph, 0.0, 300.0)
    target = require_range("euroncap_points", "target_speed_kph", target_speed_kph, 0.0, 300.0)
    if not collided:
        return 1.0
    if kind == "CCRb" or (kind == "CCRs" and ego <= 20.0):
        return 0.0
    relative = ego - target
    if relative <= 0.0:
        return 0.0
    for fraction, points in NCAP_BANDS:
        if impact < fraction * relative:
            return points
    return 0.0


def neuroncap_score(collided: bool, impact_speed_kph: float, reference_speed_kph: float) -> float:
    """NeuroNCAP: 5 without collision, else 4 * max(0, 1 - v_impact / v_reference)."""
    impact = require_range("neuroncap_score", "impact_speed_kph", impact_speed_kph, 0.0, 300.0)
    if not collided:
        return 5.0
    ref = require_range(
        "neuroncap_score", "reference_speed_kph", reference_speed_kph, 0.0, 300.0, lo_open=True
    )
    return 4.0 * max(0.0, 1.0 - impact / ref)
