"""The speed work changes no number: detections, tracks and episodes equal a recorded reference.

``tests/data/speed_reference.npz`` holds what the radar, the tracker and the env
gave before the compiled gates and fusions of issue 8 (main 301c6cf): FMCW-DBF
batches of the benchmark scenes (wide cars, which send groups through the
two-echo split and the two-beat fit) and whole RadarBrake-v0 episodes (every
step's detections, all track columns, observation and reward) under actions
that brake early and late (the reward's rollout runs). A change meant only to
be faster must reproduce them bit for bit. A change that is meant to alter
detections or episodes (a radar fix) re-records the file:

    PYTHONPATH=$PWD .venv/bin/python tests/test_speed_equivalence.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from env.brake_env import RadarBrakeEnv
from radar.registry import make_radar
from radar.scene import Scene, Target

REFERENCE = Path(__file__).parent / "data" / "speed_reference.npz"
_DET_FIELDS = ("range_m", "range_rate_mps", "azimuth_rad", "snr_db")
_TRACK_FIELDS = ("id", "x", "y", "vx", "vy", "age", "hits", "misses", "confirmed",
                 "has_azimuth", "covariance")
#: (scenario, seed) of the recorded episodes.
EPISODES = (("random", 0), ("random", 3), ("random", 11), ("CCRm_70kph", 1),
            ("FA_abreast_40kph", 2))
EPISODE_STEPS = 160


def _scenes() -> dict[str, list[Scene]]:
    cars = [Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8),
            Target(x=25.0, y=3.5, vx=-2.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)]
    posts = [Target(x=x, y=-4.0, vx=-20.0, vy=0.0, rcs_dbsm=-10.0) for x in (25.0, 55.0)]
    wide = [Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8),
            Target(x=20.0, y=-3.0, vx=-20.0, vy=0.0, rcs_dbsm=0.0),
            Target(x=60.0, y=3.5, vx=2.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)]
    abreast = [Target(x=30.0 + 0.4 * i, y=1.0 * (i - 1), vx=-8.0 + 0.3 * i, vy=0.0,
                      rcs_dbsm=10.0 - 3 * i, width_m=1.8, depth_m=4.5) for i in range(3)]
    return {"env": [Scene(cars + posts)] * 64, "wide": [Scene(wide)] * 16,
            "abreast": [Scene(abreast)] * 16}


def _flat_detections(dets: list) -> dict[str, np.ndarray]:
    out = {f: np.concatenate([getattr(d, f) for d in dets]) for f in _DET_FIELDS}
    out["count"] = np.array([len(d) for d in dets])
    return out


def _radar_frames() -> dict[str, np.ndarray]:
    rdr = make_radar("fmcw_dbf")
    out = {}
    for name, scenes in _scenes().items():
        dets = rdr.observe_batch(scenes, np.random.default_rng(7))
        for key, arr in _flat_detections(dets).items():
            out[f"frames/{name}/{key}"] = arr
    return out


def _episode(scenario: str, seed: int) -> dict[str, np.ndarray]:
    env = RadarBrakeEnv(scenario=scenario)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    dets, tracks, obs, rew, done = [], {f: [] for f in _TRACK_FIELDS}, [], [], []
    for k in range(EPISODE_STEPS):
        # Runs of no brake and of partial or full brake: early braking is judged.
        a = -1.0 if (k // 12) % 3 == 0 else rng.uniform(0.1, 1.0)
        o, r, term, trunc, _ = env.step(np.array([a], np.float32))
        d, t = env._last
        dets.append(d)
        for f in _TRACK_FIELDS:
            tracks[f].append(getattr(t, f))
        obs.append(o)
        rew.append(r)
        done.append(term or trunc)
        if term or trunc:
            env.reset()
    out = {f"det/{k}": v for k, v in _flat_detections(dets).items()}
    out["track/count"] = np.array([len(c) for c in tracks["id"]])
    for f, cols in tracks.items():
        out[f"track/{f}"] = np.concatenate(cols)
    out["obs"], out["reward"], out["done"] = np.stack(obs), np.array(rew), np.array(done)
    return out


def _episodes() -> dict[str, np.ndarray]:
    out = {}
    for scenario, seed in EPISODES:
        for key, arr in _episode(scenario, seed).items():
            out[f"episode/{scenario}/{seed}/{key}"] = arr
    return out


def _assert_equal(got: dict[str, np.ndarray], prefix: str) -> None:
    ref = np.load(REFERENCE)
    keys = sorted(k for k in ref.files if k.startswith(prefix))
    assert keys and sorted(got) == keys
    for key in keys:
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)


def test_fmcw_frames_equal_the_recorded_detections_bit_for_bit():
    _assert_equal(_radar_frames(), "frames/")


def test_episodes_equal_the_recorded_ones_bit_for_bit():
    got = _episodes()
    assert sum(int(got[k].sum()) for k in got if k.endswith("/done")) > 0  # resets ran
    _assert_equal(got, "episode/")


if __name__ == "__main__":
    np.savez_compressed(REFERENCE, **_radar_frames(), **_episodes())
    print(f"wrote {REFERENCE}")
