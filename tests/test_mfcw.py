"""Multi-frequency CW radar: single-target truth, same-speed separation, adaptive mode."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radar.constants import C_MPS
from radar.mfcw import MfcwConfig, MfcwRadar
from radar.registry import make_radar
from radar.same_speed import (
    fit_matrix_pencil,
    fit_pair_closed_form,
    max_targets,
    separate,
    tone_crb,
    vandermonde,
)
from radar.scene import Scene, Target
from tests.cw_helpers import N_SIGMA, match, range_sigma_m, speed_sigma_mps


def _point_at_snr(radar, range_m, azimuth_deg, rate_mps, snr_db):
    """A point target whose radar-equation SNR (per carrier, coherent) is ``snr_db``."""
    rcs = float(snr_db - radar.expected_snr_db(range_m, 0.0))
    az = math.radians(azimuth_deg)
    x, y = range_m * math.cos(az), range_m * math.sin(az)
    # Radial velocity only, so the range rate is exactly rate_mps.
    return Target(x, y, rate_mps * math.cos(az), rate_mps * math.sin(az), rcs)


@settings(max_examples=30, deadline=None)
@given(
    n_freq=st.sampled_from([2, 3, 5]),
    range_m=st.floats(5.0, 140.0),
    azimuth_deg=st.floats(-8.0, 8.0),
    rate_mps=st.floats(-60.0, 60.0),
    snr_db=st.floats(30.0, 50.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_single_target_comes_back_within_the_cramer_rao_tolerance(
    n_freq, range_m, azimuth_deg, rate_mps, snr_db, seed
):
    """Range within 6 sigma of the phase-slope bound, speed within 6 sigma of the Doppler bound.

    At 60 m/s the time multiplexing rotates the phase by 0.38 rad between
    carriers (12 m of range): the range test fails without the compensation.
    The target is steady (no scintillation) so that snr_db reads back the
    radar equation.
    """
    radar = MfcwRadar(MfcwConfig(n_frequencies=n_freq, rcs_fluctuation_db=0.0))
    cfg = radar.config
    target = _point_at_snr(radar, range_m, azimuth_deg, rate_mps, snr_db)
    dets = radar.observe(Scene([target]), np.random.default_rng(seed))
    assert len(dets) >= 1
    best = int(np.argmax(dets.snr_db))
    tol_r = N_SIGMA * range_sigma_m(snr_db, n_freq, cfg.frequency_step_hz) + 0.01
    ts = n_freq * cfg.dwell_s
    tol_v = N_SIGMA * speed_sigma_mps(snr_db, cfg.n_samples, ts, cfg.carrier_hz, n_freq) + 1e-3
    assert abs(dets.range_m[best] - range_m) <= tol_r
    assert abs(dets.range_rate_mps[best] - rate_mps) <= tol_v
    assert np.isnan(dets.azimuth_rad).all()
    assert abs(dets.snr_db[best] - snr_db) <= 1.0  # the radar equation, read back
    # Anything else is a noise false alarm near the threshold, never a ghost.
    others = np.delete(dets.snr_db, best)
    assert np.all(others < 20.0)


def _pair_prediction(radar, targets):
    """CRB of each range and the two-carrier composite range, from the geometry."""
    cfg = radar.config
    n = cfg.n_samples
    amps, psis = [], []
    for t in targets:
        snr = 10.0 ** (radar.expected_snr_db(t.range_m, t.rcs_dbsm) / 10.0)
        amps.append(math.sqrt(snr / n) * np.exp(-4j * np.pi * cfg.carrier_hz * t.range_m / C_MPS))
        psis.append(4.0 * np.pi * cfg.frequency_step_hz * t.range_m / C_MPS)
    amps, psis = np.array(amps), np.array(psis)
    to_m = C_MPS / (4.0 * np.pi * cfg.frequency_step_hz)
    crb = tone_crb(psis, amps, 3, 1.0 / n) * to_m
    s1, s2 = amps.sum(), np.sum(amps * np.exp(-1j * psis))
    composite = np.mod(np.angle(s1 * np.conj(s2)), 2.0 * np.pi) * to_m
    return crb, composite


@pytest.mark.parametrize("ranges", [(12.0, 17.0), (20.0, 40.0)])
def test_same_speed_pair_three_frequencies_resolve_two_frequencies_cannot(ranges):
    """Two trucks (30 dBsm) closing at 10 m/s, 5 and 20 m apart (SNR 55-81 dB).

    Steady targets (no scintillation), so the pair's relative phase is fixed by
    the geometry and the bound for each range can be computed first: 0.5 m is
    at least 4.5 sigma. The two-carrier radar sees one peak and reports the
    composite range, more than 1 m from both targets.
    """
    targets = [Target(r, 0.0, -10.0, 0.0, 30.0) for r in ranges]
    scene = Scene(targets)
    steady = dict(rcs_fluctuation_db=0.0, scatterer_jitter_m=0.0)
    three = MfcwRadar(MfcwConfig(n_frequencies=3, **steady))
    crb, composite = _pair_prediction(three, targets)
    assert np.all(4.5 * crb <= 0.5), crb
    assert min(abs(composite - r) for r in ranges) > 1.0
    rng = np.random.default_rng(11)
    for dets in three.observe_batch([scene] * 5, rng):
        assert len(dets) == 2
        assert np.allclose(np.sort(dets.range_m), ranges, atol=0.5)
        assert np.allclose(dets.range_rate_mps, -10.0, atol=0.05)
        assert np.all(dets.extras["n_in_peak"] == 2)
    two = MfcwRadar(MfcwConfig(n_frequencies=2, **steady))
    for dets in two.observe_batch([scene] * 5, rng):
        assert len(dets) == 1
        assert min(abs(dets.range_m[0] - r) for r in ranges) > 1.0
        assert dets.range_m[0] == pytest.approx(composite, abs=0.2)
        assert dets.extras["low_confidence"][0] == 1.0  # |S1| != |S2|: not one target


def test_five_frequencies_separate_three_same_speed_targets():
    ranges = (15.0, 40.0, 70.0)
    scene = Scene([Target(r, 0.0, 8.0, 0.0, 35.0) for r in ranges])
    radar = MfcwRadar(MfcwConfig(n_frequencies=5))
    assert radar.config.max_targets_per_peak_used == 3
    for dets in radar.observe_batch([scene] * 3, np.random.default_rng(2)):
        assert len(dets) == 3
        assert np.allclose(np.sort(dets.range_m), ranges, atol=0.5)


def test_targets_at_different_speeds_separate_in_doppler_even_with_two_frequencies():
    # Range noise grows as R^2 (measured: 0.1 m RMS at 30 m, 0.4 m at 60 m for
    # 10 dBsm): the tolerances are about 5 sigma at each range, over 10 frames.
    scene = Scene([Target(30.0, 0.0, -5.0, 0.0, 10.0), Target(60.0, 0.0, 12.0, 0.0, 10.0)])
    radar = MfcwRadar(MfcwConfig(n_frequencies=2))
    for dets in radar.observe_batch([scene] * 10, np.random.default_rng(4)):
        ti, di = match(dets, [30.0, 60.0], [-5.0, 12.0])
        assert len(ti) == 2
        tol = np.array([1.0, 2.0])[ti]
        assert np.all(np.abs(dets.range_m[di] - np.array([30.0, 60.0])[ti]) <= tol)
        assert np.allclose(dets.range_rate_mps[di], np.array([-5.0, 12.0])[ti], atol=0.05)


# -- the solvers on exact data -------------------------------------------


def test_closed_form_and_matrix_pencil_recover_an_exact_pair():
    psi = np.array([[0.4, 2.9], [5.0, 0.3]])
    amp = np.array([[1.0 + 0.5j, -0.3 + 0.8j], [0.2 - 1.0j, 0.9]])
    s = (vandermonde(psi, 3) @ amp[..., None])[..., 0]
    var = np.full(2, 1e-12)
    closed = fit_pair_closed_form(s, var)
    pencil = fit_matrix_pencil(s, 2)
    for fit in (closed, pencil):
        assert fit.ok.all()
        assert np.allclose(np.sort(fit.psi, axis=1), np.sort(psi, axis=1), atol=1e-9)
        order = np.argsort(fit.psi, axis=1)
        got = np.take_along_axis(fit.amp, order, axis=1)
        want = np.take_along_axis(amp, np.argsort(psi, axis=1), axis=1)
        assert np.allclose(got, want, atol=1e-9)


def test_degenerate_cases_fall_back_to_one_target():
    """Equal ranges (alpha = beta = gamma = 0) and a vanishing amplitude: one target."""
    one = (vandermonde(np.array([[1.2]]), 3) @ np.array([[2.0 + 1.0j]])[..., None])[..., 0]
    equal = (vandermonde(np.array([[1.2, 1.2]]), 3) @ np.array([[1.0, 0.5j]])[..., None])[..., 0]
    tiny = (vandermonde(np.array([[1.2, 3.0]]), 3) @ np.array([[1.0, 1e-9]])[..., None])[..., 0]
    s = np.concatenate([one, equal, tiny])
    var = np.full(3, 1e-6)
    assert not fit_pair_closed_form(s, var).ok.any()
    sep = separate(s, var, 2, 1e-3, 12.0)
    assert np.all(sep.n_targets == 1)
    assert np.allclose(sep.psi[:, 0], 1.2, atol=1e-3)


def test_max_targets_counts_unknowns_not_the_patents_n_minus_one():
    assert [max_targets(n) for n in (2, 3, 4, 5, 6)] == [1, 2, 2, 3, 4]


# -- adaptive mode ---------------------------------------------------------


def _adaptive_runs(radar, rng, n_slots=6, n_cycles=36, pair=(10, 22), dt=0.05):
    """n_slots independent sensors (batch slots), each seeing its own noise and scintillation.

    A car closes at 8 m/s; from cycle pair[0] to pair[1] a second car 15 m
    further closes at 8.1 m/s: the same Doppler bin (0.64 m/s wide).
    Returns modes (cycles, slots) and the detections.
    """
    modes, dets = [], []
    for k in range(n_cycles):
        t = k * dt
        targets = [Target(30.0 - 8.0 * t, 0.0, -8.0, 0.0, 10.0)]
        if pair[0] <= k < pair[1]:
            targets.append(Target(45.0 - 8.1 * t, 0.0, -8.1, 0.0, 10.0))
        modes.append(radar.slot_n_frequencies(n_slots))
        dets.append(radar.observe_batch([Scene(targets)] * n_slots, rng))
    return np.array(modes), dets


@pytest.mark.parametrize("rule, median_delay, max_delay", [("or", 2, 5), ("and", 8, 30)])
def test_adaptive_switches_to_three_frequencies_and_back(rule, median_delay, max_delay):
    radar = MfcwRadar(MfcwConfig(mode="adaptive", variation_rule=rule))
    assert radar.current_n_frequencies == 2
    modes, dets = _adaptive_runs(radar, np.random.default_rng(7), n_cycles=60, pair=(10, 45))
    on = 10
    delays = []
    for s in range(modes.shape[1]):
        after = np.nonzero(modes[on + 1:, s] == 3)[0]
        assert after.size, f"slot {s} never switched"
        delays.append(int(after[0]) + 1)
        first = on + delays[-1]
        if first < 40:
            # Held while the pair is there, resolving both cars in (nearly) every
            # cycle: at 35-42 dB a few relative phases leave the pair unresolved,
            # and release_cycles of them in a row release it (it switches back).
            assert np.mean(modes[first:45, s] == 3) >= 0.8
            resolved = [len(dets[k][s]) == 2 for k in range(first + 1, 45)]
            assert np.mean(resolved) >= 0.8
        # Released within release_cycles after the pair leaves.
        release = 45 + int(np.argmax(modes[45:, s] == 2))
        assert modes[release, s] == 2 and release <= 45 + radar.config.release_cycles + 1
    assert np.median(delays) <= median_delay and max(delays) <= max_delay, delays


def test_adaptive_and_rule_keeps_a_single_scintillating_target_on_two_frequencies():
    radar = MfcwRadar(MfcwConfig(mode="adaptive", variation_rule="and"))
    modes, _ = _adaptive_runs(radar, np.random.default_rng(8), n_cycles=20, pair=(99, 99))
    assert np.all(modes == 2)


def test_adaptive_cycle_time_and_reset():
    cfg = MfcwConfig(mode="adaptive")
    radar = MfcwRadar(cfg)
    assert radar.cycle_time_s == pytest.approx(2 * cfg.n_samples * cfg.dwell_s)
    modes, _ = _adaptive_runs(radar, np.random.default_rng(9), n_slots=1, n_cycles=16)
    assert modes[-1, 0] == 3 and radar.current_n_frequencies == 3
    assert radar.cycle_time_s == pytest.approx(3 * cfg.n_samples * cfg.dwell_s)
    radar.reset()
    assert radar.current_n_frequencies == 2


def test_adaptive_batch_slots_keep_their_own_state():
    """Slot b of each batch call is one sensor; a two-carrier frame has a zero third row."""
    radar = MfcwRadar(MfcwConfig(mode="adaptive"))
    rng = np.random.default_rng(10)
    for k in range(6):
        t = k * 0.05
        lead = Target(30.0 - 8.0 * t, 0.0, -8.0, 0.0, 10.0)
        pair = Scene([lead, Target(45.0 - 8.1 * t, 0.0, -8.1, 0.0, 10.0)])
        frames = radar.synthesize([pair, Scene([lead])], rng)
        assert frames.shape == (2, 3, radar.config.n_samples)
        radar.process(frames)
    assert list(radar.slot_n_frequencies(2)) == [3, 2]
    frames = radar.synthesize([Scene([lead]), Scene([lead])], rng)
    assert np.any(frames[0, 2] != 0) and np.all(frames[1, 2] == 0)


# -- the front-end contract ------------------------------------------------


def test_batch_equals_single_frames_and_signals_are_complex64():
    radar = MfcwRadar()
    scenes = [Scene([Target(20.0 + 10 * i, 0.0, -3.0 * i, 0.0, 10.0)]) for i in range(4)]
    signals = radar.synthesize(scenes, np.random.default_rng(1))
    assert signals.dtype == np.complex64 and signals.shape == (4, 3, 512)
    batch = radar.process(signals)
    for sig, dets in zip(signals, batch, strict=True):
        single = radar.process(sig)
        assert np.allclose(single.range_m, dets.range_m)
        assert np.allclose(single.range_rate_mps, dets.range_rate_mps)


def test_targets_outside_the_beam_are_not_seen():
    radar = MfcwRadar()
    off = Target(30.0 * math.cos(math.radians(20)), 30.0 * math.sin(math.radians(20)),
                 -5.0, 0.0, 20.0)
    assert len(radar.observe(Scene([off]), np.random.default_rng(0))) == 0


def test_no_targets_gives_no_detections_at_the_stated_false_alarm_rate():
    radar = MfcwRadar()
    dets = radar.observe_batch([Scene([])] * 1200, np.random.default_rng(3))
    # 1e-6 per bin, 1024 interpolated (correlated) bins: at most about 1.2
    # expected in 1200 frames (measured 0.1-0.4 per 400); 7 or more would be a
    # rate five times too high (P < 1e-4 at 1.2).
    assert sum(len(d) for d in dets) <= 6


def test_make_radar_builds_the_mfcw_radar_with_overrides():
    radar = make_radar("mfcw", n_frequencies=2, noise_figure_db=15.0)
    assert isinstance(radar, MfcwRadar)
    assert radar.config.n_frequencies == 2 and radar.config.noise_figure_db == 15.0
    assert radar.cycle_time_s == pytest.approx(2 * 512 * 2e-6)


def test_process_rejects_frames_of_the_wrong_shape():
    with pytest.raises(ValueError, match="shape"):
        MfcwRadar().process(np.zeros((2, 512), np.complex64))


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("n_frequencies", dict(n_frequencies=1)),
        ("n_frequencies", dict(n_frequencies=2, mode="adaptive")),
        ("frequency_step_hz", dict(frequency_step_hz=2e6)),  # c / 2df = 75 m < 150 m
        ("dwell_s", dict(dwell_s=5e-7)),  # shorter than the 1 us round trip
        ("dwell_s", dict(dwell_s=2e-5)),  # +-16 m/s unambiguous < 60 m/s
        ("max_targets_per_peak", dict(max_targets_per_peak=3)),
        ("mode", dict(mode="sometimes")),
        ("variation_rule", dict(variation_rule="xor")),
        ("variation_fraction", dict(variation_fraction=0.0)),
        ("fov_deg", dict(fov_deg=0.0)),
        ("false_alarm_probability", dict(false_alarm_probability=0.5)),
        ("noise_figure_db", dict(noise_figure_db=float("nan"))),
        ("n_samples", dict(n_samples=8)),
    ],
)
def test_bad_settings_raise_naming_the_field(field, kwargs):
    with pytest.raises(ValueError, match=field):
        MfcwConfig(**kwargs)


def test_unambiguous_range_and_speed_follow_from_the_settings():
    cfg = MfcwConfig()
    assert cfg.unambiguous_range_m == pytest.approx(C_MPS / 1.5e6)
    assert cfg.max_unambiguous_speed_mps > 60.0
    assert cfg.speed_resolution_mps(3) < 1.0


def test_tone_crb_matches_the_single_tone_formula():
    for m in (2, 3, 5):
        snr = 1000.0
        got = tone_crb(np.array([0.7]), np.array([math.sqrt(snr) * np.exp(0.3j)]), m, 1.0)
        assert got[0] == pytest.approx(math.sqrt(6.0 / (snr * m * (m * m - 1))), rel=1e-9)


def test_range_is_ambiguous_beyond_c_over_2df_as_documented():
    """A big target past the unambiguous range folds back (the two-frequency CW ghost)."""
    radar = MfcwRadar(MfcwConfig(rcs_fluctuation_db=0.0))
    r_unamb = radar.config.unambiguous_range_m
    dets = radar.observe(Scene([Target(r_unamb + 30.0, 0.0, -5.0, 0.0, 40.0)]),
                         np.random.default_rng(0))
    assert len(dets) == 1 and dets.range_m[0] == pytest.approx(30.0, abs=1.0)


def test_range_only_tracks_reach_the_observation_with_their_beams_bound_only():
    from env.observation import decode, tracks_to_observation
    from radar.tracking import Tracks

    n = 2
    z = np.zeros(n)
    tracks = Tracks(
        id=np.arange(n), x=np.array([40.0, 5.0]), y=z, vx=np.array([-20.0, -10.0]), vy=z,
        range_m=np.array([40.0, 5.0]), range_rate_mps=np.array([-20.0, -10.0]),
        azimuth_rad=z, dtheta_dr=z, age=np.ones(n, int), hits=np.ones(n, int),
        misses=np.zeros(n, int), confirmed=np.ones(n, bool), has_azimuth=np.zeros(n, bool),
        covariance=np.zeros((n, 4, 4)))
    beam = math.radians(MfcwConfig().fov_deg)
    t = decode(tracks_to_observation(tracks, 20.0, 0.0, k=2, no_angle_bound_rad=beam)).tracks
    order = np.argsort(t["range"])
    assert np.all(t["angle_valid"] == 0.0)
    # Not "dead ahead": |y| is only known to be within R sin(beam) (0.87 m at 5 m, 6.9 m at 40 m).
    assert t["lateral_offset"][order] == pytest.approx([5.0 * math.sin(beam),
                                                        40.0 * math.sin(beam)], rel=1e-5)
    assert np.all(t["azimuth"] == pytest.approx(beam))
    nothing_known = decode(tracks_to_observation(tracks, 20.0, 0.0, k=2)).tracks
    assert np.all(nothing_known["lateral_offset"] == nothing_known["range"])
    with pytest.raises(ValueError, match="no_angle_bound_rad"):
        tracks_to_observation(tracks, 20.0, 0.0, no_angle_bound_rad=0.0)


def test_an_fmcw_interferer_leaves_impulses_the_model_says_and_mitigation_removes_them():
    from radar.cw_doppler import KT0_DBM_PER_HZ, cw_interference
    from radar.faults import Interferer, RadarFaults

    itf = Interferer(range_m=30.0)
    radar = MfcwRadar(faults=RadarFaults(interferers=(itf,)))
    cfg = radar.config
    x = cw_interference(radar.plan(3), (itf,), cfg.link, math.radians(cfg.fov_deg), 4,
                        np.random.default_rng(0))
    hits = np.abs(x) > 0
    # One crossing per ramp over the whole record, each in the one channel then listening.
    assert hits.sum(axis=(1, 2)) == pytest.approx(radar.plan(3).record_s / itf.period_s, abs=1)
    p = itf.received_power_w(C_MPS / cfg.carrier_hz, cfg.antenna_gain_dbi,
                             cfg.system_loss_db / 2)
    kt0f = 10 ** ((KT0_DBM_PER_HZ + cfg.noise_figure_db - 30) / 10)
    expected = p / (kt0f * itf.slope_hz_per_s * cfg.dwell_s)
    assert np.abs(x[hits]) ** 2 == pytest.approx(expected, rel=0.05)
    # In the loop: unmitigated, the impulses flood the Doppler spectrum with false
    # peaks; repaired (the default), the car is found every cycle and nothing else.
    car = Scene([Target(x=30.0, y=0.0, vx=-15.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)])
    for mitigation, min_pd, max_ghosts in (("off", 0.0, math.inf), ("interpolate", 1.0, 0.1)):
        r = MfcwRadar(MfcwConfig(interference_mitigation=mitigation),
                      faults=RadarFaults(interferers=(itf,)))
        rng = np.random.default_rng(1)
        found = ghosts = 0
        for _ in range(8):
            d = r.observe(car, rng)
            ok = (np.abs(d.range_m - 30.0) < 1.5) & (np.abs(d.range_rate_mps + 15.0) < 0.5)
            found += bool(ok.any())
            ghosts += int(np.count_nonzero(~ok))
        if mitigation == "off":
            assert ghosts / 8 > 10.0
        else:
            assert found / 8 >= min_pd and ghosts / 8 <= max_ghosts


def test_mitigation_leaves_a_cw_frame_without_interference_unchanged():
    scene = Scene([Target(x=8.0, y=0.0, vx=-10.0, vy=0.0, rcs_dbsm=20.0, width_m=1.8)])
    off = MfcwRadar(MfcwConfig(interference_mitigation="off"))
    sig = off.synthesize([scene] * 3, np.random.default_rng(2))
    for a, b in zip(off.process(sig), MfcwRadar().process(sig), strict=True):
        assert np.array_equal(a.range_m, b.range_m) and np.array_equal(a.snr_db, b.snr_db)


def test_the_env_encodes_a_range_only_track_with_its_radars_beam_bound():
    """The MFCW radar's beam (fov_deg) reaches the observation: a range-only track's
    azimuth field is the beam's half-angle, not the encoder's 90 deg default."""
    import gymnasium as gym

    from env.observation import decode

    env = gym.make("env:RadarBrake-v0", scenario="CCRs_30kph_100pct", radar="mfcw").unwrapped
    env.reset(seed=0)
    beam = env.radar.half_field_of_view_rad
    assert beam == pytest.approx(math.radians(env.radar.config.fov_deg))
    azimuths = []
    for _ in range(40):
        obs, *_ = env.step(np.zeros(1, np.float32))
        t = decode(obs).tracks
        live = t["present"] > 0.5
        assert np.all(t["angle_valid"][live] == 0.0)
        azimuths += list(t["azimuth"][live])
    assert azimuths, "no track in 2 s of CCRs 30 km/h"
    assert azimuths == pytest.approx([beam] * len(azimuths), rel=1e-5)


def test_a_coasting_range_only_track_is_not_bounded_by_the_beam():
    """Only a detection this cycle lies inside the beam; a track that missed this cycle
    may have left it sideways (a car passed in the next lane), so nothing is known."""
    from env.observation import decode, tracks_to_observation
    from radar.tracking import Tracks

    n = 2
    z = np.zeros(n)
    tracks = Tracks(
        id=np.arange(n), x=np.array([5.0, 6.0]), y=z, vx=np.array([-20.0, -20.0]), vy=z,
        range_m=np.array([5.0, 6.0]), range_rate_mps=np.array([-20.0, -20.0]),
        azimuth_rad=z, dtheta_dr=z, age=np.full(n, 5), hits=np.full(n, 5),
        misses=np.array([0, 1]), confirmed=np.ones(n, bool), has_azimuth=np.zeros(n, bool),
        covariance=np.zeros((n, 4, 4)))
    beam = math.radians(MfcwConfig().fov_deg)
    t = decode(tracks_to_observation(tracks, 20.0, 0.0, k=2, no_angle_bound_rad=beam)).tracks
    by_range = dict(zip(t["range"].round(3), t["azimuth"], strict=True))
    assert by_range[5.0] == pytest.approx(beam)  # detected now: within the beam
    assert by_range[6.0] == pytest.approx(math.pi / 2)  # coasting: anywhere
