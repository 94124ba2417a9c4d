"""The elevation cue: echo level against range of a gantry, a road plate and a stopped car.

Episodes without braking (FA_gantry at 60 km/h, the FMVSS 127 plate at 50
km/h, CCRs at 60 km/h from TTC 7 s), several seeds. Per range bin: the mean
range-normalised level (SNR + 40 log10 R, dB) of the strongest stationary
in-lane detection, relative to the same object's level at 80-110 m, with its
spread; the overhead evidence of the in-lane track (the tracker's
log-likelihood ratio, ``radar.elevation_evidence``) and the range at which a
track is first flagged overhead. The plate's fade is the question: it must be
told from a car before the rules brake (27 m at 50 km/h for the patent rule),
and 1-2 dB at 20 m is inside a car's fluctuation.

Writes ``overhead_cue.png`` (level and evidence against range) into the output
directory (``bench_out`` by default).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

CASES = (("gantry", "FA_gantry", {"ego_speed_kph": 60.0}),
         ("plate", "FMVSS127_plate", {"ego_speed_kph": 50.0}),
         ("stopped car", "CCRs", {"ego_speed_kph": 60.0, "start_ttc_s": 7.0}))
EDGES = np.array([5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 95.0, 110.0])
REFERENCE_M = (80.0, 110.0)
OUT_DIR = Path("bench_out")


def _episode(family: str, params: dict, seed: int) -> tuple[list, list, float | None]:
    """(level rows (range, level), evidence rows (range, evidence), first flag range)."""
    import gymnasium as gym

    import env  # noqa: F401
    from env.scenarios import get_scenario

    e = gym.make("env:RadarBrake-v0", scenario=get_scenario(family, **params),
                 with_reward=False).unwrapped
    e.reset(seed=seed)
    levels, evidence, first, done = [], [], None, False
    while not done:
        _, _, term, trunc, info = e.step(np.array([-1.0], np.float32))
        done = term or trunc
        d, t, v = info["detections"], info["tracks"], info["truth"]["ego_speed_mps"]
        lane = (np.abs(d.range_m * np.sin(d.azimuth_rad)) < 1.5) & (
            np.abs(d.range_rate_mps + v) < 3.0)
        if lane.any():
            j = np.flatnonzero(lane)[np.argmax(d.snr_db[lane])]
            levels.append((d.range_m[j], d.snr_db[j] + 40.0 * math.log10(d.range_m[j])))
        for i in np.flatnonzero(t.confirmed & (np.abs(t.y) < 2.0)):
            evidence.append((t.range_m[i], t.overhead_evidence[i]))
            if t.overhead[i] and first is None:
                first = float(t.range_m[i])
    return levels, evidence, first


def _binned(rows: list, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    arr = np.asarray(rows, float).reshape(-1, 2)
    idx = np.digitize(arr[:, 0], edges) - 1
    mean = np.full(edges.size - 1, np.nan)
    std = np.full(edges.size - 1, np.nan)
    for b in range(edges.size - 1):
        sel = arr[idx == b, 1]
        if sel.size >= 2:
            mean[b], std[b] = sel.mean(), sel.std()
    return mean, std


def run(quick: bool = False, out_dir: str | Path = OUT_DIR) -> dict:
    seeds = range(2 if quick else 6)
    results: dict[str, dict] = {}
    for label, family, params in CASES:
        levels, evidence, firsts = [], [], []
        for seed in seeds:
            lv, ev, first = _episode(family, params, seed)
            arr = np.asarray(lv, float).reshape(-1, 2)
            far = arr[(arr[:, 0] >= REFERENCE_M[0]) & (arr[:, 0] < REFERENCE_M[1]), 1]
            ref = far.mean() if far.size else np.nan
            levels += [(r, lvl - ref) for r, lvl in lv]
            evidence += ev
            firsts.append(first)
        mean, std = _binned(levels, EDGES)
        ev_mean, _ = _binned(evidence, EDGES)
        ev_max = max((e for _, e in evidence), default=float("nan"))
        results[label] = {"level_db": mean.tolist(), "level_std_db": std.tolist(),
                          "evidence": ev_mean.tolist(), "max_evidence": ev_max,
                          "first_flag_m": firsts}
    _print(results)
    _plot(results, Path(out_dir) / "overhead_cue.png")
    return {"edges_m": EDGES.tolist(), **results}


def _print(results: dict) -> None:
    heads = " ".join(f"{a:>4.0f}-{b:<4.0f}" for a, b in zip(EDGES[:-1], EDGES[1:], strict=True))
    print(f"level relative to 80-110 m (dB, mean +- std), by range bin (m)\n{'':12s} {heads}")
    for label, r in results.items():
        cells = " ".join("    -    " if math.isnan(m) else f"{m:+5.1f}/{s:3.1f}"
                         for m, s in zip(r["level_db"], r["level_std_db"], strict=True))
        print(f"{label:12s} {cells}")
    print("\noverhead evidence (mean log-likelihood ratio of the in-lane track), by range bin")
    for label, r in results.items():
        cells = " ".join("    -    " if math.isnan(e) else f"{e:9.1f}" for e in r["evidence"])
        print(f"{label:12s} {cells}")
    for label, r in results.items():
        flags = ", ".join("never" if f is None else f"{f:.0f} m" for f in r["first_flag_m"])
        print(f"{label:12s} max evidence {r['max_evidence']:6.1f}; first flagged overhead: {flags}")


def _plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from train.atomic_io import atomic_write_with

    mid = 0.5 * (EDGES[:-1] + EDGES[1:])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for label, r in results.items():
        ax1.errorbar(mid, r["level_db"], yerr=r["level_std_db"], marker="o", capsize=3,
                     label=label)
        ax2.plot(mid, r["evidence"], marker="o", label=label)
    ax1.set(xlabel="range (m)", ylabel="level - level at 80-110 m (dB)",
            title="range-normalised echo level")
    ax2.set(xlabel="range (m)", ylabel="log-likelihood ratio", title="overhead evidence")
    for ax in (ax1, ax2):
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_with(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
