"""Same-speed two-target separation: success rate against range separation and SNR.

Two point targets closing at the same 10 m/s, the nearer at 15-25 m, the other
1-30 m further, both at the same per-carrier SNR (set through the RCS), with
the default scintillation (the 1 mm scattering-centre jitter makes the pair's
relative phase random from trial to trial, which the bound depends on).
Success: two detections, each within 0.5 m of its target. Radars: the
default three-carrier MFCW and a five-carrier one (max 3 targets per peak).
The plot goes to ``<out_dir>/mfcw_separation.png``.

``python -m benchmarks.mfcw_separation [--quick] [--out DIR]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from radar.mfcw import MfcwConfig, MfcwRadar
from radar.scene import Scene, Target

SEPARATIONS_M = (1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0)
SNRS_DB = (30.0, 40.0, 50.0, 60.0, 70.0)
TOLERANCE_M = 0.5


def success_rate(radar: MfcwRadar, sep_m: float, snr_db: float, trials: int,
                 rng: np.random.Generator) -> float:
    r1 = rng.uniform(15.0, 25.0, trials)
    r2 = r1 + sep_m
    scenes = []
    for a, b in zip(r1, r2, strict=True):
        rcs_a = float(snr_db - radar.expected_snr_db(a, 0.0))
        rcs_b = float(snr_db - radar.expected_snr_db(b, 0.0))
        scenes.append(Scene([Target(a, 0.0, -10.0, 0.0, rcs_a), Target(b, 0.0, -10.0, 0.0, rcs_b)]))
    wins = 0
    for dets, a, b in zip(radar.observe_batch(scenes, rng), r1, r2, strict=True):
        if len(dets) < 2:
            continue
        near_a = np.min(np.abs(dets.range_m - a))
        near_b = np.min(np.abs(dets.range_m - b))
        wins += int(near_a <= TOLERANCE_M and near_b <= TOLERANCE_M)
    return wins / trials


def run(quick: bool = False, out_dir: str | Path = "bench_out") -> dict:
    """Success-rate table per radar, printed and plotted; returns the table."""
    rng = np.random.default_rng(7)
    trials = 12 if quick else 60
    radars = {"N=3": MfcwRadar(MfcwConfig(n_frequencies=3)),
              "N=5": MfcwRadar(MfcwConfig(n_frequencies=5))}
    table: dict[str, dict[float, list[float]]] = {}
    for name, radar in radars.items():
        table[name] = {
            snr: [success_rate(radar, sep, snr, trials, rng) for sep in SEPARATIONS_M]
            for snr in SNRS_DB
        }
    for name, rows in table.items():
        print(f"\nMFCW {name}: P(both ranges within {TOLERANCE_M} m), {trials} trials per cell")
        print("SNR dB \\ sep m" + "".join(f"{s:>6g}" for s in SEPARATIONS_M))
        for snr, rates in rows.items():
            print(f"{snr:>14.0f}" + "".join(f"{p:>6.2f}" for p in rates))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png = out / "mfcw_separation.png"
    _plot(table, png)
    print(f"\nplot: {png}")
    return {"separations_m": list(SEPARATIONS_M), "snrs_db": list(SNRS_DB), "trials": trials,
            "success": {k: {str(s): v for s, v in rows.items()} for k, rows in table.items()},
            "plot": str(png)}


def _plot(table, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(table), figsize=(5.5 * len(table), 4), sharey=True)
    for ax, (name, rows) in zip(np.atleast_1d(axes), table.items(), strict=True):
        for snr, rates in rows.items():
            ax.plot(SEPARATIONS_M, rates, marker="o", label=f"{snr:.0f} dB")
        ax.set_title(f"MFCW {name}: both ranges within {TOLERANCE_M} m")
        ax.set_xlabel("range separation (m)")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("success rate")
    np.atleast_1d(axes)[-1].legend(title="SNR per target")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default="bench_out")
    args = parser.parse_args()
    run(quick=args.quick, out_dir=args.out)
