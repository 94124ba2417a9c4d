"""Tracks at near range, where a car's face is wider than the radar's field of view
(radar.ekf.face_view): the radar sees only the part of the face inside its +-10 deg, and
the tracker measures a track at that part's centroid."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controller.learned import LearnedController
from env.brake_env import RadarBrakeEnv
from env.scenarios import get_scenario
from radar import FmcwDbfRadar, KalmanTracker, Scene, Target
from radar.ekf import face_view, jacobian_face_into, measure_face_into
from radar.tracking import TrackerConfig

MODELS = Path(__file__).resolve().parents[1] / "train" / "models"
DT = 0.05
TAN10 = math.tan(math.radians(10.0))


@pytest.mark.parametrize(("x", "y", "c", "dcdx", "dcdy", "seen"), [
    (20.0, 0.3, 0.3, 0.0, 1.0, 1.8),                 # the whole face in view
    (2.0, 0.0, 0.0, 0.0, 0.0, 4.0 * TAN10),          # the face fills the view
    (2.5, 0.9, (2.5 * TAN10) / 2.0, TAN10 / 2.0, 0.5, 2.5 * TAN10),  # inner half seen
    (2.5, -0.9, -(2.5 * TAN10) / 2.0, -TAN10 / 2.0, 0.5, 2.5 * TAN10),
    (2.0, 2.0, 1.1, 0.0, 1.0, 0.0),                  # beyond the view: its nearest edge
])
def test_face_view_is_the_visible_part_of_the_face(x, y, c, dcdx, dcdy, seen):
    got = face_view(x, y, 0.9, TAN10)
    assert got[:4] == pytest.approx((c, dcdx, dcdy, seen), abs=1e-12)
    assert got[4] == (x != 20.0)


@pytest.mark.parametrize("state", [(2.5, 0.7, -2.0, 0.3), (2.5, -0.6, -2.0, -0.4),
                                   (6.0, 3.0, -8.0, 0.5), (2.0, 0.1, -1.0, 0.2)])
def test_the_clipped_measurement_jacobian_matches_finite_differences(state):
    s = np.array(state, dtype=float)

    def h(v: np.ndarray) -> np.ndarray:
        c = face_view(v[0], v[1], 0.9, TAN10)[0]
        return measure_face_into(v, c, np.empty(3))

    c, dcdx, dcdy, _, clipped = face_view(s[0], s[1], 0.9, TAN10)
    assert clipped
    jac = jacobian_face_into(s, c, dcdx, dcdy, np.empty((3, 4)))
    eps = 1e-6
    for k in range(4):
        d = np.zeros(4)
        d[k] = eps
        assert jac[:, k] == pytest.approx((h(s + d) - h(s - d)) / (2 * eps), abs=1e-6)


def _follow(y_m: float, seed: int) -> np.ndarray:
    """The FMCW-DBF radar and the tracker on a car ``y_m`` aside: closing at 5 m/s from
    14 m, then (from 5.9 m) the gap closing ever slower (3 m/s^2) down to 1.7 m, where it
    holds 1.5 s, as the student follows a braking lead (FMVSS 127, 100 km/h, 12 m,
    0.3 g). Returns (x, track y, track azimuth) per cycle inside 5 m, the car's track
    being the one nearest its range."""
    radar = FmcwDbfRadar()
    tracker = KalmanTracker(DT, TrackerConfig.for_radar(radar.measurement_noise()))
    rng = np.random.default_rng(seed)
    x, vx, out = 14.0, -5.0, []
    for _ in range(150):
        closing = x < 5.9 and vx < 0.0
        scene = Scene([Target(x=x, y=y_m, vx=vx, vy=0.0, rcs_dbsm=10.0, width_m=1.8)])
        tracks = tracker.update(radar.observe(scene, rng))
        if len(tracks) and x < 5.0:
            i = int(np.argmin(np.abs(tracks.range_m - math.hypot(x, y_m))))
            out.append((x, tracks.y[i], tracks.azimuth_rad[i]))
        ax = 3.0 if closing else 0.0
        x += vx * DT + 0.5 * ax * DT * DT
        vx = min(vx + ax * DT, 0.0) if x < 5.9 else vx
    return np.array(out)


@pytest.mark.parametrize("seed", range(2))
def test_a_car_followed_closely_dead_ahead_stays_dead_ahead(seed):
    """Inside 5.1 m a centred car's face fills the view, and the radar reports it at
    0.0 deg. Measured as the face's centre, with the extent term leaving the azimuth
    no weight (0.7 m / 1.7 m = 22 deg) and the range rate's lateral terms moving it,
    the track slid round its range circle to -1.3 rad (lateral -1.76 m), and the
    learned policy, seeing the lead out of its path, released and hit it (FMVSS 127,
    100 km/h, 12 m, 0.3 g, seed 0)."""
    out = _follow(0.0, seed)
    assert len(out) > 40 and out[:, 0].min() < 1.8  # tracked all the way in
    worst = np.degrees(np.max(np.abs(out[:, 2])))
    assert worst < 5.0, f"the track's bearing reached {worst:.1f} deg"
    assert np.max(np.abs(out[:, 1])) < 0.25


@pytest.mark.parametrize("y_m", [0.9, -0.9])
def test_a_half_overlap_car_at_near_range_keeps_its_side_and_offset(y_m):
    """A 50 % overlap car (centre 0.9 m aside) shows only its inner part inside ~10 m;
    the radar reports that part's bearing (0.05-0.25 m aside at 2-3 m). Measured as
    the face's centre everywhere, its track slid round its range circle to the other
    side (-0.5 m; +1.9 m at times), and measured by the azimuth alone inside 5 m it
    was pulled onto the visible part (0.1 m). Out to 6.4 m the point model still
    pulls it inwards (to 0.3-0.4 m); inside 5.1 m the face model holds it there, on
    the car's side, within 0.75 m of its centre."""
    out = _follow(y_m, 0)
    assert len(out) > 40 and out[:, 0].min() < 1.8
    err = out[:, 1] - y_m
    assert np.max(np.abs(err)) < 0.75, f"lateral error up to {np.max(np.abs(err)):.2f} m"
    assert np.min(out[:, 1] * np.sign(y_m)) > 0.15  # never on the other side


def test_the_student_following_a_braking_lead_keeps_it_dead_ahead():
    """The benchmark run that showed the drift (FMVSS 127, lead braking 0.3 g from 12 m
    at 100 km/h, seed 0): the shipped student follows the lead 1.6-2.0 m behind at
    15-19 m/s, and the radar reports it at 0.0 deg every cycle. The track's azimuth
    drifted to -1.3 rad at 2.5-1.7 m, the student read the lead as out of its path,
    released and hit it at 8.1 km/h. Now the near track stays within 5 deg and the
    run is clean."""
    sc = get_scenario("FMVSS127_braking_100kph_12m_0.3g")
    env = RadarBrakeEnv(scenario=sc, with_reward=False)
    ctrl = LearnedController.load(MODELS)
    obs, info = env.reset(seed=0)
    ctrl.reset(sc.capability)
    worst, closest, done = 0.0, math.inf, False
    while not done:
        obs, _, terminated, truncated, info = env.step(ctrl.act(obs))
        t = info["tracks"]
        near = np.asarray(t.range_m) < 5.0
        if near.any():
            worst = max(worst, float(np.max(np.abs(np.asarray(t.azimuth_rad)[near]))))
            closest = min(closest, float(np.min(np.asarray(t.range_m)[near])))
        done = terminated or truncated
    assert closest < 2.0  # the student did follow closely
    assert worst < math.radians(5.0), f"a near track's bearing reached {worst:.2f} rad"
    assert not info["collision"]
