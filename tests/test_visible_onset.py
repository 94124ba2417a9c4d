"""ComfortTeacher's early onset on what the radar shows (``early_onset_fraction``): early
for stopped and slower objects, where snow needs it, but never on a braking lead's scripted
future, which the exact rollout knows and no radar shows before the lead brakes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from env import scenarios as sc
from train.distill import ComfortTeacher, DistillConfig, collect_episode, load_distill_config

CONFIGS = Path(__file__).resolve().parents[1] / "train" / "configs"


def onset_cycle(name: str, **kwargs) -> tuple[int | None, bool]:
    ep = collect_episode(sc.get_scenario(name), 0, ComfortTeacher(**kwargs), None, 1.0,
                         np.random.default_rng(0))
    braking = np.flatnonzero(ep["label"] > -1.0)
    return (int(braking[0]) if braking.size else None), ep["collision"]


def test_a_braking_lead_gets_the_half_limit_onset_not_the_scripted_future():
    name = "FMVSS127_braking_80kph_12m_0.3g"
    half, _ = onset_cycle(name, onset_fraction=0.5)
    exact_early, _ = onset_cycle(name, onset_fraction=0.3)
    visible, hit = onset_cycle(name, onset_fraction=0.5, early_onset_fraction=0.3)
    assert exact_early < half - 10  # the exact rollout brakes before the lead's braking shows
    assert visible == half and not hit


def test_a_stopped_car_on_snow_gets_the_early_onset_and_is_avoided():
    name = "CCRs_50kph_100pct_mu=0.3"
    half, half_hit = onset_cycle(name, onset_fraction=0.5)
    visible, hit = onset_cycle(name, onset_fraction=0.5, early_onset_fraction=0.3)
    assert half_hit and not hit
    assert visible < half - 10


def test_the_early_onset_fraction_is_validated():
    with pytest.raises(ValueError, match="early_onset_fraction"):
        ComfortTeacher(early_onset_fraction=1.5)
    with pytest.raises(ValueError, match="teacher_early_onset_fraction"):
        load_distill_config(teacher_early_onset_fraction=-0.1)


def test_the_candidate_configs_load_with_their_onsets():
    visible = load_distill_config(CONFIGS / "dagger_visible.yaml")
    early = load_distill_config(CONFIGS / "dagger_early.yaml")
    shipped = load_distill_config(CONFIGS / "dagger.yaml")
    assert (visible.teacher_onset_fraction, visible.teacher_early_onset_fraction) == (0.5, 0.3)
    assert (early.teacher_onset_fraction, early.teacher_early_onset_fraction) == (0.3, 0.0)
    assert (shipped.teacher_onset_fraction, shipped.teacher_early_onset_fraction) == (0.5, 0.0)
    # Everything else as the shipped student's config, but the parallel collection.
    skip = {"teacher_onset_fraction", "teacher_early_onset_fraction", "episode_seeds",
            "collect_workers"}
    for cfg in (visible, early):
        for name in DistillConfig.__dataclass_fields__:
            if name not in skip:
                assert getattr(cfg, name) == getattr(shipped, name), name
