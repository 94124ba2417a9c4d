"""The FMCW-DBF split decision (radar.fmcw_split): the joint fit over a frame's two intervals."""

import math

import numpy as np

from radar import FmcwDbfRadar, fmcw_split
from radar import fmcw as f

RADAR = FmcwDbfRadar()


def _resolved_rate(max_snap: int, snr_db: float, sep_deg: float, draws: int, seed: int) -> float:
    """How often a group of two equal echoes ``sep_deg`` apart (random relative phase,
    the same in both intervals; independent noise) is split into both, each within
    0.5 deg, when fitted to its own snapshot (``max_snap`` 1) or jointly with the
    other interval's group (2)."""
    r, cfg = RADAR, RADAR.config
    rng = np.random.default_rng(seed)
    gain = r.processing_gain / r.noise_power / np.sum(r._window) ** 2
    c = math.sqrt(10.0 ** (snr_db / 10.0) / gain)
    s2 = r.noise_power * np.sum(r._window**2)
    us = np.sin(np.radians([-sep_deg / 2.0, sep_deg / 2.0]))
    j = int(np.abs(r.beam_angles_deg).argmin())
    ng = 2
    zeros, interval = np.zeros(ng, np.int64), np.array([0, 1])
    ok = 0
    for _ in range(draws):
        clean = c * (np.exp(2j * np.pi * r._elem * us[0])
                     + np.exp(2j * np.pi * (rng.random() + r._elem * us[1])))
        ys = np.array([clean + math.sqrt(s2 / 2.0) * (rng.standard_normal(8)
                                                       + 1j * rng.standard_normal(8))
                       for _ in range(2)])
        n_src, u, _, _ = fmcw_split.split_groups(
            np.array([0]), zeros, interval, np.full(ng, 50), np.full(ng, j - 4),
            np.full(ng, j + 4), np.full(ng, j), np.full(ng, -3.0), np.full(ng, 3.0),
            np.full(ng, 4.0), np.zeros((ng, r.beam_angles_deg.size), np.float32), np.zeros(ng),
            ys[:1], r._elem, r.beam_angles_deg, r._std_rows,
            f._SPLIT_MARGIN_BEAMWIDTHS * r.beamwidth_deg, cfg.fov_half_angle_deg,
            f._SPLIT_GRID_DEG, cfg.group_tolerance_bins + 2, r.threshold,
            cfg.min_split_separation_deg, cfg.max_group_width_deg, s2, r._glrt_thresholds, gain,
            f._MAX_SPLIT_LEVEL_RATIO, f._MAX_SPLIT_CANCELLATION, np.ones(ng, np.float32), ys,
            max_snap, r._std_du, r._std_resp, r._env_du, r._env_resp, 2.0, r.beat_hz,
            float(cfg.beat_to_range_m(1.0)), 0.0, 0.5)  # point echoes: no face test
        ang = np.degrees(np.arcsin(u[0]))
        ok += bool(n_src[0] == 2 and np.all(np.abs(ang - np.degrees(np.arcsin(us))) < 0.5))
    return ok / draws


def test_joint_split_over_both_intervals_resolves_two_close_echoes_more_often():
    # Two cars 2.4 deg apart (two thirds of a beam) at 19 dB each: fitted to one
    # interval's snapshot, both are found within 0.5 deg in about 63 % of draws (main's
    # split); the joint fit with the other interval's group doubles the signal.
    alone = _resolved_rate(1, 19.0, 2.4, 200, 0)
    joint = _resolved_rate(2, 19.0, 2.4, 200, 0)
    assert joint >= 0.72
    assert joint >= alone + 0.08


def test_relax_gives_two_close_echoes_their_own_beats_and_angles():
    # Two noise-free echoes 2.5 deg and 0.65 bin apart (a stopped car beside one closing
    # 2 m/s faster), the angles started 0.15 deg off: nulling the other echo at a wrong
    # angle leaves a share of it in each echo's beat (split_beats alone); the joint
    # refinement takes each echo's estimate of the other out and converges on both.
    from radar import fmcw_kernels

    n, elem = RADAR.config.n_samples, RADAR._elem
    t = np.arange(n) - (n - 1) / 2.0
    nus = np.array([0.2, 0.2 + 0.65 / n])
    us = np.sin(np.radians([0.0, 2.5]))
    amps = np.array([1.0, 0.7 * np.exp(2.1j)])
    x = sum(a * np.exp(2j * np.pi * elem * u)[:, None] * np.exp(2j * np.pi * nu * t)[None, :]
            for nu, u, a in zip(nus, us, amps, strict=True)).astype(np.complex64)[None]
    start_u = np.sin(np.radians([0.15, 2.35]))[None, :]
    t_step, u_step = 0.25 / n, 0.25 / (elem.size * RADAR.config.element_spacing_wavelengths)
    nulled = fmcw_kernels.split_beats(x, np.array([0]), start_u, np.array([nus.mean()]), elem, t,
                                      np.arange(-3.0, 3.01, 0.5), t_step)
    nulled_err = np.max(np.abs(nulled[0] - nus)) * n
    assert nulled_err > 0.02
    nu, u, amp2 = fmcw_kernels.relax_pairs(x, np.array([0]), nulled, start_u, elem, t, t_step,
                                           u_step, f._SPLIT_RELAX_ITERATIONS)
    assert np.max(np.abs(nu[0] - nus)) * n < nulled_err / 1.8
    np.testing.assert_allclose(np.degrees(np.arcsin(u[0])), [0.0, 2.5], atol=0.05)
    # Iterated on, it converges on both echoes exactly.
    nu, u, amp2 = fmcw_kernels.relax_pairs(x, np.array([0]), nulled, start_u, elem, t, t_step,
                                           u_step, 20)
    np.testing.assert_allclose(nu[0] * n, nus * n, atol=1e-4)
    np.testing.assert_allclose(np.degrees(np.arcsin(u[0])), [0.0, 2.5], atol=1e-3)
    np.testing.assert_allclose(amp2[0], np.abs(amps) ** 2, rtol=1e-3)


def test_a_weak_echo_two_beams_from_a_strong_one_is_its_own():
    # A motorcycle in lane 8 deg from a car in the next lane, 14 dB weaker: main's split
    # refused any pair more than 12 dB apart (meant for the glint an extended face
    # leaves beside its own peak), so the motorcycle went unreported. Two beams away
    # the car's pattern is 25 dB down: the pair is real.
    r, cfg = RADAR, RADAR.config
    gain = r.processing_gain / r.noise_power / np.sum(r._window) ** 2
    s2 = r.noise_power * np.sum(r._window**2)
    rng = np.random.default_rng(3)
    angs = np.array([0.0, 8.0])
    c = math.sqrt(10.0 ** (4.2) / gain)  # the car at 42 dB
    found = 0
    for _ in range(20):
        y = c * (np.exp(2j * np.pi * r._elem * math.sin(math.radians(angs[1])))
                 + 10.0 ** (-14.0 / 20.0) * np.exp(2j * np.pi * (rng.random() + r._elem
                                                                  * math.sin(math.radians(0.0)))))
        y = y + math.sqrt(s2 / 2.0) * (rng.standard_normal(8) + 1j * rng.standard_normal(8))
        j = int(np.abs(r.beam_angles_deg - 8.0).argmin())
        z = np.zeros(1, np.int64)
        n_src, u, snr, _ = fmcw_split.split_groups(
            np.array([0]), z, z, np.full(1, 50), np.full(1, j - 16),
            np.full(1, r.beam_angles_deg.size - 1), np.full(1, j), np.full(1, -1.0),
            np.full(1, 10.0), np.full(1, 3.9),
            np.zeros((1, r.beam_angles_deg.size), np.float32), np.zeros(1), y[None], r._elem,
            r.beam_angles_deg, r._std_rows, f._SPLIT_MARGIN_BEAMWIDTHS * r.beamwidth_deg,
            cfg.fov_half_angle_deg, f._SPLIT_GRID_DEG, cfg.group_tolerance_bins + 2, r.threshold,
            cfg.min_split_separation_deg, cfg.max_group_width_deg, s2, r._glrt_thresholds, gain,
            f._MAX_SPLIT_LEVEL_RATIO, f._MAX_SPLIT_CANCELLATION, np.ones(1, np.float32),
            y[None], 1, r._std_du, r._std_resp, r._env_du, r._env_resp, 2.0, r.beat_hz,
            float(cfg.beat_to_range_m(1.0)), f._SPLIT_FACE_WIDTH_M, f._SPLIT_FACE_DIFFUSE)
        ang = np.degrees(np.arcsin(u[0]))
        found += bool(n_src[0] == 2 and np.all(np.abs(ang - angs) < 0.3))
    assert found >= 19


def test_two_tone_fit_recovers_two_beats_with_arbitrary_spatial_signatures():
    # Two beats 0.6 bins apart, each with a random K-channel signature (an extended,
    # glinting face is no steering vector), at about 25 dB: both beats within 0.1 bin
    # (a single tone's CRB is 0.02 bin).
    from radar import fmcw_kernels

    r = RADAR
    n, k = r.config.n_samples, r.config.n_channels
    rng = np.random.default_rng(8)
    errs = []
    for _ in range(20):
        beats = 20.0 + rng.uniform(-0.5, 0.5) + np.array([0.0, 0.6])
        sig = (rng.standard_normal((2, k)) + 1j * rng.standard_normal((2, k))) * 2.0
        tones = np.exp(2j * np.pi * np.outer(beats / n, r._time))
        noise = math.sqrt(r.noise_power / 2.0) * (rng.standard_normal((k, n))
                                                  + 1j * rng.standard_normal((k, n)))
        x = (sig.T @ tones + noise).astype(np.complex64)
        n1, n2, both, single, _, _ = fmcw_kernels.two_tone_fit(
            x, r._time, float(np.mean(beats)) / n, f._SPLIT_TONE_GRID_BINS,
            f._SPLIT_TONE_MIN_SEP_BINS, 3, f._SPLIT_TONE_MAX_CANCELLATION)
        assert both - single > r._tone_threshold
        errs.append(max(abs(n1 * n - beats[0]), abs(n2 * n - beats[1])))
    assert np.percentile(errs, 90) <= 0.1
