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
            max_snap)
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
