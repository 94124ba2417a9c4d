"""Shared helpers of the CW radar tests: truth matching and Cramer-Rao tolerances."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from radar.constants import C_MPS

#: Tolerances are this many Cramer-Rao standard deviations (plus a small floor).
#: The estimators reach about 1.0x the bound for range (least-squares phases)
#: and speed (maximum-likelihood Doppler), measured in benchmarks/mfcw_accuracy.py,
#: so a 6-sigma miss has odds of about 1e-9: a failure is a bug, not bad luck.
N_SIGMA = 6.0


def range_sigma_m(snr_db: float, n_carriers: int, step_hz: float, n_averaged: int = 1) -> float:
    """CRB of range from the phase slope over n equally spaced carriers.

    var(psi) = 6 / (snr n (n^2 - 1)), which for n = 2 is var(phi1) + var(phi2)
    with var(phi) = 1 / (2 snr); R = c psi / (4 pi df).
    """
    snr = 10.0 ** (snr_db / 10.0)
    n = n_carriers
    sigma_psi = math.sqrt(6.0 / (snr * n * (n * n - 1)) / n_averaged)
    return C_MPS / (4.0 * math.pi * step_hz) * sigma_psi


def speed_sigma_mps(snr_db: float, n_samples: int, sample_period_s: float, carrier_hz: float,
                    n_channels: int) -> float:
    """CRB of the speed from the Doppler of a tone over n samples, n_channels averaged.

    var(f) = 6 / ((2 pi)^2 snr Ts^2 (N^2 - 1)) with snr the coherent SNR.
    """
    snr = 10.0 ** (snr_db / 10.0)
    var_f = 6.0 / ((2.0 * math.pi) ** 2 * snr * sample_period_s**2 * (n_samples**2 - 1))
    return math.sqrt(var_f / n_channels) * C_MPS / (2.0 * carrier_hz)


def match(dets, truth_range, truth_rate=None, rate_scale_mps: float = 1.0):
    """Assign detections to truths (range, and range rate if given): (truth idx, det idx)."""
    truth_range = np.atleast_1d(np.asarray(truth_range, float))
    if len(dets) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    cost = np.abs(dets.range_m[None, :] - truth_range[:, None])
    if truth_rate is not None:
        truth_rate = np.atleast_1d(np.asarray(truth_rate, float))
        cost = cost + np.abs(dets.range_rate_mps[None, :] - truth_rate[:, None]) / rate_scale_mps
    return linear_sum_assignment(cost)
