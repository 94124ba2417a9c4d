"""Benchmark scoring: episode records from traces, rates and points, hand-computed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from train.scoring import (
    FALSE_ACTIVATION_DECEL_MPS2,
    RECORD_FIELDS,
    EpisodeTrace,
    compare_with_oracle,
    composite_score,
    episode_record,
    euroncap_points,
    max_jerk_mps3,
    neuroncap_score,
    scenario_kind,
    wilson_interval,
)


def _trace(**over):
    base = dict(
        time_s=[0.0, 0.1, 0.2, 0.3, 0.4],
        gap_m=[10.0, 7.0, 4.5, 2.5, 1.0],
        closing_speed_mps=[10.0, 8.0, 6.0, 4.0, 2.0],
        ttc_s=[1.0, 0.875, 0.75, 0.625, 0.5],
        ego_speed_mps=[20.0, 18.0, 16.0, 14.0, 12.0],
        decel_mps2=[0.0, 2.0, 6.0, 8.0, 8.0],
        brake_demand_mps2=[0.0, 0.3, 9.81, 9.81, 9.81],
        warning=[False, True, True, True, True],
    )
    base.update(over)
    return EpisodeTrace(**base)


def test_record_of_an_avoided_run_hand_computed():
    rec = episode_record(_trace(), "CCRs_50kph", "ttc", threat_expected=True)
    assert list(rec) == list(RECORD_FIELDS)
    assert rec["collided"] is False and rec["impact_speed_kph"] == 0.0
    assert rec["min_ttc_s"] == 0.5
    assert rec["min_gap_m"] == 1.0
    assert rec["warning_ttc_s"] == 0.875  # first warning at step 1
    assert rec["brake_onset_ttc_s"] == 0.75  # 0.3 m/s^2 is below the onset threshold
    assert rec["max_decel_mps2"] == 8.0
    assert rec["max_jerk_mps3"] == pytest.approx(40.0)  # (6 - 2) / 0.1
    assert rec["false_activation"] is False
    assert rec["brake_onset_time_s"] == pytest.approx(0.2)
    assert rec["stop_gap_m"] is None  # still moving at the end
    assert rec["speed_loss_kph"] == pytest.approx((20.0 - 12.0) * 3.6)
    assert rec["mean_decel_mps2"] == pytest.approx((2 + 6 + 8 + 8) / 4)
    # |jerk| over the moving braking steps: 20, 40, 20, 0 m/s^3.
    assert rec["mean_jerk_mps3"] == pytest.approx((20 + 40 + 20 + 0) / 4)
    assert rec["decel_1mps2_time_s"] == pytest.approx(0.1)
    assert rec["unavoidable"] is False
    assert rec["onset_vs_oracle_s"] is None and rec["nuisance_braking"] is None
    json.dumps(rec)  # a record is JSON as it stands


def test_stop_gap_is_the_gap_at_standstill():
    stopped = _trace(ego_speed_mps=[20.0, 15.0, 10.0, 5.0, 0.0])
    assert episode_record(stopped, "CCRs", "ttc", True)["stop_gap_m"] == 1.0
    assert episode_record(stopped, "CCRs", "ttc", True, collided=True)["stop_gap_m"] is None


def _rec(controller, seed, onset, first_1mps2, threat=True, scenario="CCRs_50kph_100pct"):
    return {"scenario": scenario, "controller": controller, "seed": seed,
            "threat_expected": threat, "brake_onset_time_s": onset,
            "decel_1mps2_time_s": first_1mps2, "onset_vs_oracle_s": None,
            "nuisance_braking": None}


def test_onset_vs_oracle_and_nuisance_braking_use_the_same_seed():
    records = [
        _rec("oracle", 0, 3.0, 3.1),
        _rec("oracle", 1, 2.0, 2.1),
        _rec("ttc", 0, 1.5, 1.9),  # 1.1 s before the oracle's onset: nuisance
        _rec("ttc", 1, 1.5, 1.5),  # 0.5 s before the seed-1 oracle: not
        _rec("late", 0, 3.5, 3.6),
        _rec("never", 0, None, None),
        _rec("ttc", 0, 1.0, 1.0, threat=False, scenario="FA_x"),
        _rec("oracle", 0, None, None, threat=False, scenario="FA_x"),
    ]
    compare_with_oracle(records)
    by = {(r["controller"], r["seed"], r["scenario"]): r for r in records}
    assert by[("ttc", 0, "CCRs_50kph_100pct")]["onset_vs_oracle_s"] == pytest.approx(-1.5)
    assert by[("ttc", 0, "CCRs_50kph_100pct")]["nuisance_braking"] is True
    assert by[("ttc", 1, "CCRs_50kph_100pct")]["onset_vs_oracle_s"] == pytest.approx(-0.5)
    assert by[("ttc", 1, "CCRs_50kph_100pct")]["nuisance_braking"] is False
    assert by[("late", 0, "CCRs_50kph_100pct")]["onset_vs_oracle_s"] == pytest.approx(0.5)
    assert by[("never", 0, "CCRs_50kph_100pct")]["nuisance_braking"] is False
    assert by[("never", 0, "CCRs_50kph_100pct")]["onset_vs_oracle_s"] is None
    assert by[("ttc", 0, "FA_x")]["nuisance_braking"] is None  # a no-threat scene: FA instead


def test_composite_score_hand_computed():
    def r(threat, score=None, fa=False, nuisance=None, unavoidable=False):
        return {"threat_expected": threat, "neuroncap_score": score, "false_activation": fa,
                "nuisance_braking": nuisance, "unavoidable": unavoidable}

    records = [
        r(True, 5.0, nuisance=False),
        r(True, 2.0, nuisance=True),
        r(True, 0.0, nuisance=False, unavoidable=True),  # left out of A
        r(False, fa=True),
        r(False),
    ]
    # A = (5 + 2) / 2 / 5 = 0.7, FA = 0.5, N = 1/3.
    expect = 100 * (0.6 * 0.7 + 0.25 * 0.5 + 0.15 * (2 / 3))
    assert composite_score(records) == pytest.approx(expect)
    assert composite_score([r(False)]) == pytest.approx(100.0)  # only the FA part
    assert composite_score([]) is None


def test_false_activation_is_peak_braking_without_a_coming_collision():
    assert episode_record(_trace(), "parked", "ttc", threat_expected=False)["false_activation"]
    gentle = _trace(decel_mps2=[0.0, 1.0, 2.0, 2.4, 2.4])
    assert not episode_record(gentle, "parked", "ttc", threat_expected=False)["false_activation"]
    # The threshold is exactly 0.25 g = 2.4525 m/s^2.
    assert FALSE_ACTIVATION_DECEL_MPS2 == pytest.approx(2.4525, abs=1e-12)
    below = _trace(decel_mps2=[0.0, 1.0, 2.0, 2.452, 2.452])
    assert not episode_record(below, "parked", "ttc", threat_expected=False)["false_activation"]
    at = _trace(decel_mps2=[0.0, 1.0, 2.0, 2.4525, 2.4525])
    assert episode_record(at, "parked", "ttc", threat_expected=False)["false_activation"]


def test_collision_from_the_trace_or_from_the_env():
    hit = dict(
        time_s=[0.0, 0.05, 0.1],
        gap_m=[5.0, 2.0, -0.5],
        closing_speed_mps=[6.0, 5.0, 4.0],
        ttc_s=[5 / 6, 0.4, 0.0],
        ego_speed_mps=[6.0, 5.0, 4.0],
        decel_mps2=[0.0, 0.0, 0.0],
        brake_demand_mps2=[0.0, 0.0, 0.0],
        warning=[False, False, False],
    )
    rec = episode_record(EpisodeTrace(**hit), "CCRs_20kph", "none", True)
    assert rec["collided"] is True
    assert rec["impact_speed_kph"] == pytest.approx(4.0 * 3.6)
    assert rec["min_gap_m"] == 0.0
    assert rec["warning_ttc_s"] is None and rec["brake_onset_ttc_s"] is None
    env = episode_record(EpisodeTrace(**hit), "x", "y", True, collided=True, impact_speed_kph=12.0)
    assert env["impact_speed_kph"] == 12.0
    no_lead = _trace(gap_m=[np.inf] * 5, ttc_s=[np.inf] * 5)
    rec = episode_record(no_lead, "empty", "ttc", False, extra={"seed": 3})
    assert rec["min_gap_m"] is None and rec["min_ttc_s"] is None and rec["seed"] == 3
    with pytest.raises(ValueError, match="override"):
        episode_record(no_lead, "empty", "ttc", False, extra={"collided": True})


def test_jerk_leaves_out_the_step_into_standstill():
    t = _trace(
        time_s=[0.0, 0.1, 0.2],
        gap_m=[3.0, 2.0, 1.9],
        closing_speed_mps=[2.0, 1.0, 0.0],
        ttc_s=[1.5, 2.0, np.inf],
        ego_speed_mps=[2.0, 1.0, 0.0],
        decel_mps2=[7.0, 8.0, 0.0],
        brake_demand_mps2=[9.81] * 3,
        warning=[True] * 3,
    )
    assert max_jerk_mps3(t) == pytest.approx(10.0)  # (8 - 7) / 0.1, not 80


def test_trace_validation_names_the_field():
    with pytest.raises(ValueError, match="decel_mps2"):
        _trace(decel_mps2=[0.0, 1.0])
    with pytest.raises(ValueError, match="ego_speed_mps"):
        _trace(ego_speed_mps=[1.0, np.nan, 1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="time_s"):
        _trace(time_s=[0.0, 0.1, 0.1, 0.3, 0.4])
    steps = [
        {name: getattr(_trace(), name)[i] for name in _trace().__dataclass_fields__}
        for i in range(5)
    ]
    assert len(EpisodeTrace.from_steps(steps)) == 5


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == 1.0
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)


@pytest.mark.parametrize(
    "impact, points", [(0.0, 1.0), (4.9, 1.0), (10.0, 0.75), (20.0, 0.5), (35.0, 0.25), (45.0, 0.0)]
)
def test_euroncap_points_ccrs_50_bands(impact, points):
    assert euroncap_points("CCRs", 50.0, impact, collided=impact > 0) == points


def test_euroncap_points_low_speed_braking_target_and_moving_target():
    assert euroncap_points("CCRs", 20.0, 3.0, collided=True) == 0.0
    assert euroncap_points("CCRs", 20.0, 0.0, collided=False) == 1.0
    assert euroncap_points("CCRb", 50.0, 2.0, collided=True) == 0.0
    # CCRm 50 vs 20 km/h: relative 30, bands at 3/9/18/24 km/h.
    assert euroncap_points("CCRm", 50.0, 2.0, True, target_speed_kph=20.0) == 1.0
    assert euroncap_points("CCRm", 50.0, 8.0, True, target_speed_kph=20.0) == 0.75
    assert euroncap_points("CCRm", 50.0, 20.0, True, target_speed_kph=20.0) == 0.25
    with pytest.raises(ValueError, match="kind"):
        euroncap_points("CCRx", 50.0, 0.0, False)
    assert scenario_kind("ccrm_50kph") == "CCRm" and scenario_kind("fmvss127_stopped") is None


def test_neuroncap_score():
    assert neuroncap_score(False, 0.0, 50.0) == 5.0
    assert neuroncap_score(True, 25.0, 50.0) == pytest.approx(2.0)
    assert neuroncap_score(True, 60.0, 50.0) == 0.0
