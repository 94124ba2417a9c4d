"""The benchmark's lockstep batches change its speed, never a record."""

from __future__ import annotations

import pytest

from train.benchmark import batches, run_benchmark


def test_batched_episodes_give_the_episode_at_a_time_records():
    # Threat, no-threat and cut-out scenes, a deployable controller and the oracle,
    # two seeds: 12 episodes of different lengths in one lockstep batch.
    args = dict(suite="CCRs_30kph_100pct,CutOut_50kph,FA_parked_cars_80kph",
                controllers=["ttc", "oracle"], seeds=[0, 1], progress=False, n_workers=1)
    alone = run_benchmark(**args, episodes_per_batch=1)
    together = run_benchmark(**args, episodes_per_batch=16)
    assert len(alone) == 12
    assert len({r["steps"] for r in alone}) > 1  # the batch ran ragged
    assert together == alone


def test_batches_cover_the_jobs_in_order_and_spread_over_workers():
    jobs = list(range(50))
    split = batches(jobs, workers=2, size=16)
    assert [j for b in split for j in b] == jobs
    assert len(split) >= 8 and max(len(b) for b in split) <= 16
    assert batches(jobs, workers=1, size=1) == [[j] for j in jobs]
    with pytest.raises(ValueError, match="episodes_per_batch"):
        run_benchmark("CCRs_30kph_100pct", ["ttc"], seeds=1, episodes_per_batch=0)
