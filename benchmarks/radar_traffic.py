"""The FMCW-DBF radar in traffic: detection, ghosts and rate errors in multi-target scenes.

Scene families (ego at 20 m/s unless stated; range jittered +-1 m per frame):

- ``beside dv``: a stopped in-lane car (1.8 m, 10 dBsm) beside a next-lane car
  (y = 3.5 m) at the same range closing ``dv`` m/s faster (dv 0, 2, 4, 6);
- ``parked pair``: two parked cars at y = +-3.2 m (the lane itself is empty);
- ``dead ahead``: one 1.8 m, 10 dBsm stopped car at y = 0, 5-100 m;
- ``motorcycle``: a 0.5 m, 5 dBsm motorcycle in lane beside a car in the next
  lane at the same range and speed;
- ``abreast``: two cars at y = +-1.8 m (both count as in lane);
- ``posts V``: guardrail posts (-5 dBsm, every 10 m at y = +-3.8 m) seen at
  ego speed V = 50, 80, 120 km/h, with a stopped car in lane;
- ``gantry``, ``plate``: an overhead gantry (z = 5.5 m) or a steel road plate
  (z = 0) beside a stopped car at the same range (needs ``Target.z_m``).

Metrics per family and range: Pd of each in-lane target (a detection within
1.5 m in range, 0.5 m/s in rate and the face half-width + 0.75 m laterally),
in-path ghosts per frame (|y| < 1.75 m, matching no target), roadside ghosts
per frame (the rest), the p95 of the in-lane rate error (nearest detection in
range and lateral window, rate not gated), and for the parked pair the rate of
frames where both cars are reported. Then the pairing error rate of random 3-6
target scenes (benchmarks.fmcw_pairing) and Pd against range of the dead-ahead
car beside the single-cell predictions of the radar equation for its RCS (a
PNG): Swerling 0, Swerling 1 and the scene's extended-target model (half the
RCS steady, half fluctuating: Rician, K = 0 dB), and that model's Pd of a
detection in both intervals (what pairing needs; the fluctuation is common to
the two intervals of a cycle, the noise is not).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from radar import FmcwDbfRadar, Scene, Target, testing
from radar.scene import DOMINANT_RCS_FRACTION
from radar.scene import Target as _TargetClass

EGO_MPS = 20.0
LANE_HALF_M = 1.75
RANGE_TOL_M = 1.5
RATE_TOL_MPS = 0.5
LATERAL_MARGIN_M = 0.75
OUT_DIR = Path("bench_out")
HAS_HEIGHT = "z_m" in _TargetClass.__dataclass_fields__


def _car(x: float, y: float, vx: float, width: float = 1.8, rcs: float = 10.0,
         **kw: float) -> Target:
    return Target(x, y, vx, 0.0, rcs_dbsm=rcs, width_m=width, **kw)


def _posts(r: float, ego: float) -> list[Target]:
    out = []
    for x in np.arange(5.0, 115.0, 10.0) + (r % 10.0):
        for y in (-3.8, 3.8):
            if abs(math.degrees(math.atan2(y, x))) <= 9.5:
                out.append(Target(float(x), y, -ego, 0.0, rcs_dbsm=-5.0))
    return out


def family_scene(name: str, r: float) -> tuple[list[Target], list[int]]:
    """Targets of a family at range ``r`` and the indices of its in-lane targets."""
    v = -EGO_MPS
    if name.startswith("beside"):
        dv = float(name.split()[1])
        return [_car(r, 0.0, v), _car(r, 3.5, v - dv)], [0]
    if name == "parked pair":
        return [_car(r, 3.2, v), _car(r, -3.2, v)], []
    if name == "dead ahead":
        return [_car(r, 0.0, v)], [0]
    if name == "motorcycle":
        return [_car(r, 0.0, -5.0, width=0.5, rcs=5.0), _car(r, 3.5, -5.0)], [0]
    if name == "abreast":
        return [_car(r, 1.8, -5.0), _car(r, -1.8, -5.0)], [0, 1]
    if name.startswith("posts"):
        ego = float(name.split()[1]) / 3.6
        return [_car(r, 0.0, -ego)] + _posts(r, ego), [0]
    if name == "gantry":
        return [_car(r, 0.0, v), _car(r + 15.0, 0.0, v, width=16.0, rcs=25.0, z_m=5.5,
                                      height_m=1.0)], [0]
    if name == "plate":
        return [_car(r, 0.0, v), _car(r + 15.0, 0.0, v, width=2.4, rcs=5.0, z_m=0.0,
                                      height_m=0.02)], [0]
    raise ValueError(f"unknown family {name!r}")


def _lateral(dets) -> np.ndarray:
    return dets.range_m * np.sin(dets.azimuth_rad)


def _explains(t: Target, dets, rate_gate: bool = True) -> np.ndarray:
    ok = (np.abs(dets.range_m - t.range_m) <= RANGE_TOL_M) & (
        np.abs(_lateral(dets) - t.y) <= t.width_m / 2.0 + LATERAL_MARGIN_M)
    if rate_gate:
        ok &= np.abs(dets.range_rate_mps - t.range_rate_mps) <= RATE_TOL_MPS
    return ok


def measure(radar: FmcwDbfRadar, name: str, r: float, frames: int,
            rng: np.random.Generator) -> dict[str, float]:
    scenes, lanes = [], []
    for _ in range(frames):
        targets, lane = family_scene(name, r + rng.uniform(-1.0, 1.0))
        scenes.append(Scene(targets))
        lanes.append(lane)
    hits = tries = both = 0
    inpath = roadside = 0
    rate_err: list[float] = []
    for start in range(0, frames, 64):
        chunk = scenes[start:start + 64]
        for scene, lane, dets in zip(chunk, lanes[start:start + 64],
                                     radar.observe_batch(chunk, rng), strict=True):
            explained = np.zeros(len(dets), bool)
            for t in scene:
                explained |= _explains(t, dets)
            y = _lateral(dets)
            inpath += int(np.sum(~explained & (np.abs(y) < LANE_HALF_M)))
            roadside += int(np.sum(~explained & (np.abs(y) >= LANE_HALF_M)))
            for q in lane:
                t = scene.targets[q]
                tries += 1
                hits += bool(np.any(_explains(t, dets)))
                near = _explains(t, dets, rate_gate=False)
                if np.any(near):
                    rate_err.append(float(np.min(np.abs(dets.range_rate_mps[near]
                                                        - t.range_rate_mps))))
            if name == "parked pair":
                both += all(np.any(_explains(t, dets)) for t in scene)
    return {"pd": hits / tries if tries else math.nan,
            "inpath_ghosts": inpath / frames, "roadside_ghosts": roadside / frames,
            "rate_err_p95": float(np.percentile(rate_err, 95)) if rate_err else math.nan,
            "both": both / frames if name == "parked pair" else math.nan}


def pairing_error_rate(radar: FmcwDbfRadar, n_scenes: int, seed: int = 0) -> float:
    from benchmarks.fmcw_pairing import random_scene

    rng = np.random.default_rng(7 + 1000 * seed)
    scenes = [random_scene(rng, radar) for _ in range(n_scenes)]
    noise = np.random.default_rng(11 + 1000 * seed)
    bad = n = 0
    for start in range(0, n_scenes, 64):
        chunk = scenes[start:start + 64]
        for scene, dets in zip(chunk, radar.observe_batch(chunk, noise), strict=True):
            table = testing.match_detections(scene, dets, range_tol=0.5, rate_tol=0.5,
                                             azimuth_tol=math.radians(1.0))
            bad += len(table.missed) + len(table.ghosts)
            n += len(scene)
    return bad / n


def swerling_pd(radar: FmcwDbfRadar, ranges: np.ndarray, rcs_dbsm: float) -> dict[str, np.ndarray]:
    """Single-cell Pd at the radar equation's SNR: Swerling 0 (steady), Swerling 1
    (exponential power) and the scene's extended-target model (a steady dominant
    part of ``DOMINANT_RCS_FRACTION`` plus a complex Gaussian rest: Rician); and
    for that model the Pd of a detection in both intervals of a cycle, which
    pairing needs (``rician_both``: one fluctuation draw per cycle, independent
    noise per interval)."""
    snr = 10.0 ** (np.asarray(radar.point_target_snr_db(ranges, rcs_dbsm)) / 10.0)
    thr = radar.threshold  # -ln(pfa), in units of the cell noise power
    dom, diffuse = snr * DOMINANT_RCS_FRACTION, snr * (1.0 - DOMINANT_RCS_FRACTION)
    # Both intervals: the target's fluctuation is drawn once per cycle (common to the up
    # and down interval), the noise independently; a detection needs both cells over the
    # threshold: E[Pd(s)^2] over the Rician signal power s (Monte Carlo, fixed seed).
    draw = np.random.default_rng(0)
    z = draw.standard_normal((2, 20000))
    amp = (np.sqrt(dom)[:, None]
           + np.sqrt(diffuse / 2.0)[:, None] * (z[0] + 1j * z[1])[None, :])
    per_cell = stats.ncx2.sf(2.0 * thr, 2, 2.0 * np.abs(amp) ** 2)
    return {"swerling0": stats.ncx2.sf(2.0 * thr, 2, 2.0 * snr),
            "swerling1": np.exp(-thr / (1.0 + snr)),
            "rician": stats.ncx2.sf(2.0 * thr / (1.0 + diffuse), 2, 2.0 * dom / (1.0 + diffuse)),
            "rician_both": np.mean(per_cell**2, axis=1)}


def _plot(ranges, pd, pred, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(ranges, pd, "o-", label="measured (car dead ahead, 10 dBsm, 1.8 m)")
    ax.plot(ranges, pred["rician"], "-", label="model: dominant + diffuse (Rician K=0 dB)")
    ax.plot(ranges, pred["rician_both"], "-.", label="model, detected in both intervals")
    ax.plot(ranges, pred["swerling1"], "--", label="Swerling 1, radar equation")
    ax.plot(ranges, pred["swerling0"], ":", label="Swerling 0 (steady), radar equation")
    ax.set_xlabel("range (m)")
    ax.set_ylabel("Pd")
    ax.set_ylim(0, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(quick: bool = False, seed: int = 0) -> dict:
    """The table, its summary and the plot; ``seed`` 0 is the recorded seed set, others
    draw fresh scenes and noise (a check against tuning to one set of frames)."""
    frames = 40 if quick else 200
    radar = FmcwDbfRadar()
    rng = np.random.default_rng(2026 if seed == 0 else [2026, seed])
    near = [5.0, 8.0, 12.0, 16.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
    mid = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0]
    families = {
        **{f"beside {dv}": mid for dv in (0, 2, 4, 6)},
        "parked pair": [18.0, 25.0, 35.0, 50.0],
        "dead ahead": near,
        "motorcycle": [15.0, 25.0, 30.0, 40.0, 60.0],
        "abreast": [30.0, 45.0, 60.0, 80.0],
        **{f"posts {v}": [30.0, 60.0] for v in (50, 80, 120)},
    }
    if HAS_HEIGHT:
        families.update({"gantry": [20.0, 40.0, 60.0], "plate": [20.0, 40.0, 60.0]})
    results: dict[str, dict] = {}
    print(f"{'family':>12} {'range':>6} {'Pd':>6} {'inpath/f':>9} {'roadside/f':>10} "
          f"{'rate p95':>8} {'both':>6}")
    for name, ranges in families.items():
        results[name] = {}
        for r in ranges:
            m = measure(radar, name, r, frames, rng)
            results[name][r] = m
            print(f"{name:>12} {r:6.0f} {m['pd']:6.3f} {m['inpath_ghosts']:9.3f} "
                  f"{m['roadside_ghosts']:10.3f} {m['rate_err_p95']:8.3f} {m['both']:6.3f}")
    summary = {
        "min_pd_5_90m": min(m["pd"] for fam in results.values() for r, m in fam.items()
                            if 5.0 <= r <= 90.0 and not math.isnan(m["pd"])),
        "max_inpath_ghosts": max(m["inpath_ghosts"] for fam in results.values()
                                 for m in fam.values()),
        "max_roadside_ghosts": max(m["roadside_ghosts"] for fam in results.values()
                                   for m in fam.values()),
        "max_rate_err_p95": max(m["rate_err_p95"] for fam in results.values()
                                for m in fam.values() if not math.isnan(m["rate_err_p95"])),
        "min_parked_both": min(m["both"] for m in results["parked pair"].values()),
        "pairing_error_per_target": pairing_error_rate(radar, 100 if quick else 500, seed),
    }
    ranges = np.array(near)
    pd = np.array([results["dead ahead"][r]["pd"] for r in near])
    pred = swerling_pd(radar, ranges, 10.0)
    _plot(ranges, pd, pred, OUT_DIR / "radar_traffic_pd.png")
    # Measured Pd, the single-cell model's and the both-intervals model's, from 60 m.
    summary["dead_ahead_pd_vs_model"] = {
        int(r): [float(p), float(q), float(b)]
        for r, p, q, b in zip(near, pd, pred["rician"], pred["rician_both"], strict=True)
        if r >= 60.0}
    for key, val in summary.items():
        print(f"{key}: {val}")
    print(f"plot: {OUT_DIR / 'radar_traffic_pd.png'}")
    return {"families": {k: {str(r): m for r, m in v.items()} for k, v in results.items()},
            "summary": summary}


if __name__ == "__main__":
    from benchmarks._cli import run_seeded_from_command_line

    run_seeded_from_command_line("radar_traffic", __doc__, run, quick_help="40 frames a case")
