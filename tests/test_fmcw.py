"""FMCW-DBF radar: physics of the signal, accuracy, pairing, splitting, false alarms, validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radar import (
    FmcwDbfConfig,
    FmcwDbfRadar,
    Scene,
    Target,
    fmcw,
    fmcw_kernels,
    make_radar,
    radar_names,
    testing,
)
from radar.fmcw import batch_scatterers

RADAR = FmcwDbfRadar()


def point_at(range_m, azimuth_deg, closing_mps, snr_db, radar=RADAR):
    """A point target whose detection SNR (on a bin and a beam) is ``snr_db``."""
    az = math.radians(azimuth_deg)
    rcs = 10.0 + snr_db - float(radar.point_target_snr_db(range_m, 10.0))
    return Target(
        x=range_m * math.cos(az), y=range_m * math.sin(az),
        vx=-closing_mps * math.cos(az), vy=-closing_mps * math.sin(az), rcs_dbsm=rcs,
    )


def test_defaults_are_the_patent_figures_and_the_documented_choices():
    cfg = RADAR.config
    assert RADAR.beam_angles_deg.size == 41
    assert RADAR.beam_angles_deg[0] == -10.0 and RADAR.beam_angles_deg[-1] == 10.0
    assert cfg.n_samples == 128 and cfg.sample_rate_hz == 200e3 and cfg.n_channels == 8
    assert cfg.bin_hz == pytest.approx(1562.5)
    assert cfg.range_to_beat_hz(100.0) == pytest.approx(60e3, rel=1e-3)
    # 95 m at 30 m/s closing stays inside the 77 kHz anti-alias cut.
    assert cfg.range_to_beat_hz(95.0) + cfg.speed_to_doppler_hz(30.0) < cfg.anti_alias_cutoff_hz
    # Two cars 2 m apart at 50 m are closer than a beam width: one group.
    assert math.degrees(2 * math.atan(1.0 / 50.0)) < RADAR.beamwidth_deg
    assert RADAR.point_target_snr_db(50.0, 10.0) == pytest.approx(30.0, abs=0.5)
    assert RADAR.cycle_time_s == pytest.approx(1.28e-3)
    assert "fmcw_dbf" in radar_names()


def test_signal_shape_dtype_and_noise_floor():
    rng = np.random.default_rng(0)
    sig = RADAR.synthesize(Scene(), rng)
    assert sig.shape == (2, 8, 128) and sig.dtype == np.complex64
    batch = RADAR.synthesize([Scene()] * 20, rng)
    assert batch.shape == (20, 2, 8, 128)
    assert np.mean(np.abs(batch) ** 2) == pytest.approx(RADAR.noise_power, rel=0.03)


def test_beats_follow_geometry_up_fr_minus_fd_down_fr_plus_fd():
    rng = np.random.default_rng(1)
    t = Target(x=60.0, y=0.0, vx=-20.0, vy=0.0, rcs_dbsm=30.0)
    sig = RADAR.synthesize(Scene([t]), rng)
    cfg = RADAR.config
    fr, fd = cfg.range_to_beat_hz(60.0), cfg.speed_to_doppler_hz(20.0)
    freqs = np.fft.fftfreq(cfg.n_samples, 1.0 / cfg.sample_rate_hz)
    for interval, expected in ((0, fr - fd), (1, fr + fd)):
        spec = np.abs(np.fft.fft(sig[interval], axis=-1)).sum(axis=0)
        assert abs(freqs[np.argmax(spec)] - expected) <= cfg.bin_hz
    # Equal phase steps across the array for an echo on boresight: equal phases.
    spec = np.fft.fft(sig[0], axis=-1)[:, np.argmax(np.abs(np.fft.fft(sig[0, 0])))]
    assert np.ptp(np.angle(spec * np.conj(spec[0]))) < 0.2


def test_amplitude_follows_the_radar_equation():
    rng = np.random.default_rng(2)
    near = RADAR.observe(Scene([Target(25.0, 0.0, 0.0, 0.0, 10.0)]), rng)
    far = RADAR.observe(Scene([Target(50.0, 0.0, 0.0, 0.0, 10.0)]), rng)
    assert near.snr_db[0] - far.snr_db[0] == pytest.approx(40 * math.log10(2.0), abs=1.0)
    assert far.snr_db[0] == pytest.approx(RADAR.point_target_snr_db(50.0, 10.0), abs=1.0)


def test_outside_the_field_of_view_or_beyond_max_range_is_not_seen():
    rng = np.random.default_rng(3)
    beyond = Target(x=130.0, y=0.0, vx=0.0, vy=0.0, rcs_dbsm=40.0)
    aside = Target(x=30.0 * math.cos(math.radians(20)), y=30.0 * math.sin(math.radians(20)),
                   vx=0.0, vy=0.0, rcs_dbsm=40.0)
    sig = RADAR.synthesize(Scene([beyond, aside]), rng)
    assert np.mean(np.abs(sig) ** 2) == pytest.approx(RADAR.noise_power, rel=0.15)
    assert len(RADAR.process(sig)) == 0


@settings(max_examples=25, deadline=None)
@given(
    range_m=st.floats(5.0, 95.0),
    azimuth_deg=st.floats(-9.0, 9.0),
    closing=st.floats(-30.0, 30.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_point_target_anywhere_in_view_is_measured_finely(range_m, azimuth_deg, closing, seed):
    target = point_at(range_m, azimuth_deg, closing, snr_db=30.0)
    table = testing.assert_detects(
        RADAR, Scene([target]), np.random.default_rng(seed),
        range_tol=0.25, rate_tol=0.3, azimuth_tol=math.radians(0.3),
    )
    assert RADAR.observe(Scene([target]), np.random.default_rng(seed)).snr_db[0] >= 29.0
    assert len(table.matches) == 1


def _swap_scene():
    """A car moving with the ego (zero relative speed) at 40 m on the boresight, and a
    fixed roadside object at 30 m, 5.7 deg left, closing at the ego's 20 m/s: the
    object's beat is below the car's in the up interval and above it in the down one."""
    car = Target(x=40.0, y=0.0, vx=0.0, vy=0.0, rcs_dbsm=10.0)
    post = Target(x=30.0, y=3.0, vx=-20.0, vy=0.0, rcs_dbsm=10.0)
    return Scene([car, post])


def test_beats_of_the_swap_scene_really_swap_order():
    cfg = RADAR.config
    car, post = _swap_scene().targets
    up = [cfg.range_to_beat_hz(t.range_m) + cfg.speed_to_doppler_hz(t.range_rate_mps)
          for t in (car, post)]
    down = [cfg.range_to_beat_hz(t.range_m) - cfg.speed_to_doppler_hz(t.range_rate_mps)
            for t in (car, post)]
    assert (up[0] > up[1]) and (down[0] < down[1])


def test_angle_pairing_gets_the_swap_right_and_frequency_order_does_not():
    scene = _swap_scene()
    tol = dict(range_tol=0.5, rate_tol=0.5, azimuth_tol=math.radians(0.5))
    by_angle = FmcwDbfRadar(FmcwDbfConfig(pairing="angle"))
    by_order = FmcwDbfRadar(FmcwDbfConfig(pairing="frequency_order"))
    swapped = 0
    for seed in range(10):
        testing.assert_detects(by_angle, scene, np.random.default_rng(seed), **tol)
        table = testing.match_detections(
            scene, by_order.observe(scene, np.random.default_rng(seed)), **tol)
        swapped += len(table.missed) == 2 and len(table.ghosts) == 2
    # Frequency order pairs the swap wrongly (2 ghosts for 2 targets) in ~97 % of noise
    # draws (58 of 60 seeds); an unlucky draw can lose one echo instead.
    assert swapped >= 9


def test_two_cars_abreast_are_one_group_split_into_two_detections():
    rng = np.random.default_rng(4)
    lam = RADAR.config.wavelength_m
    trials, good = 60, 0
    scenes = []
    for _ in range(trials):
        # A random sub-wavelength offset gives a random relative phase of the echoes.
        dx = rng.uniform(0.0, lam / 2)
        scenes.append(Scene([Target(50.0, 1.0, -5.0, 0.0, 10.0),
                             Target(50.0 + dx, -1.0, -5.0, 0.0, 10.0)]))
    for scene, dets in zip(scenes, RADAR.observe_batch(scenes, rng), strict=True):
        table = testing.match_detections(scene, dets, range_tol=1.0, rate_tol=1.0,
                                         azimuth_tol=math.radians(1.0))
        good += table.ok
    assert good / trials >= 0.9
    # The intermediate products show one wide group per interval, split in two.
    dets, inter = RADAR.process(RADAR.synthesize(scenes[0], rng), return_intermediate=True)
    live = [g for g in inter.groups if not g.sidelobe]
    assert {g.interval for g in live} == {"up", "down"}
    assert all(g.split for g in live if g.level_db > 20)
    assert len(inter.pairs) == 2 == len(dets)


def test_empty_scene_false_alarm_rate_is_at_most_the_configured_one():
    pfa = 1e-3
    radar = FmcwDbfRadar(FmcwDbfConfig(pfa=pfa))
    rng = np.random.default_rng(5)
    frames = 60
    dets, inter = radar.process(radar.synthesize([Scene()] * frames, rng),
                                return_intermediate=True)
    cells = sum(i.power_db_up.size + i.power_db_down.size for i in inter)
    exceed = sum(int((i.power_db_up > i.threshold_db).sum() + (i.power_db_down > i.threshold_db)
                     .sum()) for i in inter)
    peaks = sum(len(i.peaks_up) + len(i.peaks_down) for i in inter)
    # The threshold is calibrated: exceedances near pfa (not just below), peaks at most that.
    assert 0.75 * pfa <= exceed / cells <= 1.25 * pfa
    assert peaks / cells <= 1.1 * pfa
    assert sum(len(d) for d in dets) / frames <= 0.2
    # At the default pfa an empty scene hardly ever yields a detection.
    assert sum(len(d) for d in RADAR.observe_batch([Scene()] * 100, rng)) <= 2


@pytest.mark.parametrize(
    "field, value",
    [
        ("pfa", 0.0),
        ("n_channels", 1),
        ("pairing", "nearest"),
        ("noise_figure_db", float("nan")),
        ("max_range_m", 200.0),  # its beat would exceed the anti-alias cut
        ("element_spacing_wavelengths", 4.0),  # a grating lobe would enter the field of view
        ("edge_drop_db", -1.0),
        ("n_samples", 12.5),
    ],
)
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        FmcwDbfConfig(**{field: value})
    with pytest.raises(ValueError, match=field):
        make_radar("fmcw_dbf", **{field: value})


def test_bad_inputs_are_refused():
    rng = np.random.default_rng(6)
    with pytest.raises(ValueError, match="scene"):
        RADAR.observe([Target(10, 0, 0, 0, 0)], rng)
    with pytest.raises(ValueError, match="rng"):
        RADAR.observe(Scene(), 0)
    with pytest.raises(ValueError, match="dimensions"):
        RADAR.process(np.zeros((8, 128), np.complex64))
    with pytest.raises(ValueError, match="config"):
        FmcwDbfRadar({"pfa": 1e-3})


def test_batch_and_single_agree():
    scenes = [Scene([point_at(30.0 + 10 * i, -6.0 + 3 * i, 5.0 * i, 30.0)]) for i in range(4)]
    batch = RADAR.synthesize(scenes, np.random.default_rng(7))
    single = RADAR.synthesize(scenes[0], np.random.default_rng(7))
    np.testing.assert_array_equal(batch[0], single)
    dets = RADAR.process(batch)
    for i, d in enumerate(dets):
        one = RADAR.process(batch[i])
        np.testing.assert_allclose(d.range_m, one.range_m, atol=1e-6)
        np.testing.assert_allclose(d.range_rate_mps, one.range_rate_mps, atol=1e-6)
        np.testing.assert_allclose(d.azimuth_rad, one.azimuth_rad, atol=1e-8)
    obs = RADAR.observe_batch(scenes, np.random.default_rng(7))
    np.testing.assert_allclose(obs[0].range_m, RADAR.observe(scenes[0],
                               np.random.default_rng(7)).range_m)


def test_batch_scatterers_are_the_scenes_scatterers():
    scenes = [Scene([Target(30, 2, -3, 0.5, 10, width_m=1.8), Target(50, -4, 0, 0, 0)]), Scene(),
              Scene([Target(12, 1, 1, 0, 5, width_m=0.7)])]
    frame, r, rate, az, rcs, elev, fluct = batch_scatterers(scenes)
    # Return centres at the mount height: slant range is ground range, elevation zero.
    np.testing.assert_allclose(elev, 0.0)
    # The wide cars' face scatterers fluctuate; their dominant one and the point are steady.
    np.testing.assert_array_equal(fluct, [True] * 5 + [False, False] + [True] * 3 + [False])
    for i, sc in enumerate(scenes):
        ref = sc.scatterers()
        sel = frame == i
        np.testing.assert_allclose(r[sel], ref.range_m)
        np.testing.assert_allclose(rate[sel], ref.range_rate_mps)
        np.testing.assert_allclose(az[sel], ref.azimuth_rad)
        np.testing.assert_allclose(rcs[sel], ref.rcs_m2)


def test_noise_setting_reaches_the_detection_snr():
    loud = make_radar("fmcw_dbf", noise_figure_db=20.0)
    target = Scene([Target(40.0, 0.0, 0.0, 0.0, 10.0)])
    a = RADAR.observe(target, np.random.default_rng(8)).snr_db[0]
    b = loud.observe(target, np.random.default_rng(8)).snr_db[0]
    assert a - b == pytest.approx(6.0, abs=1.0)


def test_intermediate_products_describe_the_frame():
    rng = np.random.default_rng(9)
    scene = Scene([point_at(40.0, 3.0, 10.0, 30.0)])
    dets, inter = RADAR.process(RADAR.synthesize(scene, rng), return_intermediate=True)
    assert inter.power_db_up.shape == inter.power_db_down.shape == (41, inter.beat_hz.size)
    assert inter.beat_hz.max() <= RADAR.config.anti_alias_cutoff_hz
    (pu, pd), = inter.pairs
    up, down = inter.echoes[pu], inter.echoes[pd]
    assert up.interval == "up" and down.interval == "down"
    cfg = RADAR.config
    assert up.beat_hz == pytest.approx(cfg.range_to_beat_hz(40.0) - cfg.speed_to_doppler_hz(10.0),
                                       abs=50.0)
    group = inter.groups[up.group]
    assert group.typical_angle_deg == pytest.approx(3.0, abs=0.5)
    assert group.left_edge_deg < 3.0 < group.right_edge_deg
    assert group.width_deg == pytest.approx(RADAR.beamwidth_deg, abs=0.5)
    assert len(inter.peaks_up) >= 3  # the echo shows in several adjacent beams


def test_wrong_frame_shape_and_unresolving_sweep_are_refused():
    # Issue 12: a wrong-shape signal gave a numpy broadcast error; a 1 Hz sweep was accepted.
    for shape in [(2, 8, 64), (2, 4, 128), (3, 8, 128), (5, 2, 8, 100)]:
        with pytest.raises(ValueError, match=r"shape \(2 intervals, n_channels = 8"):
            RADAR.process(np.zeros(shape, np.complex64))
    with pytest.raises(ValueError, match="sweep_width_hz = 1.0 gives a range resolution"):
        FmcwDbfConfig(sweep_width_hz=1.0)
    with pytest.raises(ValueError, match="min_range_m"):
        FmcwDbfConfig(min_range_m=100.0)
    cfg = FmcwDbfConfig()
    assert cfg.min_range_m == 1.5
    # The default array's far-field distance 2 D^2 / lambda is about that.
    aperture = (cfg.n_channels - 1) * cfg.element_spacing_wavelengths * cfg.wavelength_m
    assert 2.0 * aperture**2 / cfg.wavelength_m == pytest.approx(cfg.min_range_m, rel=0.05)


def _tones(nus, us, amps, radar=RADAR):
    """Noise-free samples (1, K, N) of echoes at beats nus (cycles per sample) and sin(angle) us."""
    elem, t = radar._elem, np.arange(radar.config.n_samples) - (radar.config.n_samples - 1) / 2
    x = sum(a * np.exp(2j * np.pi * np.outer(elem * u, np.ones_like(t)))
            * np.exp(2j * np.pi * nu * t)[None, :] for nu, u, a in zip(nus, us, amps, strict=True))
    return x.astype(np.complex64)[None]


def test_compiled_refinement_finds_a_noise_free_tone_exactly():
    # Starts 0.3 bin and 0.3 deg off; the ML beat and angle of one echo are exact
    # (to complex64 rounding), its power is |amplitude|^2 and it leaves no residual.
    n, k = RADAR.config.n_samples, RADAR.config.n_channels
    nu, u = 0.2037, math.sin(math.radians(2.3))
    x = _tones([nu], [u], [3.0 - 4.0j])
    got_nu, got_u, amp2, resid, total, yh = fmcw_kernels.refine_groups(
        x, np.array([0]), np.array([nu + 0.3 / n]), np.array([math.sin(math.radians(2.0))]),
        RADAR._elem, np.arange(n) - (n - 1) / 2, RADAR._window, 0.25 / n, 0.25 / (k * 2.0))
    assert abs(got_nu[0] - nu) * n < 1e-5  # bins
    assert abs(math.degrees(math.asin(got_u[0]) - math.asin(u))) < 1e-4
    np.testing.assert_allclose(amp2[0], 25.0, rtol=1e-5)
    assert resid[0] <= 1e-5 * total[0]
    assert yh.shape == (1, k)


def test_compiled_group_fit_sorts_groups_by_the_single_echo_test():
    # Three groups on one noise-free tone: a sidelobe (skipped: NaN, zero snapshot), a
    # narrow one that the single echo explains (kept, beat and angle exact), and the same
    # one wider than max_group_width_deg (split suspect); a fourth whose map peak is far
    # below its refined power is leakage (dropped).
    cfg, n, k = RADAR.config, RADAR.config.n_samples, RADAR.config.n_channels
    nu, u = 0.2037, math.sin(math.radians(2.3))
    x = _tones([nu], [u], [3.0 - 4.0j])
    bin0 = int(np.argmin(np.abs(RADAR.beat_hz - nu * cfg.sample_rate_hz)))
    ones = np.ones(4, np.int64)
    lp = np.tile(np.array([[1.0, 2.0, 1.0]], np.float32), (4, 1))
    s2 = RADAR.noise_power * float(np.sum(RADAR._window**2))
    g_nu, g_u, g_snr, status, y_all = fmcw_kernels.fit_groups(
        x, 0 * ones, 0 * ones, bin0 * ones, lp, np.full(4, 2.0), np.array([3.0, 3.0, 9.0, 3.0]),
        np.array([1e9, 1e9, 1e9, 1.0], np.float32), np.array([True, False, False, False]),
        RADAR.beat_hz, cfg.bin_hz, cfg.sample_rate_hz, RADAR._elem, np.arange(n) - (n - 1) / 2,
        RADAR._window, 0.25 / n, 0.25 / (k * 2.0), RADAR.processing_gain, RADAR.noise_power, s2,
        RADAR._res_threshold, 0.0, cfg.max_group_width_deg, 0.5 * RADAR.beamwidth_deg, 4.0)
    assert status.tolist() == [fmcw_kernels.GROUP_SIDELOBE, fmcw_kernels.GROUP_SINGLE,
                               fmcw_kernels.GROUP_SUSPECT, fmcw_kernels.GROUP_DROPPED]
    assert np.isnan(g_nu[0]) and np.isnan(g_snr[0]) and not np.any(y_all[0])
    assert abs(g_nu[1] - nu) * n < 1e-5
    assert abs(math.degrees(math.asin(g_u[1]) - math.asin(u))) < 1e-4
    np.testing.assert_allclose(g_snr[1], 25.0 * RADAR.processing_gain / RADAR.noise_power,
                               rtol=1e-5)
    assert np.any(y_all[1])

def test_compiled_split_beats_give_each_echo_its_own_beat():
    # Two echoes 2.5 deg apart, 0.4 bin apart in beat: with the other echo nulled,
    # each Newton search recovers its own beat from the group's common one.
    n = RADAR.config.n_samples
    nus = [0.1500, 0.1500 + 0.4 / n]
    us = np.sin(np.radians([-1.0, 1.5]))
    x = _tones(nus, us, [1.0, 0.8j])
    got = fmcw_kernels.split_beats(
        x, np.array([0]), us[None, :], np.array([np.mean(nus)]), RADAR._elem,
        np.arange(n) - (n - 1) / 2, np.arange(-3.0, 3.01, 0.5), 0.25 / n)
    np.testing.assert_allclose(got[0] * n, np.array(nus) * n, atol=1e-4)


def test_compiled_split_echoes_give_each_echo_of_a_split_its_own_beat_and_drop_leaks():
    # Two echoes 2.5 deg and 0.4 bin apart. Group 0 is split at them (each echo its own
    # beat, the beam width); group 1 holds one echo (the group's beat and width); group 2
    # none; group 3 is split but sits 2.5 bins off, so its echoes' beats are another
    # bin's and are dropped.
    n = RADAR.config.n_samples
    nus = [0.1500, 0.1500 + 0.4 / n]
    us = np.sin(np.radians([-1.0, 1.5]))
    x = _tones(nus, us, [1.0, 0.8j])
    centre = float(np.mean(nus))
    grp, nu, u, snr, width, split = fmcw_kernels.split_echoes(
        x, np.array([10, 11, 12, 13]), np.zeros(4, np.int64),
        np.array([centre, centre, centre, centre + 2.5 / n]), np.array([2, 1, 0, 2]),
        np.tile(us, (4, 1)), np.ones((4, 2)), np.array([5.0, 3.0, 3.0, 5.0]), 3.8,
        RADAR._elem, np.arange(n) - (n - 1) / 2, np.arange(-3.0, 3.01, 0.5), 0.25 / n,
        0.25 / (RADAR.config.n_channels * 2.0), 2, 0.25, 1.0, 2.0, 1.0,
        fmcw._SPLIT_TONE_GRID_BINS, fmcw._SPLIT_TONE_MIN_SEP_BINS, RADAR._tone_threshold,
        fmcw._SPLIT_TONE_MIN_FRACTION, fmcw._SPLIT_TONE_ANGLE_MIN_BINS,
        RADAR._tone_model_threshold, fmcw._SPLIT_TONE_MAX_CANCELLATION,
        fmcw._SPLIT_TONE_MAX_SHIFT_BINS, fmcw._SPLIT_TONE_MIN_COHERENCE,
        np.zeros(x.shape[0] + 1, np.int64), np.zeros(0))
    assert grp.tolist() == [10, 10, 11]
    np.testing.assert_allclose(nu[:2] * n, np.array(nus) * n, atol=1e-3)
    assert nu[2] == centre
    np.testing.assert_allclose(width, [3.8, 3.8, 3.0])
    assert split.tolist() == [True, True, False]
    np.testing.assert_allclose(snr[:2], [2.0, 2.0 * 0.64], rtol=1e-3)

def test_mixed_frames_match_the_truth():
    # A handful of frames of four well separated point targets at 30 dB: every target
    # once, within the tolerances of the single-target test (the compiled chain on
    # whole frames, batched and alone).
    rng = np.random.default_rng(21)
    scenes = []
    for _ in range(6):
        r = rng.uniform(10.0, 25.0)
        scenes.append(Scene([point_at(r, -7.0, 5.0, 30.0), point_at(r + 15.0, -2.0, -10.0, 30.0),
                             point_at(r + 35.0, 3.0, 15.0, 30.0),
                             point_at(r + 55.0, 7.5, 0.5, 30.0)]))
    noise = np.random.default_rng(5)
    signals = RADAR._synthesize_batch(scenes, noise)
    batch = RADAR.process(signals)
    for q, (scene, dets) in enumerate(zip(scenes, batch, strict=True)):
        table = testing.match_detections(scene, dets, range_tol=0.25, rate_tol=0.3,
                                         azimuth_tol=math.radians(0.3))
        assert len(table.matches) == 4 and not table.ghosts
        alone = RADAR.process(signals[q])
        np.testing.assert_allclose(np.sort(alone.range_m), np.sort(dets.range_m), atol=1e-6)


def test_grouping_with_a_beat_tolerance_still_measures_a_point_target():
    # group_tolerance_bins > 0 groups by connected components (scipy) and then runs
    # the same compiled statistics, refinement and pairing.
    radar = FmcwDbfRadar(FmcwDbfConfig(group_tolerance_bins=1))
    target = point_at(45.0, 3.0, 8.0, 30.0, radar=radar)
    testing.assert_detects(radar, Scene([target]), np.random.default_rng(4),
                           range_tol=0.25, rate_tol=0.3, azimuth_tol=math.radians(0.3))


def test_compiled_pairing_echoes_drop_repeats_and_sort_each_interval_by_frame():
    # Echoes of two frames, out of frame order; echo 3 repeats the stronger echo 0 (same
    # frame, interval, beat within tolerance and angle): it is dropped. Up and down runs
    # keep echo order within a frame.
    from radar import fmcw_pairing

    frame = np.array([1, 0, 1, 1, 0, 1])
    interval = np.array([0, 0, 1, 0, 1, 0])
    nu = np.array([0.10, 0.20, 0.11, 0.1001, 0.21, 0.30])
    u = np.sin(np.radians([1.0, -2.0, 1.0, 1.1, -2.0, 5.0]))
    snr = np.array([100.0, 50.0, 90.0, 10.0, 40.0, 1e-40])
    beat, ang, level_db, up, dn, cu, cd, su, sd = fmcw_pairing.pairing_echoes(
        frame, interval, nu, u, snr, 200e3, 2, 1500.0, 1.0)
    np.testing.assert_allclose(beat, nu * 200e3)
    np.testing.assert_allclose(ang, [1.0, -2.0, 1.0, 1.1, -2.0, 5.0])
    np.testing.assert_allclose(level_db[:5], 10.0 * np.log10(snr[:5]))
    assert level_db[5] == -300.0
    assert up.tolist() == [1, 0, 5] and dn.tolist() == [4, 2]
    assert cu.tolist() == [1, 2] and cd.tolist() == [1, 1]
    assert su.tolist() == [0, 1] and sd.tolist() == [0, 1]
