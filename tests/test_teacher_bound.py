"""The road-blind teacher as a bound (train/teacher_bound.py): what an onset rule that is
never told the road buys on snow and costs on a dry road, in the benchmark's own terms."""

from __future__ import annotations

import numpy as np
import pytest

from env import scenarios as sc
from train import teacher_bound as tb

SNOW, DRY = "CCRs_50kph_100pct_mu=0.3", "CCRs_50kph_100pct"


@pytest.fixture(scope="module")
def records():
    recs = tb.run(["onset0.5", "onset0.3"], [sc.get_scenario(SNOW), sc.get_scenario(DRY)])
    return {(r["controller"], r["scenario"]): r for r in recs}


def test_the_half_limit_onset_cannot_stop_on_snow(records):
    # The shipped student's teacher plans its onset with 4.9 m/s^2; snow gives 2.94.
    rec = records[("onset0.5", SNOW)]
    assert rec["collided"] and rec["impact_speed_kph"] > 10.0, rec


def test_an_onset_at_snows_limit_stops_in_the_window_on_snow(records):
    rec = records[("onset0.3", SNOW)]
    assert not rec["collided"], rec
    assert 0.5 <= rec["stop_gap_m"] <= 3.0, rec


def test_on_a_dry_road_the_snow_onset_is_earlier_and_gentler(records):
    early, late = records[("onset0.3", DRY)], records[("onset0.5", DRY)]
    assert not early["collided"] and not late["collided"]
    assert early["onset_vs_oracle_s"] < late["onset_vs_oracle_s"] - 0.5, (early, late)
    assert early["max_decel_mps2"] < late["max_decel_mps2"] - 1.0, (early, late)
    assert early["nuisance_braking"] and not late["nuisance_braking"]


def test_the_scenarios_are_snowy_runs_and_their_dry_twins():
    scenarios = tb.snow_and_dry_twins()
    snow = [s for s in scenarios if s.mu == 0.3]
    dry = {s.name for s in scenarios if s.mu == 1.0}
    assert len(snow) + len(dry) == len(scenarios) and len(snow) >= 40
    assert dry and dry <= {s.name.replace("_mu=0.3", "") for s in snow}


def test_bad_variant_and_deployable_act_fail_clearly():
    with pytest.raises(ValueError, match="variant"):
        tb.TeacherController("onset0.4")
    with pytest.raises(RuntimeError, match="act_with_truth"):
        tb.TeacherController().act(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match="variant"):
        tb.run(["nope"], [sc.get_scenario(DRY)])
