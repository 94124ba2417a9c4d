"""Range and azimuth accuracy of the CW radars against their Cramer-Rao bounds.

MFCW: a point target at a random range (20-120 m) and speed (+-40 m/s), per-carrier
coherent SNR 10, 20 and 30 dB (the SNR the radar reports), range RMSE against
c / (4 pi df) sqrt(var phi1 + var phi2) with var phi = 1 / (2 snr) for two
carriers (REFERENCES.md), and against the n-carrier phase-slope bound
c / (4 pi df) sqrt(6 / (snr n (n^2 - 1))) for n > 2 (the same for n = 2).

Dual-antenna radar: azimuth RMSE (random azimuth within +-12 deg) against
c sqrt(var(dphi_1) + var(dphi_2)) / (8 pi l F cos theta), with the FFT detector's
group phases (var dphi_i = 1/(2 M snr) + 1/(2 (M-1) snr), F the group-centre step)
and the counter's two-channel phases (var dphi_i = 1/snr, F = f2 - f1, plus
its clock quantisation).

Detection uses a 1e-3 false-alarm probability here so that the 10 dB case is
mostly detected; Pd is reported. ``python -m benchmarks.mfcw_accuracy [--quick]``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from radar.cw_doppler import C_MPS
from radar.dual2f import DualAntennaConfig, DualAntennaRadar
from radar.mfcw import MfcwConfig, MfcwRadar
from radar.scene import Scene, Target

SNRS_DB = (10.0, 20.0, 30.0)


def _targets(radar, rng, n, snr_db, max_az_deg):
    r = rng.uniform(20.0, 120.0, n)
    v = rng.uniform(-40.0, 40.0, n)
    az = np.radians(rng.uniform(-max_az_deg, max_az_deg, n))
    rcs = snr_db - radar.expected_snr_db(r, 0.0)
    scenes = [
        Scene([Target(ri * math.cos(a), ri * math.sin(a), vi * math.cos(a), vi * math.sin(a),
                      float(ci))])
        for ri, vi, a, ci in zip(r, v, az, rcs, strict=True)
    ]
    return scenes, r, v, az


def _pick(dets_list, rates, tol_mps):
    """Index of the detection nearest the true range rate, or -1 if none within tol."""
    out = []
    for d, v in zip(dets_list, rates, strict=True):
        if len(d) == 0:
            out.append(-1)
            continue
        i = int(np.argmin(np.abs(d.range_rate_mps - v)))
        out.append(i if abs(d.range_rate_mps[i] - v) <= tol_mps else -1)
    return out


def mfcw_rows(trials: int, rng: np.random.Generator) -> list[dict]:
    rows = []
    for n_freq in (2, 3):
        radar = MfcwRadar(MfcwConfig(n_frequencies=n_freq, rcs_fluctuation_db=0.0,
                                     false_alarm_probability=1e-3))
        cfg = radar.config
        to_m = C_MPS / (4.0 * math.pi * cfg.frequency_step_hz)
        for snr_db in SNRS_DB:
            scenes, r, v, _ = _targets(radar, rng, trials, snr_db, 0.0)
            dets = radar.observe_batch(scenes, rng)
            pick = _pick(dets, v, 3.0 * cfg.speed_resolution_mps())
            err = np.array([d.range_m[i] - ri for d, i, ri in zip(dets, pick, r, strict=True)
                            if i >= 0])
            snr = 10.0 ** (snr_db / 10.0)
            two_phase = to_m * math.sqrt(2.0 * (1.0 / (2.0 * snr)))
            n_carrier = to_m * math.sqrt(6.0 / (snr * n_freq * (n_freq**2 - 1)))
            rmse = float(np.sqrt(np.mean(err**2))) if err.size else float("nan")
            rows.append(dict(radar=f"mfcw N={n_freq}", snr_db=snr_db, pd=float(np.mean(
                np.array(pick) >= 0)), rmse_m=rmse, bound_two_phase_m=two_phase,
                bound_n_carrier_m=n_carrier, ratio=rmse / n_carrier))
    return rows


def dual_rows(trials: int, rng: np.random.Generator) -> list[dict]:
    rows = []
    for detector in ("fft", "counter"):
        # The phase-comparison estimator itself: every cycle's angle (the angle-spread
        # test, which withholds a new return's angle for some cycles, off).
        radar = DualAntennaRadar(DualAntennaConfig(phase_detector=detector, rcs_fluctuation_db=0.0,
                                                   false_alarm_probability=1e-3,
                                                   angle_spread_check=False))
        cfg = radar.config
        m = cfg.n_range_frequencies
        for snr_db in SNRS_DB:
            scenes, r, v, az = _targets(radar, rng, trials, snr_db, 12.0)
            dets = radar.observe_batch(scenes, rng)
            pick = _pick(dets, v, 3.0 * cfg.speed_resolution_mps)
            ok = [(d, i, a) for d, i, a in zip(dets, pick, az, strict=True) if i >= 0]
            err = np.array([d.azimuth_rad[i] - a for d, i, a in ok])
            snr = 10.0 ** (snr_db / 10.0)
            if detector == "fft":
                var_dphi, step = 1 / (2 * m * snr) + 1 / (2 * (m - 1) * snr), cfg.group_step_hz
            else:
                var_dphi, step = 1.0 / snr, cfg.azimuth_step_hz
            cos_az = np.cos(np.array([a for _, _, a in ok])) if ok else np.ones(1)
            bound = C_MPS * math.sqrt(2 * var_dphi) / (
                8 * math.pi * cfg.antenna_half_spacing_m * step) / cos_az
            rmse = float(np.sqrt(np.mean(err**2))) if err.size else float("nan")
            bound_rms = float(np.sqrt(np.mean(bound**2)))
            rows.append(dict(radar=f"dual2f {detector}", snr_db=snr_db,
                             pd=float(np.mean(np.array(pick) >= 0)),
                             rmse_deg=math.degrees(rmse), bound_deg=math.degrees(bound_rms),
                             ratio=rmse / bound_rms))
    return rows


def run(quick: bool = False) -> dict:
    """Measure and print the accuracy tables; returns them as lists of dicts."""
    rng = np.random.default_rng(2024)
    trials = 80 if quick else 500
    mf = mfcw_rows(trials, rng)
    du = dual_rows(trials, rng)
    print(f"MFCW range accuracy ({trials} trials per row; bound = c/(4 pi df) "
          "sqrt(6/(snr n(n^2-1))), = sqrt(var phi1 + var phi2) for n = 2)")
    print(f"{'radar':<12}{'SNR dB':>7}{'Pd':>6}{'RMSE m':>9}{'2-phase m':>11}{'n-carr m':>10}"
          f"{'RMSE/bound':>12}")
    for row in mf:
        print(f"{row['radar']:<12}{row['snr_db']:>7.0f}{row['pd']:>6.2f}{row['rmse_m']:>9.3f}"
              f"{row['bound_two_phase_m']:>11.3f}{row['bound_n_carrier_m']:>10.3f}"
              f"{row['ratio']:>12.2f}")
    print("\nDual-antenna azimuth accuracy (bound per detector, see module docstring)")
    print(f"{'radar':<16}{'SNR dB':>7}{'Pd':>6}{'RMSE deg':>10}{'bound deg':>11}{'RMSE/bound':>12}")
    for row in du:
        print(f"{row['radar']:<16}{row['snr_db']:>7.0f}{row['pd']:>6.2f}{row['rmse_deg']:>10.3f}"
              f"{row['bound_deg']:>11.3f}{row['ratio']:>12.2f}")
    return {"mfcw_range": mf, "dual_azimuth": du, "trials": trials}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    run(quick=parser.parse_args().quick)
