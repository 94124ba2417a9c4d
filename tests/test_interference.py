"""radar.interference: the compiled burst detector against its numpy reference form, and the
repair touching only the rows it flags."""

import math

import numpy as np
import pytest

from radar import FmcwDbfConfig, FmcwDbfRadar, Interferer, RadarFaults, Scene, Target
from radar.interference import (
    MitigationConfig,
    burst_flags_numpy,
    corrupted_samples,
    mitigate,
    reconstruct,
    with_guard,
)


def _reference_flags(signal: np.ndarray, config: MitigationConfig) -> np.ndarray:
    """The detector in numpy: every row's median taken, no pre-test."""
    return with_guard(burst_flags_numpy(signal, config), config.guard_samples)


def _rows(rng, k, n, rows=20):
    """Noise, a few tones of random level, sparse impulses and an all-zero row: rows where
    the median pre-test passes and rows where the median must be taken."""
    t = np.arange(n)
    x = rng.standard_normal((rows, k, n)) + 1j * rng.standard_normal((rows, k, n))
    for _ in range(int(rng.integers(0, 4))):
        x += rng.uniform(0, 300) * np.exp(2j * np.pi * (rng.uniform(-0.4, 0.4) * t
                                                        + rng.uniform(0, 1, (1, k, 1))))
    burst = rng.random((rows, 1, n)) < 0.03
    x = x + burst * rng.uniform(0, 30) * np.exp(2j * np.pi * rng.random(x.shape))
    x[0] = 0.0
    return x


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_compiled_detector_flags_exactly_what_the_numpy_form_flags(dtype):
    rng = np.random.default_rng(7)
    flagged = 0
    for trial in range(60):
        k = int(rng.choice([1, 2, 8]))
        n = int(rng.choice([16, 125, 128]))
        x = _rows(rng, k, n).astype(dtype)
        for method in ("zero", "interpolate"):
            cfg = MitigationConfig(method=method, threshold=float(rng.choice([20.0, 4.0, 2.5])),
                                   guard_samples=int(rng.integers(0, 3)))
            want = _reference_flags(x, cfg)
            assert np.array_equal(corrupted_samples(x, cfg), want), (trial, k, n, method)
            flagged += int(want.any(axis=-1).sum())
    assert flagged > 100  # the medians were needed, not only the pre-test


def test_repair_touches_only_flagged_rows_and_a_frame_is_repaired_as_alone():
    rng = np.random.default_rng(3)
    n, k = 128, 8
    x = ((rng.standard_normal((6, 2, k, n)) + 1j * rng.standard_normal((6, 2, k, n)))
         * math.sqrt(0.5)).astype(np.complex64)
    x[2, 1, :, 40] += 400.0 * np.exp(2j * np.pi * 0.1 * np.arange(k))  # a burst
    x[4, 0, :, 90:93] += 300.0
    cfg = MitigationConfig(method="interpolate", pulse_bandwidth=0.77)
    out, frac = mitigate(x, cfg)
    hit_rows = frac > 0
    assert hit_rows[2, 1] and hit_rows[4, 0]
    assert np.array_equal(out[~hit_rows], x[~hit_rows])  # bit for bit
    assert np.abs(out[2, 1, :, 40]).max() < 20.0
    for f in (2, 4):
        alone, _ = mitigate(x[f:f + 1], cfg)
        assert np.array_equal(alone[0], out[f])


# ----------------------------------------------------- repair sidebands (ghost pairs)
# A stopped 10 dBsm car in the next lane 20 m ahead (the FMVSS 127 adjacent-stopped
# scene at 60 km/h), one interferer 30 m ahead chirping every 50 us: it crosses the
# victim every 10 samples. Frames (by seed) where a single detection pass leaves bursts
# unflagged under the raised medians: the AR fill is fitted to samples still holding
# them and fills every gap with a damped echo, a periodic error whose replicas of the
# car sit +-fs/10 (12.8 bins, 20 kHz) away in each interval and pair into ghosts at the
# car's range and angle, +-39 m/s off its range rate.
_ADJACENT = Target(19.17, 3.5, -16.67, 0.0, rcs_dbsm=10.0, width_m=1.8)
_GHOST_SEEDS = (120, 131, 254, 277, 288)
_ONE_PASS = MitigationConfig(method="interpolate", pulse_bandwidth=0.77, detection_passes=1)


def _adjacent_frames(seeds):
    synth = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="off"),
                         faults=RadarFaults(interferers=(Interferer(),)))
    return np.stack([synth.synthesize(Scene([_ADJACENT]), np.random.default_rng(s))
                     for s in seeds])


def _sideband_ghosts(dets):
    """Detections at the car's range whose rate is 39.2 +- 4 m/s off the car's."""
    out = []
    for d in dets:
        near = np.abs(d.range_m - _ADJACENT.range_m) < 1.5
        off = np.abs(d.range_rate_mps - _ADJACENT.range_rate_mps)
        out.append(int(np.count_nonzero(near & (np.abs(off - 39.2) < 4.0))))
    return out


def test_repeated_detection_removes_the_repairs_sideband_ghost_pairs():
    sig = _adjacent_frames(_GHOST_SEEDS)
    plain = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="off"))
    one_pass = _sideband_ghosts(plain.process(mitigate(sig, _ONE_PASS)[0]))
    assert all(n >= 1 for n in one_pass) and sum(one_pass) >= 8, one_pass  # the defect
    dets = FmcwDbfRadar().process(sig)  # the default: detection repeated
    assert _sideband_ghosts(dets) == [0] * len(_GHOST_SEEDS)
    for d in dets:  # and the car itself is still there
        car = (np.abs(d.range_m - _ADJACENT.range_m) < 1.5) & (
            np.abs(d.range_rate_mps - _ADJACENT.range_rate_mps) < 0.5)
        assert car.any()


def _replica_over_floor_db(frame):
    """Per interval: the beat spectrum of the beam toward the car, its largest level 12-14
    bins either side of its peak (the car), over the spectrum's median (the floor), in dB.
    (Channel k of the default array sits at (k - 3.5) 2 wavelengths.)"""
    elem = (np.arange(frame.shape[-2]) - 3.5) * 2.0
    steer = np.exp(2j * np.pi * math.sin(_ADJACENT.azimuth_rad) * elem)
    beam = np.einsum("k,ikn->in", np.conj(steer), frame)
    spec = np.abs(np.fft.fft(beam * np.hanning(frame.shape[-1]), axis=-1)) ** 2
    out = []
    for row in spec:
        b = int(np.argmax(row))
        side = [row[(b + s * d) % row.size] for s in (-1, 1) for d in (12, 13, 14)]
        out.append(10 * np.log10(max(side) / np.median(row)))
    return np.array(out)


def test_the_ghosts_are_the_repairs_replicas_of_the_strong_echo():
    # The mechanism, in the beam toward the car: after the one-pass repair its replicas
    # 12.8 bins out stand 12 dB or more above the floor in every frame; after the
    # repeated one they are at the floor, as in the healthy radar's frames (no
    # interferer, the same car), where the largest of the six bins, noise and the car's
    # own range sidelobes, is 3-9 dB above the median.
    sig = _adjacent_frames(_GHOST_SEEDS)
    one = mitigate(sig, _ONE_PASS)[0]
    fixed, frac = mitigate(sig, MitigationConfig(method="interpolate", pulse_bandwidth=0.77))
    assert np.all(frac > 0.3)  # the bursts cover a third of the samples or more
    healthy = FmcwDbfRadar().synthesize([Scene([_ADJACENT])] * 5, np.random.default_rng(0))
    limit = max(_replica_over_floor_db(f).max() for f in healthy) + 1.0
    assert limit < 11.0
    assert all(_replica_over_floor_db(f).min() > 12.0 for f in one)
    assert all(_replica_over_floor_db(f).max() < limit for f in fixed)


def test_tone_model_fills_a_noisy_echo_undamped_where_the_ar_fill_damps_it():
    # A tone at 0 dB per-sample SNR on 8 channels (a 10 dBsm car at about 75 m), a gap
    # of 5 samples in every 10 (one interferer 30 m ahead repairs 40-60 % of a row): the
    # AR model fitted to the noisy clean samples is damped and fills the gaps with a
    # fraction of the tone, which leaves the zeroing's replicas 12.8 bins out and costs
    # the peak; the tones fitted to the clean samples fill it unbiased (the error is the
    # fit's noise only).
    rng = np.random.default_rng(21)
    k, n, rows = 8, 128, 12
    t = np.arange(n)
    steer = np.exp(2j * np.pi * 0.3 * np.arange(k))[:, None]
    miss = (t % 10) < 5
    err = {0: [], 4: []}
    peak_loss = {0: [], 4: []}
    for _ in range(rows):
        tone = steer * np.exp(2j * np.pi * (rng.uniform(5, 40) / n * t + rng.random()))
        noise = (rng.standard_normal((k, n)) + 1j * rng.standard_normal((k, n))) * math.sqrt(0.5)
        x = (tone + noise)[None].astype(np.complex128)
        for tones in err:
            cfg = MitigationConfig(method="interpolate", max_tones=tones)
            filled = reconstruct(x, miss[None], cfg)[0]
            e = filled[:, miss] - tone[:, miss]
            err[tones].append(np.mean(np.abs(e) ** 2))
            beam = np.conj(steer[:, 0]) @ filled / k
            clean = np.conj(steer[:, 0]) @ (tone + noise) / k
            win = np.hanning(n)
            peak_loss[tones].append(np.max(np.abs(np.fft.fft(clean * win))) ** 2
                                    / np.max(np.abs(np.fft.fft(beam * win))) ** 2)
    ar_db, tone_db = (10 * np.log10(np.mean(err[m])) for m in (0, 4))
    # Measured: AR fill error -5.5 dB of the tone and 1.1 dB of peak lost; tones -16 dB
    # and 0.1 dB.
    assert ar_db > -8.0, ar_db  # damped: the AR fill misses much of the tone (the defect)
    assert tone_db < -13.0, tone_db  # the noise of a least-squares fit on 64 x 8 samples
    assert 10 * np.log10(np.mean(peak_loss[0])) > 0.6  # the AR fill costs the peak
    assert abs(10 * np.log10(np.mean(peak_loss[4]))) < 0.3


# ------------------------------------------------- mask replicas in the tone fill
# An interferer crossing every 10 samples gaps 6 of every 10 (the FMVSS 127 abreast scene
# at 60 km/h, seed 2, docs/radar_faults.md): the clean samples' periodogram holds every
# echo's replicas +-12.8 bins (fs / 10) away, 2.3 dB below it. A car in the next lane
# whose replica lands on a stronger echo's bin (a car 40 m ahead): the greedy fit takes the
# strong echo first, its amplitude soaks up the weak car's replica, and the residual's
# periodogram then peaks at the car's other replica, which the fill put into the gaps (the
# car's echo moved 12.8 bins: in the radar a ghost 16.7 m nearer, 19.6 m/s faster).


def _two_echo_row(rng, k=8, n=128):
    t, ch = np.arange(n), np.arange(k)[:, None]
    lead = 16.0 * np.exp(2j * np.pi * (15.4 / n * t + rng.random())) * np.ones((k, 1))
    car = 10.0 * np.exp(2j * np.pi * (2.6 / n * t + 0.3 * ch + rng.random()))
    noise = (rng.standard_normal((k, n)) + 1j * rng.standard_normal((k, n))) * math.sqrt(0.5)
    return lead + car, noise


def _bin_power(x, b):
    t = np.arange(x.shape[-1])
    return float(np.sum(np.abs(x @ np.exp(-2j * np.pi * b / x.shape[-1] * t)) ** 2))


@pytest.mark.parametrize("offset", [0, 3, 6])
def test_tone_fill_keeps_a_weak_echo_at_its_bin_when_its_replica_lands_on_a_strong_one(offset):
    rng = np.random.default_rng(40 + offset)
    n = 128
    miss = ((np.arange(n) + offset) % 10) >= 4  # 6 of every 10 samples gapped
    cfg = MitigationConfig(method="interpolate", max_tones=4)
    for _ in range(4):
        echoes, noise = _two_echo_row(rng)
        filled = reconstruct((echoes + noise)[None], miss[None], cfg)[0]
        # The repaired row at the car's replica 12.8 bins lower, over the car (the ghost's
        # level; in a healthy row the car's range sidelobe and the noise). Measured: +25 to
        # +29 dB before the held-out replica test (the defect), -31 to -33 dB with it.
        ghost = 10 * np.log10(_bin_power(filled, 2.6 - 12.8) / _bin_power(filled, 2.6))
        assert ghost < -20.0, ghost
        # and the gaps hold the echoes to within the fit's noise (before: -0.4 to -1.0 dB,
        # the car's gaps filled with its replica; now -29 to -34 dB)
        err = np.mean(np.abs(filled[:, miss] - echoes[:, miss]) ** 2) / np.mean(
            np.abs(echoes[:, miss]) ** 2)
        assert 10 * np.log10(err) < -20.0, 10 * np.log10(err)


def test_tone_fill_keeps_a_lone_echo_at_its_bin_under_a_regular_mask():
    # The held-out test must not move a lone tone to a replica (its periodogram's peak is
    # right): a single echo, every phase of the gap pattern, fills within the noise.
    rng = np.random.default_rng(5)
    k, n = 8, 128
    t = np.arange(n)
    cfg = MitigationConfig(method="interpolate", max_tones=4)
    for offset in range(10):
        miss = ((t + offset) % 10) >= 4
        tone = 10.0 * np.exp(2j * np.pi * (rng.uniform(2, 60) / n * t
                                           + 0.2 * np.arange(k)[:, None] + rng.random()))
        noise = (rng.standard_normal((k, n)) + 1j * rng.standard_normal((k, n))) * math.sqrt(0.5)
        filled = reconstruct((tone + noise)[None], miss[None], cfg)[0]
        err = np.mean(np.abs(filled[:, miss] - tone[:, miss]) ** 2) / 100.0
        assert 10 * np.log10(err) < -20.0, (offset, 10 * np.log10(err))
