"""Dual-antenna two-frequency radar: range, speed and signed azimuth; the phase counter."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radar.constants import C_MPS
from radar.dual2f import DualAntennaConfig, DualAntennaRadar
from radar.registry import make_radar
from radar.scene import Scene, Target
from tests.cw_helpers import N_SIGMA, match, range_sigma_m, speed_sigma_mps

#: The phase-comparison estimator itself: a steady target, every cycle's angle reported
#: (the angle-spread test, which withholds a new return's angle for a few cycles, off).
RAW = dict(angle_spread_check=False)
STEADY = dict(rcs_fluctuation_db=0.0, scatterer_jitter_m=0.0, **RAW)


def _radial_target(radar, range_m, azimuth_deg, rate_mps, snr_db):
    """A point target at an SNR (per channel, coherent) set through its RCS."""
    rcs = float(snr_db - radar.expected_snr_db(range_m, 0.0))
    az = math.radians(azimuth_deg)
    return Target(range_m * math.cos(az), range_m * math.sin(az),
                  rate_mps * math.cos(az), rate_mps * math.sin(az), rcs)


def azimuth_sigma_rad(cfg: DualAntennaConfig, snr_db: float, azimuth_rad: float) -> float:
    """CRB of the FFT detector's azimuth.

    Each antenna's group phases are referred to the group centres: var = 1 /
    (2 n snr) for an n-carrier group, so var(dphi_i) = 1/(2 M snr) + 1/(2 (M-1)
    snr); theta = arcsin(c (dphi_1 - dphi_2) / (8 pi l F)) with F the step
    between the group centres.
    """
    snr = 10.0 ** (snr_db / 10.0)
    m = cfg.n_range_frequencies
    var_dphi = 1.0 / (2 * m * snr) + 1.0 / (2 * (m - 1) * snr)
    scale = 8.0 * math.pi * cfg.antenna_half_spacing_m * cfg.group_step_hz * math.cos(azimuth_rad)
    return C_MPS * math.sqrt(2.0 * var_dphi) / scale


@settings(max_examples=25, deadline=None)
@given(
    range_m=st.floats(5.0, 140.0),
    azimuth_deg=st.floats(-14.0, 14.0),
    rate_mps=st.floats(-60.0, 60.0),
    snr_db=st.floats(30.0, 50.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_single_target_range_speed_and_azimuth_within_the_bound(
    range_m, azimuth_deg, rate_mps, snr_db, seed
):
    """6 sigma of the bounds (range over M carriers and two antennas; azimuth above).

    Speed adds the near-field allowance |v| l^2 / R^2: the radar reports the
    mean of the two antennas' range rates, not the array centre's.
    """
    radar = DualAntennaRadar(DualAntennaConfig(**STEADY))
    cfg = radar.config
    target = _radial_target(radar, range_m, azimuth_deg, rate_mps, snr_db)
    dets = radar.observe(Scene([target]), np.random.default_rng(seed))
    assert len(dets) >= 1
    best = int(np.argmax(dets.snr_db))
    m = cfg.n_range_frequencies
    tol_r = N_SIGMA * range_sigma_m(snr_db, m, cfg.range_step_hz, n_averaged=2) + 0.01
    tol_a = N_SIGMA * azimuth_sigma_rad(cfg, snr_db, math.radians(azimuth_deg)) + 2e-4
    ts = cfg.n_channels * cfg.dwell_s
    near_field = abs(rate_mps) * cfg.antenna_half_spacing_m**2 / range_m**2
    tol_v = N_SIGMA * speed_sigma_mps(snr_db, cfg.n_samples, ts, cfg.carrier_hz, 2 * m)
    tol_v += near_field + 1e-3
    assert abs(dets.range_m[best] - range_m) <= tol_r
    assert abs(dets.azimuth_rad[best] - math.radians(azimuth_deg)) <= tol_a
    assert abs(dets.range_rate_mps[best] - rate_mps) <= tol_v
    assert abs(dets.snr_db[best] - snr_db) <= 1.0
    assert np.all(np.delete(dets.snr_db, best) < 20.0)  # only noise false alarms besides


def test_left_and_right_targets_get_opposite_signs():
    radar = DualAntennaRadar(DualAntennaConfig(**RAW))
    scene = Scene([
        _radial_target(radar, 40.0, 6.0, -10.0, 40.0),  # left
        _radial_target(radar, 40.0, -6.0, -14.0, 40.0),  # right
    ])
    dets = radar.observe(scene, np.random.default_rng(0))
    ti, di = match(dets, [40.0, 40.0], [-10.0, -14.0])
    assert len(ti) == 2
    az = dets.azimuth_rad[di][np.argsort(ti)]
    assert az[0] > 0 > az[1]
    assert np.allclose(np.degrees(az), [6.0, -6.0], atol=0.3)


def _raw_phase_steps(cfg, range_m, azimuth_rad):
    """dphi_i = 4 pi F R_i / c mod 2 pi at each antenna (antenna 1 at y = -l)."""
    x, y = range_m * math.cos(azimuth_rad), range_m * math.sin(azimuth_rad)
    steps = []
    for ant_y in (-cfg.antenna_half_spacing_m, cfg.antenna_half_spacing_m):
        r_i = math.hypot(x, y - ant_y)
        steps.append((4.0 * math.pi * cfg.group_step_hz * r_i / C_MPS) % (2.0 * math.pi))
    return steps


@pytest.mark.parametrize("azimuth_deg", [17.5, -17.5])
def test_azimuth_near_the_unambiguous_limit_survives_the_phase_wrap(azimuth_deg):
    """|dphi_1 - dphi_2| = 0.96 pi, with a range where the raw difference leaves (-pi, pi]."""
    cfg = DualAntennaConfig(fov_deg=18.0, **STEADY)
    assert cfg.unambiguous_azimuth_deg > 18.0
    az = math.radians(azimuth_deg)
    for range_m in np.arange(40.0, 40.2, 0.002):
        d1, d2 = _raw_phase_steps(cfg, range_m, az)
        if abs(d1 - d2) > math.pi:
            break
    else:
        pytest.fail("no range with a wrapped phase difference found")
    true_diff = 8 * math.pi * cfg.antenna_half_spacing_m * cfg.group_step_hz * math.sin(az) / C_MPS
    assert 0.9 * math.pi < abs(true_diff) < math.pi
    radar = DualAntennaRadar(cfg)
    target = _radial_target(radar, float(range_m), azimuth_deg, -12.0, 50.0)
    dets = radar.observe(Scene([target]), np.random.default_rng(5))
    assert len(dets) == 1
    tol = N_SIGMA * azimuth_sigma_rad(cfg, 50.0, az) + 2e-4
    assert dets.azimuth_rad[0] == pytest.approx(az, abs=tol)


def test_fov_and_spacing_beyond_the_unambiguous_angle_are_refused():
    with pytest.raises(ValueError, match="fov_deg"):
        DualAntennaConfig(fov_deg=19.0)
    with pytest.raises(ValueError, match="fov_deg"):
        DualAntennaConfig(antenna_half_spacing_m=0.3)  # arcsin(0.156) = 9 deg < 15 deg


def _counter_vs_fft(clock_hz, seed=3):
    """The same signals through the FFT and the counter detectors, 60 dB targets."""
    fft = DualAntennaRadar(DualAntennaConfig(**STEADY))
    cnt = DualAntennaRadar(DualAntennaConfig(phase_detector="counter", counter_clock_hz=clock_hz,
                                             **STEADY))
    cases = [(25.0, 8.0, -15.0), (40.0, -3.0, 6.0), (60.0, 12.0, -33.0), (30.0, -13.0, 48.0)]
    scenes = [Scene([_radial_target(fft, r, a, v, 60.0)]) for r, a, v in cases]
    signals = fft.synthesize(scenes, np.random.default_rng(seed))
    out = []
    for sig, (_, a, _) in zip(signals, cases, strict=True):
        df, dc = fft.process(sig), cnt.process(sig)
        assert len(df) == 1 and len(dc) == 1 and dc.extras["counter_valid"][0] == 1.0
        out.append((df.azimuth_rad[0], dc.azimuth_rad[0], dc.extras["phase_quantization_rad"][0],
                    math.radians(a)))
    return cnt.config, out


@pytest.mark.parametrize("clock_hz", [2e5, 1e6, 2e7])
def test_counter_detector_agrees_with_fft_within_its_quantisation(clock_hz):
    """A reading is off by at most one count in a and in a + b: |d dphi_i| <= 2 q.

    With q = 2 pi |fd| / f_clock, |d theta| <= c (2 * 2 q) / (8 pi l (f2 - f1) cos theta),
    plus the noise of both detectors at 60 dB (6 sigma of the counter's two-phase bound).
    """
    cfg, rows = _counter_vs_fft(clock_hz)
    snr = 1e6
    for az_fft, az_cnt, q, az in rows:
        scale = 8 * math.pi * cfg.antenna_half_spacing_m * cfg.azimuth_step_hz * math.cos(az)
        bound = C_MPS * 4.0 * q / scale
        noise = N_SIGMA * C_MPS * math.sqrt(2.0 * (1.0 / snr)) / scale
        assert abs(az_cnt - az_fft) <= bound + noise


def test_counter_error_shrinks_with_the_clock_rate():
    errors = []
    for clock_hz in (2e5, 1e6, 2e7):
        _, rows = _counter_vs_fft(clock_hz)
        errors.append(np.mean([abs(c - f) for f, c, _, _ in rows]))
    assert errors[0] > errors[1] > errors[2]


def test_same_speed_pair_is_separated_per_antenna_before_the_azimuth_step():
    """Two trucks at one speed, 20 m apart, one left and one right (SNR 58 and 72 dB)."""
    radar = DualAntennaRadar(DualAntennaConfig(**STEADY))
    truth = [(15.0, 5.0), (35.0, -8.0)]
    scene = Scene([_radial_target(radar, r, a, -10.0, 0.0) for r, a in truth])
    scene = Scene([Target(t.x, t.y, -10.0, 0.0, 30.0) for t in scene])  # same vx, 30 dBsm
    for dets in radar.observe_batch([scene] * 4, np.random.default_rng(6)):
        assert len(dets) == 2 and np.all(dets.extras["n_in_peak"] == 2)
        order = np.argsort(dets.range_m)
        assert np.allclose(dets.range_m[order], [15.0, 35.0], atol=0.5)
        assert np.allclose(np.degrees(dets.azimuth_rad[order]), [5.0, -8.0], atol=0.5)


def test_targets_outside_the_field_of_view_are_not_seen():
    radar = DualAntennaRadar()
    outside = _radial_target(radar, 30.0, 17.0, -10.0, 50.0)
    inside = _radial_target(radar, 30.0, 14.0, 10.0, 50.0)
    dets = radar.observe(Scene([outside, inside]), np.random.default_rng(1))
    assert len(dets) == 1 and dets.range_rate_mps[0] == pytest.approx(10.0, abs=0.05)


def test_batch_equals_single_frames_and_cycle_time():
    radar = DualAntennaRadar(DualAntennaConfig(**RAW))
    scenes = [Scene([_radial_target(radar, 20.0 + 15 * i, 4.0 - 3 * i, -5.0 * i, 40.0)])
              for i in range(3)]
    signals = radar.synthesize(scenes, np.random.default_rng(2))
    assert signals.dtype == np.complex64 and signals.shape == (3, 10, 512)
    for sig, dets in zip(signals, radar.process(signals), strict=True):
        single = radar.process(sig)
        assert np.allclose(single.azimuth_rad, dets.azimuth_rad)
    assert radar.cycle_time_s == pytest.approx(10 * 512 * 1.2e-6)


def test_make_radar_builds_the_dual_radar():
    radar = make_radar("dual2f", phase_detector="counter", fov_deg=10.0)
    assert isinstance(radar, DualAntennaRadar) and radar.config.phase_detector == "counter"


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("range_step_hz", dict(range_step_hz=2e6)),  # 75 m unambiguous < 150 m
        ("dwell_s", dict(dwell_s=5e-7)),  # shorter than the round trip
        ("dwell_s", dict(dwell_s=5e-6)),  # +-19 m/s unambiguous < 60 m/s
        ("azimuth_step_hz", dict(azimuth_step_hz=1e6)),  # not larger than the range group
        ("phase_detector", dict(phase_detector="zero-crossing")),
        ("n_range_frequencies", dict(n_range_frequencies=7)),
        ("counter_clock_hz", dict(counter_clock_hz=0.0)),
        ("antenna_half_spacing_m", dict(antenna_half_spacing_m=-0.1)),
        ("noise_figure_db", dict(noise_figure_db=float("inf"))),
    ],
)
def test_bad_settings_raise_naming_the_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        DualAntennaConfig(**kwargs)


def test_documented_figures_follow_from_the_defaults():
    cfg = DualAntennaConfig()
    assert cfg.unambiguous_azimuth_deg == pytest.approx(18.2, abs=0.05)
    assert cfg.unambiguous_range_m == pytest.approx(199.9, abs=0.1)
    assert cfg.max_unambiguous_speed_mps == pytest.approx(81.2, abs=0.2)
    assert cfg.antenna_carriers_hz.max() - cfg.carrier_hz < 1e9  # inside 76-77 GHz


def test_near_field_doppler_split_between_the_antennas_still_gives_one_detection():
    """At 3 m, -10 deg, closing at 60 m/s the antennas' range rates differ by 1 m/s."""
    radar = DualAntennaRadar(DualAntennaConfig(**RAW))
    az = math.radians(-10.0)
    target = Target(3.0 * math.cos(az), 3.0 * math.sin(az), -60.0, 0.0, 10.0)
    for dets in radar.observe_batch([Scene([target])] * 3, np.random.default_rng(4)):
        assert len(dets) == 1
        assert dets.range_m[0] == pytest.approx(3.0, abs=0.05)
        assert dets.azimuth_rad[0] == pytest.approx(az, abs=math.radians(0.2))


def test_fmcw_interference_reaches_only_carriers_inside_its_sweep_and_is_repaired():
    from radar.faults import Interferer, RadarFaults

    car = Scene([Target(x=30.0, y=0.0, vx=-15.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)])
    # A typical sensor sweeping 76.2-76.8 GHz never crosses the 76.1 / 76.9 GHz carriers.
    typical = DualAntennaRadar(faults=RadarFaults(interferers=(Interferer(),)))
    assert not np.any(typical._interference(4, np.random.default_rng(3)))
    lower = DualAntennaRadar(faults=RadarFaults(interferers=(Interferer(f_start_hz=76.0e9),)))
    hit = np.any(lower._interference(4, np.random.default_rng(3)) != 0, axis=(0, 2))
    assert hit.tolist() == [f < 76.6e9 for f in lower.plan.carrier_hz]
    # One sweeping 76.0-76.6 GHz crosses the lower group; repaired, the car is still found.
    wide = RadarFaults(interferers=(Interferer(f_start_hz=76.0e9),))
    for mitigation in ("off", "interpolate"):
        r = DualAntennaRadar(DualAntennaConfig(interference_mitigation=mitigation), faults=wide)
        rng = np.random.default_rng(4)
        found = ghosts = 0
        for _ in range(6):
            d = r.observe(car, rng)
            ok = (np.abs(d.range_m - 30.0) < 1.5) & (np.abs(d.range_rate_mps + 15.0) < 0.5)
            found += bool(ok.any())
            ghosts += int(np.count_nonzero(~ok))
        if mitigation == "off":
            assert ghosts / 6 > 5.0
        else:
            assert found == 6 and ghosts / 6 <= 0.2, (found, ghosts)


# ---------------------------------------------------------------- unresolved returns


def _approach(radar, lateral_m, seeds, speed_mps=16.7, start_m=67.0, end_m=12.0):
    """Cycles (50 ms) closing on 1.8 m, 10 dBsm stationary cars at ``lateral_m``: per cycle,
    the strongest detection's lateral offset (NaN: angle not reported) or None (nothing)."""
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        radar.reset()
        x = start_m
        while x > end_m:
            scene = Scene([Target(x=x, y=y, vx=-speed_mps, vy=0.0, rcs_dbsm=10.0, width_m=1.8)
                           for y in lateral_m])
            d = radar.observe(scene, rng)
            x -= speed_mps * 0.05
            if len(d) == 0:
                out.append(None)
                continue
            b = int(np.argmax(d.snr_db))
            out.append(d.range_m[b] * math.sin(d.azimuth_rad[b]))
    return out


def _in_lane(lateral):
    """Share of cycles with a reported angle inside the ego's path (|y| < 1.2 m)."""
    return np.mean([y is not None and np.isfinite(y) and abs(y) < 1.2 for y in lateral])


def test_parked_pair_in_one_doppler_bin_gives_no_confident_in_lane_angle():
    """Two cars parked at +-3.15 m (FMVSS 127's pass-between) share one Doppler bin; the
    phase comparison gives their power centroid, in the lane, in a third of the cycles.
    The angle-spread test reports no angle for them; without it they glint into the lane."""
    pair = (3.15, -3.15)
    raw = _approach(DualAntennaRadar(DualAntennaConfig(**RAW)), pair, seeds=range(2))
    assert _in_lane(raw) > 0.2
    tested = _approach(DualAntennaRadar(), pair, seeds=range(4))
    assert sum(y is not None for y in tested) > 0.95 * len(tested)  # still detected
    assert _in_lane(tested) <= 0.01
    assert np.mean([y is not None and np.isfinite(y) for y in tested]) <= 0.02


def test_single_in_lane_stopped_car_keeps_a_confident_in_lane_angle():
    """One stopped car ahead: its angle is reported once a few cycles show it compact
    (measured over 12 approaches at 40-80 km/h from 4 s: first angle after 7-16 cycles;
    an in-lane angle in 70 % of all cycles, 79 % with an angle); a car parked aside is
    never in the lane."""
    radar = DualAntennaRadar()
    ahead = _approach(radar, (0.0,), seeds=range(4))
    assert sum(y is not None for y in ahead) > 0.95 * len(ahead)
    assert _in_lane(ahead) >= 0.55
    first = next(i for i, y in enumerate(ahead) if y is not None and np.isfinite(y))
    assert first >= 3  # no angle before the history can judge it
    aside = _approach(radar, (3.15,), seeds=range(2))
    assert _in_lane(aside) <= 0.02


def test_angle_spread_monitor_follows_returns_and_forgets_on_reset():
    from radar.angle_spread import AngleSpreadMonitor, SpreadSettings

    mon = AngleSpreadMonitor(SpreadSettings(
        window=8, reference_spread_m=0.5, deviation_edges_m=(0.5, 1.0, 1.5, 2.0, 3.0),
        deviation_llr=(-1.3, -0.85, -0.05, 0.35, 1.3, 2.0), llr_start=3.0, llr_floor=-3.0,
        llr_report=-1.5, llr_max=8.0, min_history=3, cycle_interval_s=0.05, range_gate_m=2.0,
        rate_gate_mps=1.5, max_missed_cycles=2))
    rng = np.random.default_rng(0)
    seen = []
    for k in range(12):  # a compact return (lateral 0.3 m sigma) closing at 10 m/s from 40 m
        r = np.array([40.0 - 0.5 * k])
        az = np.arcsin(rng.normal(0.0, 0.3, 1) / r)
        resolved, _ = mon.update(0, r, np.array([-10.0]), az, np.array([0.05]), np.array([0.1]))
        seen.append(bool(resolved[0]))
    assert not any(seen[:4]) and all(seen[-4:])
    # A wide one (lateral +-3 m at random) in another slot is never resolved.
    wide = [mon.update(1, np.array([30.0 - 0.5 * k]), np.array([-10.0]),
                       np.arcsin(rng.choice([-3.0, 0.0, 3.0], 1) / 30.0), np.array([0.05]),
                       np.array([0.1]))[0][0]
            for k in range(30)]
    assert not any(wide)
    mon.reset()
    resolved, _ = mon.update(0, np.array([34.0]), np.array([-10.0]), np.array([0.0]),
                             np.array([0.05]), np.array([0.1]))
    assert not resolved[0]


@pytest.mark.parametrize("field, kwargs", [
    ("angle_window_cycles", dict(angle_window_cycles=1)),
    ("angle_deviation_edges_m", dict(angle_deviation_edges_m=(1.0, 0.5))),
    ("angle_deviation_edges_m", dict(angle_deviation_llr=(0.0, 1.0))),
    ("angle_llr_floor", dict(angle_llr_floor=0.0)),
    ("angle_llr_max", dict(angle_llr_max=1.0)),
    ("cycle_interval_s", dict(cycle_interval_s=0.0)),
    ("angle_spread_check", dict(angle_spread_check="yes")),
])
def test_bad_angle_spread_settings_raise_naming_the_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        DualAntennaConfig(**kwargs)
