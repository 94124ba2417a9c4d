"""The CW radars' and the tracker's speed work changes no number beyond rounding.

``tests/data/cw_speed_reference.npz`` holds what the multi-frequency CW and
dual-antenna radars and the tracker gave before their compiled rewrite (main
edd0656): batches of three scenes (two wide cars and two posts; three cars and
a pedestrian; a same-speed pair) and 120-cycle sequences (a closing lead, a
parked pair, a post) through each radar and a ``KalmanTracker`` tuned for it,
for the MFCW radar with 2, 3 and 5 carriers and in adaptive mode, and the
dual-antenna radar with the FFT and the counter phase detector and with four
range carriers; plus the tracker alone on 20 noisy targets. Counts, ids, flags
and every integer must be equal; floats equal to 1e-9 relative (a compiled
kernel may sum in another order). A change meant to alter detections or
tracks (a radar fix) re-records the file:

    PYTHONPATH=$PWD .venv/bin/python tests/test_cw_speed_equivalence.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radar.detections import Detections
from radar.dual2f import DualAntennaConfig, DualAntennaRadar
from radar.mfcw import MfcwConfig, MfcwRadar
from radar.scene import Scene, Target
from radar.tracking import KalmanTracker, TrackerConfig

REFERENCE = Path(__file__).parent / "data" / "cw_speed_reference.npz"
_DET_FIELDS = ("range_m", "range_rate_mps", "azimuth_rad", "snr_db")
_TRACK_FIELDS = ("id", "x", "y", "vx", "vy", "age", "hits", "misses", "confirmed",
                 "has_azimuth", "covariance", "height_m", "overhead_evidence")
RTOL = 1e-9
ATOL = 1e-9
DT = 0.05
CYCLES = 120


def _radars() -> dict:
    return {
        "mfcw3": lambda: MfcwRadar(MfcwConfig()),
        "mfcw2": lambda: MfcwRadar(MfcwConfig(n_frequencies=2)),
        "mfcw5": lambda: MfcwRadar(MfcwConfig(n_frequencies=5)),
        "mfcw_adaptive": lambda: MfcwRadar(MfcwConfig(mode="adaptive")),
        "dual2f": lambda: DualAntennaRadar(DualAntennaConfig()),
        "dual2f_counter": lambda: DualAntennaRadar(DualAntennaConfig(phase_detector="counter")),
        "dual2f_m4": lambda: DualAntennaRadar(DualAntennaConfig(n_range_frequencies=4,
                                                                   dwell_s=1.1e-6)),
    }


def _scenes() -> list[Scene]:
    cars = [Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8),
            Target(x=25.0, y=3.5, vx=-2.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)]
    posts = [Target(x=x, y=-4.0, vx=-20.0, vy=0.0, rcs_dbsm=-10.0) for x in (25.0, 55.0)]
    traffic = [Target(35.0, 0.3, -8.0, 0.0, 10.0, width_m=1.8),
               Target(60.0, -3.2, 4.0, 0.0, 10.0, width_m=1.8),
               Target(22.0, 3.0, -14.0, 0.0, 10.0, width_m=1.8),
               Target(15.0, -1.5, -2.0, 0.0, -5.0)]
    pair = [Target(30.0, 0.5, -6.0, 0.0, 10.0), Target(44.0, -0.8, -6.0, 0.0, 8.0)]
    return [Scene(cars + posts), Scene(traffic), Scene(pair)]


def _sequence_scene(k: int) -> Scene:
    """Cycle k: a lead closing from 60 m, a parked pair at 50 m +-3 m, a post."""
    t = k * DT
    return Scene([
        Target(60.0 - 7.0 * t, 0.2, -7.0, 0.0, 10.0, width_m=1.8),
        Target(50.0 - 12.0 * t, 3.0, -12.0, 0.0, 10.0, width_m=1.8),
        Target(50.0 - 12.0 * t, -3.0, -12.0, 0.0, 9.0, width_m=1.8),
        Target(30.0 - 12.0 * t, -4.5, -12.0, 0.0, -10.0),
    ])


def _flat_detections(dets: list[Detections]) -> dict[str, np.ndarray]:
    out = {f: np.concatenate([getattr(d, f) for d in dets]) for f in _DET_FIELDS}
    out["count"] = np.array([len(d) for d in dets])
    for key in sorted({k for d in dets for k in d.extras}):
        out[f"extra_{key}"] = np.concatenate([d.extras[key] for d in dets])
    return out


def _radar_outputs(name: str) -> dict[str, np.ndarray]:
    radar = _radars()[name]()
    out = {}
    batch = radar.observe_batch(_scenes() * 8, np.random.default_rng(7))
    for key, arr in _flat_detections(batch).items():
        out[f"{name}/batch/{key}"] = arr
    radar.reset()
    tracker = KalmanTracker(DT, TrackerConfig.for_radar(radar.measurement_noise()))
    rng = np.random.default_rng(11)
    dets, tracks = [], {f: [] for f in _TRACK_FIELDS}
    for k in range(CYCLES):
        d = radar.observe(_sequence_scene(k), rng)
        t = tracker.update(d)
        dets.append(d)
        for f in _TRACK_FIELDS:
            tracks[f].append(getattr(t, f))
    for key, arr in _flat_detections(dets).items():
        out[f"{name}/sequence/det/{key}"] = arr
    out[f"{name}/sequence/track/count"] = np.array([len(c) for c in tracks["id"]])
    for f, cols in tracks.items():
        out[f"{name}/sequence/track/{f}"] = np.concatenate(cols)
    return out


def _tracker_outputs() -> dict[str, np.ndarray]:
    """20 targets spread in range and azimuth, noisy detections (some without angle)."""
    rng = np.random.default_rng(3)
    cfg = TrackerConfig()
    tracker = KalmanTracker(DT, cfg)
    pos = np.column_stack([rng.uniform(70.0, 150.0, 20), rng.uniform(-8.0, 8.0, 20)])
    vel = np.column_stack([rng.uniform(-6.0, 5.0, 20), rng.uniform(-1.0, 1.0, 20)])
    tracks = {f: [] for f in _TRACK_FIELDS}
    for k in range(200):
        seen = rng.random(20) < 0.9
        p, v = pos[seen], vel[seen]
        r = np.hypot(p[:, 0], p[:, 1])
        az = np.arctan2(p[:, 1], p[:, 0]) + cfg.azimuth_sigma_rad * rng.standard_normal(r.size)
        if k % 7 == 3:
            az[: az.size // 3] = np.nan
        d = Detections(r + cfg.range_sigma_m * rng.standard_normal(r.size),
                       (p * v).sum(axis=1) / r
                       + cfg.range_rate_sigma_mps * rng.standard_normal(r.size),
                       az, rng.uniform(5.0, 30.0, r.size))
        t = tracker.update(d)
        for f in _TRACK_FIELDS:
            tracks[f].append(getattr(t, f))
        pos = pos + DT * vel
    out = {"tracker/track/count": np.array([len(c) for c in tracks["id"]])}
    for f, cols in tracks.items():
        out[f"tracker/track/{f}"] = np.concatenate(cols)
    return out


def _assert_close(got: dict[str, np.ndarray], prefix: str) -> None:
    ref = np.load(REFERENCE)
    keys = sorted(k for k in ref.files if k.startswith(prefix + "/"))
    assert keys and sorted(got) == keys
    for key in keys:
        a, b = got[key], ref[key]
        assert a.shape == b.shape and a.dtype == b.dtype, key
        if np.issubdtype(b.dtype, np.floating):
            np.testing.assert_allclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True, err_msg=key)
        else:
            np.testing.assert_array_equal(a, b, err_msg=key)


@pytest.mark.parametrize("name", list(_radars()))
def test_cw_radar_and_its_tracks_match_the_recorded_reference(name):
    got = _radar_outputs(name)
    assert got[f"{name}/sequence/track/count"].sum() > 0  # the sequence was tracked
    _assert_close(got, name)


def test_tracker_alone_matches_the_recorded_reference():
    got = _tracker_outputs()
    assert got["tracker/track/confirmed"].sum() > 1000
    _assert_close(got, "tracker")


def record() -> dict[str, np.ndarray]:
    out = _tracker_outputs()
    for name in _radars():
        out.update(_radar_outputs(name))
    return out


if __name__ == "__main__":
    np.savez_compressed(REFERENCE, **record())
    print(f"wrote {REFERENCE}")
