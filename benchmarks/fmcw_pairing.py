"""Pairing errors of the FMCW-DBF radar: by angle (the patent) against by beat-frequency order.

Random scenes of 3-6 point targets seen from an ego at 15-30 m/s: cars
(speeds relative to the ego -8..+3 m/s) and fixed roadside objects (closing
at the ego's speed, 3-6 m to the side), 15-95 m away in the field of view.
Targets closer than two range bins and one beam width to another are
re-drawn, so every target is resolvable in principle. A target counts as
correctly reported when a detection matches it within 0.5 m, 0.5 m/s and
1 deg (radar.testing); the error rate is (missed + ghosts) / targets.
The table also gives the rates over the scenes where no two targets share a
beat (within two bins) in either interval: Doppler makes such collisions
common, and an echo hidden in another's bin at another angle is a limit of
the method, not of the pairing. Last, the wall time of the pairing stage
(``FmcwDbfRadar._pair_and_measure``: echo selection, candidates, stationary
world, assignment, measurements) per frame, for the angle pairing (the
fastest of five re-runs on the recorded echo tables).
"""

from __future__ import annotations

import math
import time

import numpy as np

from radar import FmcwDbfConfig, FmcwDbfRadar, Scene, Target, testing


def random_scene(rng: np.random.Generator, radar: FmcwDbfRadar) -> Scene:
    ego = rng.uniform(15.0, 30.0)
    n = int(rng.integers(3, 7))
    targets: list[Target] = []
    bin_m = radar.config.beat_to_range_m(radar.config.bin_hz)
    while len(targets) < n:
        r = rng.uniform(15.0, 95.0)
        if rng.random() < 0.5:  # fixed roadside object
            y = float(rng.choice([-1.0, 1.0]) * rng.uniform(3.0, 6.0))
            x2 = r * r - y * y
            if x2 <= 0:
                continue
            x, vx = math.sqrt(x2), -ego
        else:  # a car in or near the lane
            y = rng.uniform(-3.5, 3.5)
            x, vx = math.sqrt(max(r * r - y * y, 1.0)), rng.uniform(-8.0, 3.0)
        t = Target(x, y, vx, 0.0, rcs_dbsm=float(rng.uniform(5.0, 15.0)))
        if abs(math.degrees(t.azimuth_rad)) > 9.0:
            continue
        if any(abs(t.range_m - o.range_m) < 2 * bin_m
               and abs(math.degrees(t.azimuth_rad - o.azimuth_rad)) < radar.beamwidth_deg
               for o in targets):
            continue
        targets.append(t)
    return Scene(targets)


def beats_collide(scene: Scene, radar: FmcwDbfRadar) -> bool:
    """Do two targets share a beat (within two bins) in the up or the down interval?"""
    cfg = radar.config
    fr = np.array([cfg.range_to_beat_hz(t.range_m) for t in scene])
    fd = np.array([cfg.speed_to_doppler_hz(-t.range_rate_mps) for t in scene])
    for beat in (fr - fd, fr + fd):
        gap = np.abs(beat[:, None] - beat[None, :]) + np.eye(beat.size) * 1e9
        if np.any(gap < 2 * cfg.bin_hz):
            return True
    return False


def run(quick: bool = False, seed: int = 0) -> dict:
    """The table; ``seed`` 0 is the recorded scene and noise set, others fresh ones."""
    n_scenes = 100 if quick else 500
    rng = np.random.default_rng(7 + 1000 * seed)
    base = FmcwDbfRadar()
    scenes = [random_scene(rng, base) for _ in range(n_scenes)]
    n_targets = sum(len(s) for s in scenes)
    out: dict[str, dict[str, float]] = {}
    clean = np.array([not beats_collide(s, base) for s in scenes])
    n_clean_targets = sum(len(s) for s, c in zip(scenes, clean, strict=True) if c)
    print(f"{n_scenes} scenes, {n_targets} targets; {int(clean.sum())} scenes "
          f"({n_clean_targets} targets) without beat collisions")
    print(f"{'pairing':>16} {'missed':>7} {'ghosts':>7} {'error rate':>10} {'scenes all right':>17}"
          f" | {'error rate, no collisions':>25} {'scenes all right':>17}")
    calls: list[tuple] = []
    for pairing in ("angle", "frequency_order"):
        radar = FmcwDbfRadar(FmcwDbfConfig(pairing=pairing))
        if pairing == "angle":
            stage = radar._pair_and_measure

            def recorded(*args, _stage=stage, **kw):
                calls.append(args)
                return _stage(*args, **kw)

            radar._pair_and_measure = recorded
        noise = np.random.default_rng(11 + 1000 * seed)  # the same noise for both methods
        missed = ghosts = perfect = 0
        c_bad = c_perfect = 0
        for start in range(0, n_scenes, 64):
            chunk = scenes[start:start + 64]
            dets_list = radar.observe_batch(chunk, noise)
            for q, (scene, dets) in enumerate(zip(chunk, dets_list, strict=True)):
                table = testing.match_detections(scene, dets, range_tol=0.5, rate_tol=0.5,
                                                 azimuth_tol=math.radians(1.0))
                missed += len(table.missed)
                ghosts += len(table.ghosts)
                perfect += table.ok
                if clean[start + q]:
                    c_bad += len(table.missed) + len(table.ghosts)
                    c_perfect += table.ok
        rate = (missed + ghosts) / n_targets
        c_rate = c_bad / max(n_clean_targets, 1)
        c_all = c_perfect / max(int(clean.sum()), 1)
        print(f"{pairing:>16} {missed:7d} {ghosts:7d} {rate:10.3f} {perfect / n_scenes:17.3f}"
              f" | {c_rate:25.3f} {c_all:17.3f}")
        out[pairing] = {"missed": missed, "ghosts": ghosts, "targets": n_targets,
                        "error_rate": rate, "scenes_all_right": perfect / n_scenes,
                        "error_rate_no_collisions": c_rate,
                        "scenes_all_right_no_collisions": c_all}
    # The angle pairing's stage, re-run on the recorded echo tables (compiled by the run
    # above): the fastest of five rounds, so other load on the machine counts least.
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for args in calls:
            stage(*args)
        best = min(best, time.perf_counter() - t0)
    out["pairing_stage_us_per_frame"] = 1e6 * best / n_scenes
    print(f"pairing stage (angle): {out['pairing_stage_us_per_frame']:.0f} us per frame")
    return out


if __name__ == "__main__":
    from benchmarks._cli import run_seeded_from_command_line

    run_seeded_from_command_line("fmcw_pairing", __doc__, run, quick_help="100 scenes")
