"""The FMCW-DBF radar under faults: detection and ghosts against fault severity.

Scene: one stopped 1.8 m, 10 dBsm car in lane at 40 or 80 m (ego at 20 m/s,
range jittered +-1 m per frame). Per setting: Pd of the car (within 1.5 m and
0.5 m/s), ghosts per frame (detections matching no target), and with
interferers the mean sample power over thermal (dB) that the range FFT sees,
after the mitigation if any (the raised floor: a zeroed sample removes noise
too, so it can fall below 0 dB). Sweeps:

- blockage 0-30 dB (two-way loss on the echoes; the Pd knee follows the
  radar equation: 12 dB of blockage is the SNR of a car twice as far);
- dropout probability 0-0.7 (the share of cycles with no detections);
- interferer count 0-3 and interferer range 5-150 m (its power, one-way Friis),
  each with mitigation off, "zero", "taper" and "interpolate" (the default).

Then the repair's cost (``repair_cost``): milliseconds per interfered frame of
``mitigate`` alone, on the adjacent-stopped scene behind one interferer, for
the repair's settings in the same run.

Writes ``radar_faults.png`` (Pd and ghosts per sweep) into the output
directory (``bench_out`` by default).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from radar import FmcwDbfConfig, FmcwDbfRadar, Interferer, RadarFaults, Scene, Target
from radar.interference import mitigate

EGO_MPS = 20.0
RANGE_TOL_M = 1.5
RATE_TOL_MPS = 0.5
OUT_DIR = Path("bench_out")
MITIGATION = ("off", "zero", "taper", "interpolate")
#: Interferers in the count sweep: a typical sensor ahead, then two more.
INTERFERERS = (
    Interferer(range_m=40.0),
    Interferer(range_m=60.0, azimuth_deg=-5.0, f_start_hz=76.1e9, sweep_width_hz=400e6,
               chirp_s=25e-6, period_s=32e-6),
    Interferer(range_m=25.0, azimuth_deg=6.0, eirp_dbm=30.0, sweep_width_hz=800e6,
               chirp_s=60e-6, period_s=70e-6),
)


def measure(faults: RadarFaults, mitigation: str, range_m: float, frames: int,
            seed: int = 0) -> dict[str, float]:
    """Pd, ghosts per frame and map floor over thermal for one setting."""
    radar = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation=mitigation), faults=faults)
    rng = np.random.default_rng(seed)
    hits = ghosts = 0
    power = []
    for _ in range(frames):
        r = range_m + rng.uniform(-1.0, 1.0)
        scene = Scene([Target(r, 0.0, -EGO_MPS, 0.0, rcs_dbsm=10.0, width_m=1.8)])
        dets = radar.observe(scene, rng)
        ok = (np.abs(dets.range_m - r) < RANGE_TOL_M) & (
            np.abs(dets.range_rate_mps + EGO_MPS) < RATE_TOL_MPS)
        hits += bool(ok.any())
        ghosts += int(np.count_nonzero(~ok))
        if faults.interferers:
            sig = radar.synthesize(Scene([]), rng)  # the floor without the car's own power
            if mitigation != "off":
                sig = mitigate(sig[None], radar.mitigation_config)[0][0]
            power.append(float(np.mean(np.abs(sig) ** 2)) / radar.sample_noise_power)
    floor = 10.0 * np.log10(np.mean(power)) if power else 0.0
    return {"pd": hits / frames, "ghosts_per_frame": ghosts / frames,
            "floor_over_thermal_db": float(floor)}


#: The repair-cost scene: a stopped 10 dBsm car in the next lane 20 m ahead (FMVSS 127's
#: adjacent-stopped scene at 60 km/h) behind one interferer 30 m ahead, which crosses the
#: victim every 10 samples (about half of every row repaired).
COST_TARGET = Target(19.17, 3.5, -16.67, 0.0, rcs_dbsm=10.0, width_m=1.8)
#: The repair settings timed: one detection pass and the AR fill (the first release), the
#: repeated detection with the AR fill, and the default (repeated detection, tone fill).
COST_SETTINGS = {"one pass, AR fill": {"detection_passes": 1, "max_tones": 0},
                 "repeated, AR fill": {"max_tones": 0},
                 "repeated, tone fill (default)": {}}


def repair_cost(frames: int = 8, repeats: int = 7) -> dict[str, float]:
    """Milliseconds per interfered frame of the repair alone (``mitigate``), per setting:
    ``frames`` seeded frames of ``COST_TARGET`` behind ``Interferer()``, the best of
    ``repeats`` timings of the whole batch (the machine's load shows in every figure; the
    settings are timed in the same run, so their ratios are the comparable numbers)."""
    import time

    synth = FmcwDbfRadar(FmcwDbfConfig(interference_mitigation="off"),
                         faults=RadarFaults(interferers=(Interferer(),)))
    sig = np.stack([synth.synthesize(Scene([COST_TARGET]), np.random.default_rng(s))
                    for s in range(frames)])
    base = replace(synth.mitigation_config, method="interpolate")
    out = {}
    for name, change in COST_SETTINGS.items():
        mc = replace(base, **change)
        mitigate(sig[:1], mc)  # compile
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for f in range(frames):
                mitigate(sig[f:f + 1], mc)
            best = min(best, time.perf_counter() - t0)
        out[name] = 1e3 * best / frames
        print(f"repair cost {name:>30}: {out[name]:.1f} ms per interfered frame", flush=True)
    return out


def _sweep(name: str, values, make, mitigations, ranges, frames) -> list[dict]:
    rows = []
    for v in values:
        for m in mitigations:
            for r in ranges:
                out = measure(make(v), m, r, frames)
                rows.append({"sweep": name, "value": v, "mitigation": m, "range_m": r, **out})
                print(f"{name:>16} {v!s:>6} {m:>6} {r:5.0f} m  Pd {out['pd']:.3f}  ghosts "
                      f"{out['ghosts_per_frame']:.3f}/frame  floor "
                      f"{out['floor_over_thermal_db']:+.1f} dB", flush=True)
    return rows


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from train.atomic_io import atomic_write_with

    sweeps = ["blockage_db", "dropout_prob", "interferers", "interferer_range_m"]
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.5), constrained_layout=True)
    for j, s in enumerate(sweeps):
        sub = [r for r in rows if r["sweep"] == s]
        for key in sorted({(r["mitigation"], r["range_m"]) for r in sub}):
            pts = [r for r in sub if (r["mitigation"], r["range_m"]) == key]
            x = [p["value"] for p in pts]
            label = f"{key[1]:.0f} m" + ("" if key[0] == "off" else f", {key[0]}")
            axes[0, j].plot(x, [p["pd"] for p in pts], "o-", label=label)
            axes[1, j].plot(x, [p["ghosts_per_frame"] for p in pts], "o-", label=label)
        axes[0, j].set_title(s)
        axes[0, j].set_ylim(-0.02, 1.02)
        axes[0, j].set_ylabel("Pd of the car")
        axes[1, j].set_ylabel("ghosts per frame")
        axes[1, j].set_xlabel(s)
        axes[0, j].legend(fontsize=7)
        if s == "interferer_range_m":
            for a in axes[:, j]:
                a.set_xscale("log")
    fig.suptitle("FMCW-DBF radar under faults (stopped 10 dBsm car in lane)")
    atomic_write_with(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)


def run(quick: bool = False, out_dir: Path = OUT_DIR) -> dict:
    frames = 30 if quick else 150
    ranges = (40.0,) if quick else (40.0, 80.0)
    rows = []
    rows += _sweep("blockage_db", (0.0, 6.0, 12.0, 18.0, 24.0, 30.0),
                   lambda v: RadarFaults(blockage_db=v), ("off",), ranges, frames)
    rows += _sweep("dropout_prob", (0.0, 0.1, 0.3, 0.5, 0.7),
                   lambda v: RadarFaults(dropout_prob=v), ("off",), ranges, frames)
    rows += _sweep("interferers", (0, 1, 2, 3),
                   lambda v: RadarFaults(interferers=INTERFERERS[:v]), MITIGATION, (40.0,),
                   frames)
    rows += _sweep("interferer_range_m", (5.0, 15.0, 40.0, 100.0, 150.0),
                   lambda v: RadarFaults(interferers=(replace(INTERFERERS[0], range_m=v),)),
                   MITIGATION, (40.0,), frames)
    cost = repair_cost()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _plot(rows, out_dir / "radar_faults.png")
    print(f"wrote {out_dir / 'radar_faults.png'}")
    return {"rows": rows, "repair_ms_per_frame": cost}


if __name__ == "__main__":
    run()
