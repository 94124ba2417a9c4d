"""FMCW-DBF range, speed and angle RMSE against the Cramer-Rao bound at 10, 20 and 30 dB SNR.

SNR is the detection SNR (peak cell over the noise floor after the Hann
window, FFT and tapered beam former). The bound (Rife & Boorstyn) is for the
raw samples: per-sample, per-channel SNR = detection SNR / processing gain;
one interval's beat from N samples on K channels has
var(fb) >= 6 fs^2 / ((2 pi)^2 K SNR_s N (N^2 - 1)); range and speed average
the two intervals' beats (fr = (fb1 + fb2) / 2, fd = (fb2 - fb1) / 2), so
each has var = var(fb) / 2, scaled by c / (4 df fm) and c / (2 f0). The
angle bound per interval is var(u) >= 1 / (2 N SNR_s (2 pi)^2 sum m_k^2)
(m_k element positions in wavelengths, centred); the azimuth averages both
intervals. RMSE is over the trials where the target was detected (the
detection probability is reported too: at 10 dB the threshold, 10.6 dB,
misses about half).
"""

from __future__ import annotations

import math

import numpy as np

from radar import FmcwDbfRadar, Scene, Target

C = 299_792_458.0


def crb(radar: FmcwDbfRadar, snr_db: float, azimuth_rad: float = 0.0) -> dict[str, float]:
    """Cramer-Rao standard deviations (range m, speed m/s, azimuth deg) at a detection SNR."""
    cfg = radar.config
    n, k = cfg.n_samples, cfg.n_channels
    snr_s = 10.0 ** (snr_db / 10.0) / radar.processing_gain
    var_fb = 6.0 * cfg.sample_rate_hz**2 / ((2 * math.pi) ** 2 * k * snr_s * n * (n * n - 1))
    sig_fr = math.sqrt(var_fb / 2.0)
    elem = (np.arange(k) - (k - 1) / 2.0) * cfg.element_spacing_wavelengths
    var_u = 1.0 / (2.0 * n * snr_s * (2 * math.pi) ** 2 * float(np.sum(elem**2))) / 2.0
    return {
        "range_m": C * sig_fr / (4.0 * cfg.sweep_width_hz * cfg.modulation_hz),
        "speed_mps": C * sig_fr / (2.0 * cfg.f0_hz),
        "azimuth_deg": math.degrees(math.sqrt(var_u) / math.cos(azimuth_rad)),
    }


def run(quick: bool = False) -> dict:
    radar = FmcwDbfRadar()
    rng = np.random.default_rng(2024)
    trials = 150 if quick else 600
    out: dict[str, dict[str, float]] = {}
    print(f"{'SNR dB':>6} {'Pd':>5} | {'range RMSE':>10} {'CRB':>7} {'x':>5} | "
          f"{'speed RMSE':>10} {'CRB':>7} {'x':>5} | {'az RMSE':>8} {'CRB':>7} {'x':>5}")
    for snr_db in (10.0, 20.0, 30.0):
        scenes, truth = [], []
        for _ in range(trials):
            r = rng.uniform(20.0, 90.0)
            az = math.radians(rng.uniform(-8.0, 8.0))
            v = rng.uniform(-20.0, 20.0)
            rcs = 10.0 + snr_db - float(radar.point_target_snr_db(r, 10.0))
            t = Target(r * math.cos(az), r * math.sin(az), -v * math.cos(az), -v * math.sin(az),
                       rcs)
            scenes.append(Scene([t]))
            truth.append((t.range_m, t.range_rate_mps, t.azimuth_rad))
        errs = []
        for start in range(0, trials, 64):
            dets = radar.observe_batch(scenes[start:start + 64], rng)
            for d, (r, rr, az) in zip(dets, truth[start:start + 64], strict=True):
                if len(d) == 0:
                    continue
                j = int(np.argmin(np.abs(d.range_m - r)))
                if abs(d.range_m[j] - r) > 3.0:
                    continue
                errs.append((d.range_m[j] - r, d.range_rate_mps[j] - rr,
                             math.degrees(d.azimuth_rad[j] - az)))
        e = np.array(errs).reshape(-1, 3)
        rmse = np.sqrt(np.mean(e**2, axis=0)) if len(e) else np.full(3, np.nan)
        bound = crb(radar, snr_db)
        ratios = rmse / np.array([bound["range_m"], bound["speed_mps"], bound["azimuth_deg"]])
        pd = len(e) / trials
        print(f"{snr_db:6.0f} {pd:5.2f} | "
              f"{rmse[0]:10.4f} {bound['range_m']:7.4f} {ratios[0]:5.2f} | "
              f"{rmse[1]:10.4f} {bound['speed_mps']:7.4f} {ratios[1]:5.2f} | "
              f"{rmse[2]:8.4f} {bound['azimuth_deg']:7.4f} {ratios[2]:5.2f}")
        out[f"snr_{snr_db:.0f}db"] = {
            "detection_probability": pd,
            "range_rmse_m": float(rmse[0]), "range_crb_m": bound["range_m"],
            "range_ratio": float(ratios[0]),
            "speed_rmse_mps": float(rmse[1]), "speed_crb_mps": bound["speed_mps"],
            "speed_ratio": float(ratios[1]),
            "azimuth_rmse_deg": float(rmse[2]), "azimuth_crb_deg": bound["azimuth_deg"],
            "azimuth_ratio": float(ratios[2]),
        }
    return out


if __name__ == "__main__":
    run()
