"""The shipped policy (train/models) on a handful of benchmark scenarios: the README's
figures at small scale. Each case asserts only what the shipped policy achieves."""

from __future__ import annotations

import json

import pytest

from train.benchmark import DEFAULT_MODEL_DIR, run_benchmark

#: Threat runs it avoids, stopping (or slowing to the lead's speed) without full braking.
AVOIDS = ("CCRs_50kph_100pct", "CCRm_60kph")
#: No-threat scenes it drives through without a false activation.
DRIVES_THROUGH = ("FA_adjacent_stopped_80kph", "FA_abreast_60kph")


@pytest.fixture(scope="module")
def records():
    return run_benchmark(list(AVOIDS + DRIVES_THROUGH), ["learned", "oracle"], seeds=1,
                         n_workers=1, progress=False)


def test_the_shipped_policy_is_the_plain_weights_format():
    meta = json.loads((DEFAULT_MODEL_DIR / "metadata.json").read_text())
    assert meta["format"] == "radarbrake-policy/1" and "command" in meta
    assert meta["command"].startswith("radarbrake train --algo dagger")
    assert not set(meta["held_out_families"]) & set(meta["training_distribution"]["families"])


def by_scenario(records):
    return {r["scenario"]: r for r in records if r["controller"] == "learned"}


@pytest.mark.parametrize("name", AVOIDS)
def test_avoids_the_collision_braking_less_than_fully(records, name):
    rec = by_scenario(records)[name]
    assert not rec["collided"], rec
    assert rec["brake_onset_ttc_s"] is not None
    assert rec["max_decel_mps2"] < 8.0, rec  # the oracle brakes at 9.8 m/s^2
    assert rec["onset_vs_oracle_s"] > -1.5, rec  # the previous student: -1.8 s on CCRs 50


def test_stops_in_the_success_window_behind_the_stopped_car(records):
    rec = by_scenario(records)["CCRs_50kph_100pct"]
    assert 0.5 <= rec["stop_gap_m"] <= 3.0, rec  # the previous student stopped 24 m short


@pytest.mark.parametrize("name", DRIVES_THROUGH)
def test_no_false_activation(records, name):
    rec = by_scenario(records)[name]
    assert not rec["collided"] and not rec["false_activation"], rec
