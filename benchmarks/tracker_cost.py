"""Tracker cost per update with 1, 5 and 20 tracks (the env steps it every cycle).

Targets spread in range and azimuth move at constant speed; detections are the
truth plus Gaussian noise at the tracker's measurement sigmas (the tracker's
input model; no radar in the loop, so this times the tracker alone). Tracks are
confirmed during a warm-up, then the mean wall time of ``update`` is measured.
"""

from __future__ import annotations

import time

import numpy as np

from radar.detections import Detections
from radar.tracking import KalmanTracker, TrackerConfig

DT = 0.05
#: The env's budget: 2,000 steps/s for radar + tracker + everything else.
STEP_BUDGET_US = 500.0


def _scenario(n_targets: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    pos = np.column_stack(
        [rng.uniform(70.0, 150.0, n_targets), rng.uniform(-8.0, 8.0, n_targets)]
    )
    vel = np.column_stack([rng.uniform(-15.0, 5.0, n_targets), rng.uniform(-1.0, 1.0, n_targets)])
    return pos, vel


def _detections(
    pos: np.ndarray, vel: np.ndarray, cfg: TrackerConfig, rng: np.random.Generator
) -> Detections:
    r = np.hypot(pos[:, 0], pos[:, 1])
    rr = (pos * vel).sum(axis=1) / r
    az = np.arctan2(pos[:, 1], pos[:, 0])
    n = r.size
    return Detections(
        r + cfg.range_sigma_m * rng.standard_normal(n),
        rr + cfg.range_rate_sigma_mps * rng.standard_normal(n),
        az + cfg.azimuth_sigma_rad * rng.standard_normal(n),
        np.full(n, 20.0),
    )


def time_updates(n_targets: int, n_updates: int, seed: int = 0) -> dict:
    """Mean microseconds per ``update`` with ``n_targets`` confirmed tracks.

    Runs blocks of 20 warm-up cycles (not timed) and 60 timed cycles, each
    block a fresh scene, so targets stay in front of the radar.
    """
    rng = np.random.default_rng(seed)
    cfg = TrackerConfig()
    tracker = KalmanTracker(DT, cfg)
    elapsed = 0.0
    timed = 0
    confirmed = []
    while timed < n_updates:
        tracker.reset()
        pos, vel = _scenario(n_targets, rng)
        frames = []
        for _ in range(80):
            frames.append(_detections(pos, vel, cfg, rng))
            pos = pos + DT * vel
        for dets in frames[:20]:
            tracker.update(dets)
        t0 = time.perf_counter()
        for dets in frames[20:]:
            tracks = tracker.update(dets)
        elapsed += time.perf_counter() - t0
        timed += 60
        confirmed.append(int(tracks.confirmed.sum()))
    us = elapsed / timed * 1e6
    return {
        "targets": n_targets,
        "confirmed_tracks": min(confirmed),
        "us_per_update": us,
        "us_per_track": us / n_targets,
        "budget_fraction": us / STEP_BUDGET_US,
    }


def run(quick: bool = False) -> dict:
    """Time the tracker with 1, 5 and 20 tracks; print a table; return the figures."""
    n_updates = 400 if quick else 4000
    rows = [time_updates(n, n_updates) for n in (1, 5, 20)]
    print("tracker cost per update (KalmanTracker, dt = 50 ms)")
    print(" targets  confirmed  us/update  us/track  share of 500 us step")
    for r in rows:
        print(
            f"{r['targets']:8d} {r['confirmed_tracks']:10d} {r['us_per_update']:10.1f} "
            f"{r['us_per_track']:9.1f} {r['budget_fraction']:10.1%}"
        )
    return {"tracker_cost": rows, "n_updates": n_updates}


if __name__ == "__main__":
    run()
