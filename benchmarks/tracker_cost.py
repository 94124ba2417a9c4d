"""Tracker cost per update with 1, 5 and 20 tracks (the env steps it every 50 ms cycle).

Target (issue 8): an update with 20 tracks in at most 30 us.

Targets spread in range and azimuth move at constant speed; detections are the
truth plus Gaussian noise at the tracker's measurement sigmas (the tracker's
input model: no radar in the loop, so this times the tracker alone). Each
block is a fresh scene: 20 warm-up cycles confirm the tracks (not timed), then
60 cycles are timed in CPU time of this process (``time.process_time``: the
tracker is single-threaded, and on a shared machine wall time also counts
other processes' turns). The best block is the figure least disturbed by other
processes; the median is shown too. For reference, the
same predict + update with one filterpy ``ExtendedKalmanFilter`` object per
track is timed (what a straightforward filterpy tracker would spend on
filtering alone).
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter

from radar.detections import Detections
from radar.ekf import measure, measurement_jacobian
from radar.tracking import KalmanTracker, TrackerConfig

DT = 0.05
#: The env's per-step budget at 2,500 steps/s: radar + tracker + everything else.
STEP_BUDGET_US = 400.0
#: Issue 8's target for an update with 20 tracks, us.
TARGET_20_TRACKS_US = 30.0
WARMUP, TIMED = 20, 60


def _scenario(n_targets: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    pos = np.column_stack([rng.uniform(70.0, 150.0, n_targets), rng.uniform(-8.0, 8.0, n_targets)])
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


def time_updates(n_targets: int, n_blocks: int, seed: int = 0) -> dict:
    """Microseconds per ``update`` with ``n_targets`` confirmed tracks (best and median block)."""
    rng = np.random.default_rng(seed)
    cfg = TrackerConfig()
    tracker = KalmanTracker(DT, cfg)
    per_block = []
    confirmed = []
    for _ in range(n_blocks):
        tracker.reset()
        pos, vel = _scenario(n_targets, rng)
        frames = []
        for _ in range(WARMUP + TIMED):
            frames.append(_detections(pos, vel, cfg, rng))
            pos = pos + DT * vel
        for dets in frames[:WARMUP]:
            tracker.update(dets)
        t0 = time.process_time()
        for dets in frames[WARMUP:]:
            tracks = tracker.update(dets)
        per_block.append((time.process_time() - t0) / TIMED * 1e6)
        confirmed.append(int(tracks.confirmed.sum()))
    best = min(per_block)
    return {
        "targets": n_targets,
        "confirmed_tracks": min(confirmed),
        "us_per_update": best,
        "us_per_update_median": statistics.median(per_block),
        "us_per_track": best / n_targets,
        "budget_fraction": best / STEP_BUDGET_US,
    }


def filterpy_ekf_us_per_track(n_updates: int) -> float:
    """Predict + update of one filterpy ExtendedKalmanFilter object, us (best of 5)."""
    ekf = ExtendedKalmanFilter(dim_x=4, dim_z=3)
    ekf.F = np.array([[1, 0, DT, 0], [0, 1, 0, DT], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    ekf.Q = Q_discrete_white_noise(dim=2, dt=DT, var=0.25, block_size=2, order_by_dim=False)
    ekf.R = np.diag([0.01, 0.01, 0.0026**2])
    ekf.x = np.array([[60.0], [1.0], [-8.0], [0.0]])

    best = math.inf
    for _ in range(5):
        ekf.x = np.array([[60.0], [1.0], [-8.0], [0.0]])
        ekf.P = np.eye(4)
        t0 = time.process_time()
        for _ in range(n_updates):
            ekf.predict()
            ekf.update(measure(ekf.x), measurement_jacobian, measure)
        best = min(best, (time.process_time() - t0) / n_updates * 1e6)
    return best


def run(quick: bool = False) -> dict:
    """Time the tracker with 1, 5 and 20 tracks; print a table; return the figures."""
    n_blocks = 5 if quick else 40
    rows = [time_updates(n, n_blocks) for n in (1, 5, 20)]
    fp = filterpy_ekf_us_per_track(200 if quick else 2000)
    print("tracker cost per update (KalmanTracker, dt = 50 ms; best of", n_blocks, "blocks)")
    print(" targets  confirmed  us/update  (median)  us/track  share of a 400 us env step")
    for r in rows:
        print(
            f"{r['targets']:8d} {r['confirmed_tracks']:10d} {r['us_per_update']:10.1f} "
            f"{r['us_per_update_median']:9.1f} {r['us_per_track']:9.1f} "
            f"{r['budget_fraction']:10.1%}"
        )
    twenty = rows[-1]["us_per_update"]
    print(f"20 tracks: {twenty:.1f} us per update, {twenty / TARGET_20_TRACKS_US:.2f} x the "
          f"{TARGET_20_TRACKS_US:.0f} us target")
    print(f"reference: filterpy ExtendedKalmanFilter predict+update alone: {fp:.1f} us per track")
    return {"tracker_cost": rows, "filterpy_ekf_us_per_track": fp, "blocks": n_blocks,
            "twenty_tracks_vs_target": twenty / TARGET_20_TRACKS_US}


if __name__ == "__main__":
    run()
