"""Radar faults and the interference model: settings, draws, physics limits, mitigation."""

import math

import numpy as np
import pytest

from radar.faults import (
    FAULT_PRESETS,
    FaultInjector,
    Interferer,
    RadarFaults,
    fault_preset,
    mirrored_scene,
    parse_fault_presets,
)
from radar.interference import (
    MitigationConfig,
    VictimRamp,
    chirp_crossings,
    crossing_burst,
    interference_row,
    mitigate,
)
from radar.scene import Scene, Target


# ------------------------------------------------------------------ settings
@pytest.mark.parametrize("kwargs, field", [
    ({"dropout_prob": 1.0}, "dropout_prob"),
    ({"dropout_prob": -0.1}, "dropout_prob"),
    ({"dropout_burst_cycles": 0}, "dropout_burst_cycles"),
    ({"blockage_db": -1.0}, "blockage_db"),
    ({"blockage_db": (0.0, 70.0)}, r"blockage_db\[1\]"),
    ({"blockage_db": ()}, "blockage_db"),
    ({"interferers": (3,)}, "interferers"),
    ({"multipath_ghost": 1}, "multipath_ghost"),
    ({"guardrail_y_m": 0.2}, "guardrail_y_m"),
    ({"noise_burst_prob": float("nan")}, "noise_burst_prob"),
    ({"frozen_frame_prob": 2.0}, "frozen_frame_prob"),
])
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"RadarFaults.{field}"):
        RadarFaults(**kwargs)


def test_interferer_validation_and_friis():
    with pytest.raises(ValueError, match="Interferer.range_m"):
        Interferer(range_m=0.0)
    with pytest.raises(ValueError, match="Interferer.period_s"):
        Interferer(chirp_s=50e-6, period_s=40e-6)
    near, far = Interferer(range_m=10.0), Interferer(range_m=20.0)
    lam = 3e8 / 76.5e9
    ratio = near.received_power_w(lam, 10.0) / far.received_power_w(lam, 10.0)
    assert ratio == pytest.approx(4.0)  # one way: 1 / R^2


def test_presets_and_dict_roundtrip():
    assert fault_preset("none").healthy
    assert not fault_preset("dropout30").healthy
    for name, f in FAULT_PRESETS.items():
        assert RadarFaults.from_dict(f.to_dict()) == f, name
    assert [n for n, _ in parse_fault_presets("none, dropout30,none")] == ["none", "dropout30"]
    with pytest.raises(ValueError, match="unknown radar fault preset 'dust'"):
        parse_fault_presets("none,dust")
    with pytest.raises(ValueError, match="no field"):
        RadarFaults.from_dict({"dropout": 0.3})


def test_channel_gain():
    assert np.allclose(RadarFaults(blockage_db=20.0).channel_gain(4), 0.1)
    g = RadarFaults(blockage_db=(0.0, 6.0)).channel_gain(2)
    assert g[0] == 1.0 and g[1] == pytest.approx(10 ** (-6 / 20), rel=1e-6)
    with pytest.raises(ValueError, match="channels"):
        RadarFaults(blockage_db=(0.0, 6.0)).channel_gain(8)


# ------------------------------------------------------------------ draws
def test_same_seed_same_faults_and_bursts():
    inj = FaultInjector(RadarFaults(dropout_prob=0.2, dropout_burst_cycles=4,
                                    noise_burst_prob=0.3))
    runs = []
    for _ in range(2):
        inj.reset()
        rng = np.random.default_rng(7)
        runs.append([inj.draw(3, rng) for _ in range(200)])
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a.dropped, b.dropped) and np.array_equal(a.noise_gain, b.noise_gain)
    drops = np.array([c.dropped for c in runs[0]])  # (cycles, slots)
    # Every loss lasts a whole burst of 4 cycles (runs can chain when a new burst starts at once).
    for s in range(3):
        col = np.r_[0, drops[:, s].astype(int), 0]
        starts, ends = np.flatnonzero(np.diff(col) == 1), np.flatnonzero(np.diff(col) == -1)
        lengths = ends - starts
        assert lengths.size > 3 and np.all(lengths[:-1] % 4 == 0)
    # The long-run loss share matches the Gilbert chain: p B / (1 + p (B - 1))... within noise.
    p, b = 0.2, 4
    assert drops.mean() == pytest.approx(p * b / (1 + p * b - p), abs=0.08)


def test_frozen_frame_repeats_previous_signal():
    inj = FaultInjector(RadarFaults(frozen_frame_prob=0.5))
    rng = np.random.default_rng(1)
    prev = None
    seen_frozen = False
    for k in range(40):
        cyc = inj.draw(2, rng)
        sig = np.full((2, 3), k, np.complex64)
        out = inj.freeze(sig, cyc)
        for i in range(2):
            if cyc.frozen[i]:
                seen_frozen = True
                assert np.array_equal(out[i], prev[i])
            else:
                assert np.all(out[i] == k)
        prev = out.copy()
    assert seen_frozen


def test_multipath_image():
    s = Scene([Target(x=40.0, y=0.0, vx=-5.0, vy=0.5, rcs_dbsm=10.0, width_m=1.8)])
    m = mirrored_scene(s, guardrail_y_m=-4.0, loss_db=6.0)
    assert len(m) == 2
    img = list(m)[1]
    assert (img.x, img.y, img.vy, img.rcs_dbsm) == (40.0, -8.0, -0.5, 4.0)
    assert img.range_m > list(s)[0].range_m
    beyond = Scene([Target(x=40.0, y=-6.0, vx=0.0, vy=0.0, rcs_dbsm=0.0)])
    assert len(mirrored_scene(beyond, -4.0, 6.0)) == 1


# ------------------------------------------------------------------ physics
def test_slow_crossing_passes_with_its_amplitude():
    # |alpha| tiny against B^2: the chirp passes the filter unchanged while in band.
    alpha, b = 1e6, 1e4  # B^2 / alpha = 100
    tau = np.linspace(-0.5 * b / alpha, 0.5 * b / alpha, 101)
    y = crossing_burst(tau, alpha, b, amplitude=2.0)
    assert np.allclose(np.abs(y), 2.0, rtol=0.1)
    far = crossing_burst(np.array([5 * b / alpha]), alpha, b, amplitude=2.0)
    assert abs(far[0]) < 0.2


def test_fast_crossing_energy_and_width():
    # A fast chirp (alpha = 7.4e12 Hz/s) through a 77 kHz filter: energy A^2 2B/|alpha|.
    alpha, b, a = 7.41e12, 77e3, 3.0
    fs = 2e6
    tau = np.arange(-200e-6, 200e-6, 1 / fs)
    y = crossing_burst(tau, alpha, b, a)
    energy = np.sum(np.abs(y) ** 2) / fs
    assert energy == pytest.approx(a**2 * 2 * b / alpha, rel=0.03)
    # sinc pulse: the peak is 2 B A / sqrt(|alpha|), half power within ~1/(2B).
    assert np.abs(y).max() == pytest.approx(2 * b * a / math.sqrt(alpha), rel=0.02)
    width = np.sum(np.abs(y) ** 2 > 0.5 * np.abs(y).max() ** 2) / fs
    assert 0.5 / (2 * b) < width < 1.5 / (2 * b)


def test_crossings_of_a_chirp_train():
    victim = VictimRamp(f_start_hz=76.5e9 - 28.8e6, slope_hz_per_s=57.6e6 / 0.64e-3,
                        t_start_s=-0.64e-3)
    tc = chirp_crossings(victim, 0.64e-3, 76.2e9, 600e6 / 40e-6, 40e-6, 50e-6, t0_s=3e-6)
    # one crossing per interferer ramp whose sweep covers the victim's frequency: 640/50
    assert 12 <= tc.size <= 13
    assert np.all(np.diff(tc) == pytest.approx(50e-6, rel=0.01))
    assert np.all((tc >= -0.64e-3) & (tc < 0.0))
    # An interferer far out of band never crosses.
    assert chirp_crossings(victim, 0.64e-3, 77.5e9, 100e6 / 40e-6, 40e-6, 50e-6, 0.0).size == 0


def _victim_row(rng, amplitude, n=128):
    victim = VictimRamp(76.5e9 - 28.8e6, 57.6e6 / 0.64e-3, -0.64e-3)
    return interference_row(victim, 200e3, n, 77e3, amplitude, 76.2e9, 600e6 / 40e-6, 40e-6,
                            50e-6, float(rng.uniform(0, 50e-6)), rng)


def test_interference_raises_floor_and_mitigation_restores_it():
    rng = np.random.default_rng(3)
    n, k, rows = 128, 8, 200
    noise_power = 1.0
    window = np.hanning(n)
    floors = {"clean": [], "hit": [], "zero": [], "taper": [], "interpolate": []}
    for _ in range(rows):
        noise = (rng.standard_normal((k, n)) + 1j * rng.standard_normal((k, n))) * math.sqrt(0.5)
        burst = _victim_row(rng, amplitude=300.0, n=n)
        steer = np.exp(2j * np.pi * np.arange(k) * 0.1)
        hit = noise + steer[:, None] * burst[None, :]
        for key, sig in (("clean", noise), ("hit", hit)):
            floors[key].append(np.median(np.abs(np.fft.fft(sig * window, axis=-1)) ** 2))
        for method, cfg in _MITIGATIONS.items():
            cleaned, frac = mitigate(hit.astype(np.complex64), cfg)
            assert cleaned.dtype == np.complex64 and 0.0 < frac < 0.8
            floors[method].append(np.median(np.abs(np.fft.fft(cleaned * window, axis=-1)) ** 2))
    clean = np.mean(floors["clean"])
    raised_db = 10 * np.log10(np.mean(floors["hit"]) / clean)
    assert raised_db > 10.0  # the bursts raise the whole range floor
    # Mitigation brings the floor back to within +2 dB of the clean one (zeroing
    # also removes the noise of the suppressed samples, so the floor can fall below);
    # cancelling the bursts' tails and interpolating brings it within 1 dB.
    for method in ("zero", "taper"):
        back_db = 10 * np.log10(np.mean(floors[method]) / clean)
        assert -6.0 < back_db < 2.0, (method, back_db)
    back_db = 10 * np.log10(np.mean(floors["interpolate"]) / clean)
    assert -3.0 < back_db < 1.0, back_db  # the filled samples carry no noise: a little below
    assert noise_power == 1.0


_MITIGATIONS = {
    "zero": MitigationConfig(method="zero"),
    "taper": MitigationConfig(method="taper"),
    # the 77 kHz cut-off at 200 kHz sampling: the burst is sinc(0.77 n)
    "interpolate": MitigationConfig(method="interpolate", pulse_bandwidth=0.77),
}


def test_interpolation_without_a_burst_returns_the_samples_unchanged():
    rng = np.random.default_rng(12)
    n, k = 128, 8
    tone = 30.0 * np.exp(2j * np.pi * (3 / n * np.arange(n)[None, :] + 0.1 * np.arange(k)[:, None]))
    x = (tone + (rng.standard_normal((20, k, n)) + 1j * rng.standard_normal((20, k, n)))
         * math.sqrt(0.5)).astype(np.complex64)
    out, frac = mitigate(x, _MITIGATIONS["interpolate"])
    assert out is x and np.all(frac == 0)  # a strong near echo flags nothing


def test_mitigation_leaves_clean_noise_alone():
    rng = np.random.default_rng(4)
    x = ((rng.standard_normal((50, 8, 128)) + 1j * rng.standard_normal((50, 8, 128)))
         * math.sqrt(0.5)).astype(np.complex64)
    cleaned, frac = mitigate(x, MitigationConfig(method="zero"))
    assert frac.mean() < 1e-3
    off, frac_off = mitigate(x, MitigationConfig())
    assert off is x and np.all(frac_off == 0)
    with pytest.raises(ValueError, match="MitigationConfig.method"):
        MitigationConfig(method="clip")


# ------------------------------------------------------------------ in the radars
from radar import DualAntennaRadar, FmcwDbfConfig, FmcwDbfRadar, KalmanTracker, MfcwRadar  # noqa: E402
from radar.registry import make_radar  # noqa: E402

_CAR = Scene([Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0)])


def _snr_and_count(radar, n=30, seed=0):
    rng = np.random.default_rng(seed)
    snr, count = [], []
    for _ in range(n):
        d = radar.observe(_CAR, rng)
        hit = np.abs(d.range_m - 40.0) < 1.5
        count.append(len(d.range_m))
        if hit.any():
            snr.append(d.snr_db[hit].max())
    return (np.mean(snr) if snr else None), len(snr) / n, np.mean(count)


def test_blockage_of_x_db_lowers_snr_by_x_db():
    healthy, _, _ = _snr_and_count(FmcwDbfRadar())
    for x in (6.0, 12.0):
        blocked, pd, _ = _snr_and_count(FmcwDbfRadar(faults=RadarFaults(blockage_db=x)))
        assert pd == 1.0
        assert healthy - blocked == pytest.approx(x, abs=0.5)


def test_interferer_blinds_its_beam_and_mitigation_restores_detection():
    itf = RadarFaults(interferers=(Interferer(range_m=30.0),))
    _, pd_off, _ = _snr_and_count(
        FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="off"), faults=itf))
    _, pd_zero, n_zero = _snr_and_count(
        FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="zero"), faults=itf))
    _, pd_on, n_on = _snr_and_count(FmcwDbfRadar(faults=itf))  # the default: interpolate
    _, pd_healthy, n_healthy = _snr_and_count(FmcwDbfRadar())
    assert pd_healthy == 1.0
    assert pd_off < 0.3  # the raised floor masks the car in the interferer's beam
    assert pd_zero > 0.7 and n_zero < 3.0
    assert pd_on >= 0.95 and n_on <= n_healthy + 0.2


def test_strong_echoes_through_bursts_make_no_ghosts_once_cancelled_and_interpolated():
    # A car in lane at 40 m and a stronger one in the next lane at 12 m, with an
    # interferer 15 m ahead. Zeroing the bursts windows every echo periodically (a gap
    # every 10 samples): replicas and sidelobes that pair into ghosts. Cancelling the
    # bursts and interpolating the gaps leaves a third as many (0.25 against 0.9 per
    # frame, mostly mispaired beats), and the car is seen every cycle.
    faults = RadarFaults(interferers=(Interferer(range_m=15.0),))
    synth = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="off"), faults=faults)
    rng = np.random.default_rng(14)
    ranges = 40.0 + rng.uniform(-1.0, 1.0, 20)
    sig = synth.synthesize([Scene([Target(r, 0.0, -20.0, 0.0, rcs_dbsm=10.0, width_m=1.8),
                                   Target(12.0, 3.5, -20.0, 0.0, rcs_dbsm=15.0, width_m=1.8)])
                            for r in ranges], rng)
    out = {}
    for method in ("zero", "interpolate"):
        dets = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation=method)).process(sig)
        hits = ghosts = 0
        for d, r in zip(dets, ranges, strict=True):
            rate_ok = np.abs(d.range_rate_mps + 20.0) < 0.5
            car = (np.abs(d.range_m - r) < 1.5) & rate_ok
            hits += bool(car.any())
            ghosts += int(np.count_nonzero(~car & ~((np.abs(d.range_m - 12.5) < 1.5) & rate_ok)))
        out[method] = (hits / len(dets), ghosts / len(dets))
    assert out["zero"][1] >= 0.5  # the gaps' ghosts: the test can fail
    assert out["interpolate"][0] >= 0.95 and out["interpolate"][1] <= 0.3, out


def test_default_mitigation_costs_nothing_without_interference():
    scenes = [Scene([Target(x=4.0 + i, y=0.3, vx=-8.0, vy=0.0, rcs_dbsm=20.0, width_m=2.0),
                     Target(x=40.0, y=3.5, vx=-20.0, vy=0.0, rcs_dbsm=10.0)]) for i in range(6)]
    off = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="off"))
    sig = off.synthesize(scenes, np.random.default_rng(13))
    for a, b in zip(off.process(sig), FmcwDbfRadar().process(sig), strict=True):
        for name in ("range_m", "range_rate_mps", "azimuth_rad", "snr_db"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)


def test_interference_raises_the_map_floor_where_the_model_says():
    itf = RadarFaults(interferers=(Interferer(range_m=30.0),))
    radar = FmcwDbfRadar(faults=itf)
    clean = FmcwDbfRadar()
    rng = np.random.default_rng(5)
    empty = Scene([])
    raised = np.mean([np.mean(np.abs(radar.synthesize(empty, rng)) ** 2) for _ in range(20)])
    base = np.mean([np.mean(np.abs(clean.synthesize(empty, rng)) ** 2) for _ in range(20)])
    # Sample power: thermal plus the bursts' energy, A^2 (2 B / |alpha|) per crossing.
    cfg = radar.config
    i = itf.interferers[0]
    a2 = i.received_power_w(cfg.wavelength_m, cfg.rx_gain_dbi, cfg.system_loss_db / 2) / (
        1.380649e-23 * 290.0 * cfg.sample_rate_hz)
    alpha = i.slope_hz_per_s - cfg.sweep_width_hz / cfg.interval_s
    per_crossing = a2 * 2 * cfg.anti_alias_cutoff_hz / abs(alpha) * cfg.sample_rate_hz
    crossings = cfg.interval_s / i.period_s  # per interval, every ramp crosses once
    expected = base + per_crossing * crossings / cfg.n_samples
    assert raised == pytest.approx(expected, rel=0.15)
    assert raised > 3 * base


def test_dropouts_reach_the_tracker_as_missed_cycles_and_tracks_coast():
    radar = FmcwDbfRadar(faults=RadarFaults(dropout_prob=0.3))
    tracker = KalmanTracker(dt=0.05)
    rng = np.random.default_rng(2)
    lost, confirmed_through = 0, 0
    x = 60.0
    for _ in range(120):
        x -= 0.25
        d = radar.observe(Scene([Target(x=x, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0)]), rng)
        tracks = tracker.update(d)
        if len(d.range_m) == 0:
            lost += 1
            if np.any(tracks.confirmed):
                confirmed_through += 1
    assert 20 < lost < 60
    assert confirmed_through >= lost - 5  # the track coasts through the lost cycles


def test_same_seed_same_faulty_signal_and_healthy_is_unchanged():
    f = RadarFaults(dropout_prob=0.2, blockage_db=3.0, noise_burst_prob=0.3,
                    interferers=(Interferer(),), multipath_ghost=True)
    a = FmcwDbfRadar(faults=f).synthesize([_CAR, _CAR], np.random.default_rng(9))
    b = FmcwDbfRadar(faults=f).synthesize([_CAR, _CAR], np.random.default_rng(9))
    assert np.array_equal(a, b)
    h1 = FmcwDbfRadar().synthesize(_CAR, np.random.default_rng(9))
    h2 = FmcwDbfRadar(faults=RadarFaults()).synthesize(_CAR, np.random.default_rng(9))
    assert np.array_equal(h1, h2)


def test_every_radar_takes_faults_and_says_what_it_cannot_model():
    for name in ("fmcw_dbf", "mfcw", "dual2f"):
        r = make_radar(name, faults=RadarFaults(blockage_db=6.0, dropout_prob=0.5))
        d = r.observe_batch([_CAR] * 4, np.random.default_rng(0))
        assert len(d) == 4
    for cls in (MfcwRadar, DualAntennaRadar):
        with pytest.raises(ValueError, match="per channel"):
            cls(faults=RadarFaults(blockage_db=(1.0, 2.0)))
    with pytest.raises(ValueError, match="faults must be a radar.RadarFaults"):
        FmcwDbfRadar(faults={"dropout_prob": 0.1})
    assert FmcwDbfRadar(faults=RadarFaults(frozen_frame_prob=0.1)).keeps_state
    assert not FmcwDbfRadar(faults=RadarFaults(dropout_prob=0.1)).keeps_state


def test_env_takes_radar_faults_and_shares_no_stateful_radar():
    import gymnasium as gym

    import env  # noqa: F401

    e = gym.make("env:RadarBrake-v0", scenario="CCRs_30kph_100pct",
                 radar_faults=RadarFaults(dropout_prob=0.5))
    obs, info = e.reset(seed=0)
    empty = 0
    for _ in range(40):
        obs, _, term, trunc, info = e.step(np.zeros(1, np.float32))
        empty += len(info["detections"].range_m) == 0
        assert np.all(np.isfinite(obs))
        if term or trunc:
            break
    assert empty >= 8  # about half the cycles are lost
    with pytest.raises(ValueError, match="radar_faults"):
        gym.make("env:RadarBrake-v0", radar_faults={"dropout_prob": 0.1})
    from env.radar_pool import RadarPool

    assert RadarPool("fmcw_dbf", faults=RadarFaults(frozen_frame_prob=0.2)).stateful
    assert not RadarPool("fmcw_dbf", faults=RadarFaults(dropout_prob=0.2)).stateful


def test_scenario_faults_reach_a_named_radar_and_refuse_an_instance():
    from env.radar_pool import RadarPool

    pool = RadarPool("fmcw_dbf")
    faulty = RadarFaults(blockage_db=6.0)
    assert pool.get(0.0, faulty).faults == faulty
    assert pool.get(0.0).faults.healthy
    fixed = RadarPool(FmcwDbfRadar())
    with pytest.raises(ValueError, match="radar built by name"):
        fixed.get(0.0, faulty)
