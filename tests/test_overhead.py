"""The overhead / drivable flag: a track's height from its echo level against range.

The tracker (radar/elevation_evidence.py) flags a structure above the road
from the fall of its range-normalised level along the radar's elevation beam;
the observation (env/observation.py) then leaves a stationary flagged track
out of its slots, so no controller brakes for it. A stopped car must never be
flagged: that is tested on many seeded radar episodes.

Braking ranges the flag must beat (60 km/h, default car): the patent rule
brakes at R <= v^2 / (2 alpha) + v L + margin = 16.7^2 / 9.8 + 16.7 x 0.4 + 2
= 37 m; the tests ask the gantry to be flagged by 40 m.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import env  # noqa: F401  (registers RadarBrake-v0)
from env.observation import FIELD, decode, drivable_overhead, tracks_to_observation
from env.scenarios import get_scenario
from env.traffic import Agent, Stationary
from radar import KalmanTracker, TrackerConfig, Tracks
from radar import elevation_evidence as elev
from radar.detections import Detections
from radar.faults import fault_preset
from radar.fmcw import FmcwDbfConfig, FmcwDbfRadar
from radar.fmcw_synthesis import elevation_gain
from train.scoring import FALSE_ACTIVATION_DECEL_MPS2

GANTRY_Z_M = 5.5
#: The patent rule's braking range for a stationary object at 60 km/h (module docstring).
RULE_BRAKE_RANGE_60KPH_M = 37.0


# --------------------------------------------------------------- the model


def test_the_evidence_uses_the_radars_own_elevation_pattern():
    cfg, radar = TrackerConfig(), FmcwDbfConfig()
    assert (cfg.elevation_beamwidth_deg, cfg.elevation_sidelobe_db, cfg.mount_height_m) == (
        radar.elevation_beamwidth_deg, radar.elevation_sidelobe_db, radar.mount_height_m)
    par = cfg.evidence_parameters()
    for dz, r in ((5.0, 100.0), (5.0, 60.0), (5.0, 20.0), (-0.5, 10.0), (0.0, 50.0)):
        one_way = elevation_gain(np.array([math.asin(abs(dz) / r)]), radar.elevation_beamwidth_deg,
                                 radar.elevation_sidelobe_db)[0]
        got = elev.two_way_gain_db(dz, r, par[elev.P_HALF], par[elev.P_FLOOR])
        assert got == pytest.approx(20.0 * math.log10(one_way), abs=1e-9)


@pytest.mark.parametrize("field, value", [
    ("elevation_beamwidth_deg", 0.0), ("mount_height_m", -1.0), ("level_sigma_db", 0.0),
    ("overhead_min_height_m", 2.0), ("overhead_min_samples", 1), ("level_jump_db", 0.0),
    ("overhead_max_coast_misses", 3),
])
def test_bad_evidence_settings_are_named(field, value):
    with pytest.raises(ValueError, match=field):
        TrackerConfig(**{field: value})


def _track_levels(levels, *, ranges=None, speed=16.7, dt=0.05):
    """Feed one stationary object's detections (range-normalised ``levels`` in dB)
    to a tracker; return the per-cycle (range, overhead, evidence) of its track."""
    tracker = KalmanTracker(dt)
    out = []
    r = 110.0 if ranges is None else ranges[0]
    for k, level in enumerate(levels):
        rk = r - speed * dt * k if ranges is None else ranges[k]
        snr = level - 40.0 * math.log10(rk)
        tracks = tracker.update(Detections([rk], [-speed], [0.0], [snr]))
        (i,) = np.flatnonzero(np.abs(tracks.range_m - rk) < 2.0)
        out.append((rk, bool(tracks.overhead[i]), float(tracks.overhead_evidence[i]),
                    float(tracks.height_m[i])))
    return out


def _model_levels(z_m, n, rng, sigma=3.0, speed=16.7, dt=0.05, start=110.0):
    par = TrackerConfig().evidence_parameters()
    ranges = start - speed * dt * np.arange(n)
    gain = [elev.two_way_gain_db(z_m - 0.5, r, par[elev.P_HALF], par[elev.P_FLOOR])
            for r in ranges]
    return 110.0 + np.array(gain) + rng.normal(0.0, sigma, n), ranges


def test_a_level_falling_along_the_beam_is_flagged_overhead_with_its_height():
    rng = np.random.default_rng(1)
    levels, ranges = _model_levels(GANTRY_Z_M, 110, rng)
    rows = _track_levels(levels, ranges=ranges)
    first = next(r for r, flag, _, _ in rows if flag)
    assert first >= 45.0
    assert rows[-1][1] and rows[-1][3] == pytest.approx(GANTRY_Z_M, abs=1.0)


@pytest.mark.parametrize("seed", range(5))
def test_flat_fades_jumps_and_censoring_are_never_overhead(seed):
    rng = np.random.default_rng(seed)
    n = 120
    flat = 95.0 + rng.normal(0.0, 4.0, n)  # a car on the beam axis, fluctuating
    faded = flat.copy()
    faded[rng.choice(n, 12, replace=False)] -= 25.0  # deep fades and noise bursts
    revealed = flat.copy()
    revealed[: n // 2] -= 15.0  # partly shadowed, then revealed (a cut-out)
    shadowed = flat.copy()
    shadowed[n // 2:] -= 8.0  # a car partly shadowed from mid-way
    censored = flat + np.linspace(5.0, 0.0, n).clip(0.0)  # only peaks seen far away
    for levels in (flat, faded, revealed, shadowed, censored):
        rows = _track_levels(levels)
        assert not any(flag for _, flag, _, _ in rows)


def test_a_car_arriving_under_a_flagged_structure_restarts_the_evidence():
    rng = np.random.default_rng(3)
    levels, ranges = _model_levels(GANTRY_Z_M, 100, rng)
    rows = _track_levels(levels, ranges=ranges)
    assert rows[-1][1]
    car = np.r_[levels, 96.0 + rng.normal(0.0, 3.0, 3)]  # a car's level at the same place
    rows = _track_levels(car, ranges=np.r_[ranges, ranges[-1] - 0.8 * np.arange(1, 4)])
    assert not rows[-1][1]


# ----------------------------------------------------------- the observation


def _tracks(rate, overhead):
    n = len(rate)
    f = np.zeros(n)
    return Tracks(
        id=np.arange(n), x=np.full(n, 30.0), y=f, vx=np.array(rate, float), vy=f,
        range_m=np.full(n, 30.0), range_rate_mps=np.array(rate, float), azimuth_rad=f,
        dtheta_dr=f, age=np.ones(n, int), hits=np.ones(n, int), misses=np.zeros(n, int),
        confirmed=np.ones(n, bool), has_azimuth=np.ones(n, bool), covariance=np.zeros((n, 4, 4)),
        height_m=np.full(n, 5.5), overhead_evidence=np.full(n, 50.0),
        overhead=np.array(overhead, bool))


def test_only_a_stationary_overhead_track_leaves_the_observation():
    v = 20.0
    slant = -v * math.sqrt(1.0 - (5.5 / 30.0) ** 2)  # a gantry's slant range rate at 30 m
    tracks = _tracks([-v, slant, -v + 5.0, -v], [True, True, True, False])
    assert list(drivable_overhead(tracks, v)) == [True, True, False, False]
    obs = decode(tracks_to_observation(tracks, v, 0.0, k=4)).tracks
    assert obs["present"].tolist() == [1.0, 1.0, 0.0, 0.0]
    assert sorted(obs["range_rate"][:2]) == pytest.approx([-v, -v + 5.0])
    assert FIELD["present"] == 0  # the layout is unchanged


# --------------------------------------------------------------- radar episodes


def _episode(scenario, seed, faults=None, tracker_config=None):
    """No braking; per cycle the confirmed in-lane tracks' (range, overhead)."""
    kw = {} if faults is None else {"radar_faults": fault_preset(faults)}
    e = gym.make("env:RadarBrake-v0", scenario=scenario, with_reward=False,
                 tracker_config=tracker_config, **kw).unwrapped
    e.reset(seed=seed)
    rows, done = [], False
    while not done:
        _, _, term, trunc, info = e.step(np.array([-1.0], np.float32))
        done = term or trunc
        t = info["tracks"]
        keep = t.confirmed & (np.abs(t.y) < 2.5)
        rows.append(list(zip(t.range_m[keep].tolist(), t.overhead[keep].tolist(), strict=True)))
    return rows


@pytest.mark.parametrize("seed", range(3))
def test_the_gantry_is_flagged_before_the_rule_would_brake(seed):
    rows = _episode("FA_gantry_60kph", seed)
    first = next(r for row in rows for r, flag in row if flag)
    assert first > RULE_BRAKE_RANGE_60KPH_M + 3.0


def _under_gantry(v):
    sc = get_scenario("CCRs", ego_speed_kph=v, start_ttc_s=6.0)
    gantry = Agent(x_m=sc.agents[0].x_m, width_m=16.0, length_m=1.0, rcs_dbsm=25.0,
                   kind="gantry", behaviour=Stationary(), label="sign_gantry")
    return dataclasses.replace(sc, agents=sc.agents + (gantry,), name=f"CCRs_under_gantry_{v}")


STOPPED_CARS = [
    *[(get_scenario("CCRs", ego_speed_kph=v, overlap_pct=ov, start_ttc_s=6.0), None)
      for v in (20, 60, 100) for ov in (-50.0, 100.0)],
    (get_scenario("FMVSS127_stopped", ego_speed_kph=80, start_ttc_s=8.0), None),
    (get_scenario("CutOut_80kph"), None),
    (get_scenario("CutOut_40kph_lead_gap_m=12"), None),
    (get_scenario("MotorcycleBesideCar_60kph_0kph_motorcycle_y_m=-0.5_lane=-1"), None),
    (get_scenario("FMVSS127_braking_80kph_40m_0.5g"), None),
    *[(get_scenario("CCRs", ego_speed_kph=60, start_ttc_s=6.0), f)
      for f in ("dropout30", "dropout_burst", "blockage20", "noise_burst", "frozen")],
    (_under_gantry(60), None),
]


@pytest.mark.parametrize("scenario, faults", STOPPED_CARS, ids=[
    f"{s.name}-{f}" for s, f in STOPPED_CARS])
def test_a_stopped_car_is_never_flagged_overhead(scenario, faults):
    for seed in range(2):
        rows = _episode(scenario, seed, faults)
        assert sum(len(row) for row in rows) > 20  # the car was tracked
        assert not any(flag for row in rows for _, flag in row)


# ------------------------------------------------------------------- closed loop


def _peaks(names, controllers, tracker_config=None):
    from controller.base import make_controller

    out = {}
    for name in names:
        for ctrl_name in controllers:
            for seed in range(3):
                e = gym.make("env:RadarBrake-v0", scenario=name, with_reward=False,
                             tracker_config=tracker_config).unwrapped
                obs, _ = e.reset(seed=seed)
                ctrl = make_controller(ctrl_name)
                ctrl.reset()
                peak, done, info = 0.0, False, {}
                while not done:
                    obs, _, term, trunc, info = e.step(ctrl.act(obs))
                    done = term or trunc
                    peak = max(peak, -info["truth"]["ego_accel_mps2"])
                out[name, ctrl_name, seed] = (peak, info["collision"])
    return out


def test_the_rule_drives_under_the_gantry_and_still_stops_for_a_car():
    runs = _peaks(["FA_gantry_60kph", "CCRs_60kph_100pct"], ["stopping_distance", "ttc"])
    for (name, ctrl, _), (peak, collided) in runs.items():
        assert not collided
        if name == "FA_gantry_60kph" and ctrl == "stopping_distance":
            assert peak < FALSE_ACTIVATION_DECEL_MPS2
        if name == "CCRs_60kph_100pct":
            assert peak > 4.0  # it braked for the car
    # Without the flag (an evidence threshold no track reaches) the rule brakes again.
    blind = TrackerConfig.for_radar(FmcwDbfRadar().measurement_noise(),
                                    overhead_evidence_threshold=1e9)
    peaks = _peaks(["FA_gantry_60kph"], ["stopping_distance"], blind)
    assert max(p for p, _ in peaks.values()) >= FALSE_ACTIVATION_DECEL_MPS2
