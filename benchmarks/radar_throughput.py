"""Throughput of synthesize + process on one core: latency, frames/s single and batched, memory.

Generic over radars: every name ``radar.radar_names()`` knows is measured
(``RADARS`` narrows it). Three scenes:

- ``point``: three point targets (a car ahead, a roadside object, a car in
  the next lane);
- ``wide cars``: the same with the cars 1.8 m wide (extended echoes, which
  send groups through the slower two-echo split fit);
- ``env``: a typical RadarBrake-v0 frame: a 1.8 m wide car ahead, a wide car
  in the adjacent lane and two -10 dBsm roadside posts.

Targets (the env steps the radar once per step, so its budget is the
single-frame latency): batch of 64 >= 5,000 frames/s for point targets,
>= 2,000 for wide cars and >= 10,000 for the env scene (issue 8); single-frame
``observe`` <= 200 us for the env scene. Times are CPU time of this process
(``time.process_time``), the best of three blocks, so that other processes on
a shared machine disturb them less; ratios to the targets are printed. A
profile of the env scene (own time per function, cProfile) says what
dominates now, and ``fmcw_stage_times`` splits the FMCW-DBF radar's CPU time
per frame of the env scene into its stages (synthesis, maps, level peaks,
grouping, the single-echo fit, the split decision, the split's echoes,
pairing) at batch 1 and batch 64.

Threads: BLAS and OpenMP pools are asked for one thread through the
environment (effective when this module is imported before numpy, as with
``python -m benchmarks.radar_throughput``; threadpoolctl is used when it is
installed).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import contextlib  # noqa: E402
import cProfile  # noqa: E402
import importlib.util  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

import radar  # noqa: E402
from radar import Scene, Target  # noqa: E402

RADARS: list[str] | None = None  # None: every registered radar
BATCH = 64
#: Batch frames/s targets per scene, and the single-frame latency target (ms) per scene.
TARGET_BATCH_FPS = {"point": 5000.0, "wide cars": 2000.0, "env": 10000.0}
TARGET_LATENCY_MS = {"env": 0.2}
PROFILE_TOP = 4


def _one_thread():
    if importlib.util.find_spec("threadpoolctl") is not None:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(limits=1)
    return contextlib.nullcontext()


def typical_scene(car_width_m: float = 0.0) -> Scene:
    return Scene([
        Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0, width_m=car_width_m),
        Target(x=20.0, y=-3.0, vx=-20.0, vy=0.0, rcs_dbsm=0.0),
        Target(x=60.0, y=3.5, vx=2.0, vy=0.0, rcs_dbsm=10.0, width_m=car_width_m),
    ])


def env_scene() -> Scene:
    """Ego at 20 m/s: a wide car ahead, a wide car in the next lane, two posts by the road."""
    cars = [Target(x=40.0, y=0.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8),
            Target(x=25.0, y=3.5, vx=-2.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)]
    posts = [Target(x=x, y=-4.0, vx=-20.0, vy=0.0, rcs_dbsm=-10.0)
             for x in (25.0, 55.0)]
    return Scene(cars + posts)


SCENES = {"point": lambda: typical_scene(0.0), "wide cars": lambda: typical_scene(1.8),
          "env": env_scene}


def _time(fn, min_seconds: float) -> float:
    """CPU seconds per call: the best of three blocks of at least ``min_seconds / 3``
    each (the best block is the least disturbed by other processes on a shared machine)."""
    fn()  # warm up (and compile)
    best = float("inf")
    for _ in range(3):
        n, start = 0, time.process_time()
        while True:
            fn()
            n += 1
            elapsed = time.process_time() - start
            if elapsed >= min_seconds / 3:
                break
        best = min(best, elapsed / n)
    return best


def profile_note(rdr, scene: Scene, batch: int, calls: int) -> list[tuple[str, float]]:
    """The functions with the most own time (share of the total) while observing ``scene``."""
    rng = np.random.default_rng(1)
    scenes = [scene] * batch
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(calls):
        rdr.observe_batch(scenes, rng)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values()) or 1.0
    own = sorted(((v[2], f"{os.path.basename(k[0])}:{k[2]}") for k, v in stats.items()),
                 reverse=True)
    return [(name, t / total) for t, name in own[:PROFILE_TOP]]


#: The FMCW-DBF radar's stages that ``fmcw_stage_times`` times: (label, owner, attribute);
#: owner "radar" is the radar instance's method, else the module ``radar.<owner>``'s
#: function (looked up at call time by radar.fmcw, so a wrapper sees every call).
FMCW_STAGES = (
    ("synthesis", "radar", "_synthesize_batch"),
    ("maps", "radar", "_maps"),
    ("level peaks", "radar", "_level_peaks"),
    ("grouping", "radar", "_group"),
    ("single-echo fit", "fmcw_kernels", "fit_groups"),
    ("split decision", "fmcw_split", "split_groups"),
    ("split echoes", "fmcw_kernels", "split_echoes"),
    ("pairing", "radar", "_pair_and_measure"),
)


def fmcw_stage_times(rdr, scene: Scene, batch: int, calls: int) -> dict[str, float]:
    """CPU microseconds per frame of each FMCW-DBF stage (``FMCW_STAGES``) and of the
    whole ``observe_batch`` ("total"), over ``calls`` batches of ``batch`` copies of
    ``scene`` after one warm-up batch. The stages are wrapped for the measurement and
    restored after it; the remainder of "total" is the Python that orders them."""
    import importlib

    scenes = [scene] * batch
    rng = np.random.default_rng(2)
    rdr.observe_batch(scenes, rng)  # warm up (and compile)
    spent = {label: 0.0 for label, _, _ in FMCW_STAGES}
    restore = []

    def timed(label, fn):
        def wrapper(*args, **kwargs):
            start = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[label] += time.process_time() - start
        return wrapper

    for label, owner, name in FMCW_STAGES:
        if owner == "radar":
            setattr(rdr, name, timed(label, getattr(rdr, name)))
            restore.append((rdr, name, None))
        else:
            mod = importlib.import_module(f"radar.{owner}")
            fn = getattr(mod, name)
            setattr(mod, name, timed(label, fn))
            restore.append((mod, name, fn))
    try:
        start = time.process_time()
        for _ in range(calls):
            rdr.observe_batch(scenes, rng)
        total = time.process_time() - start
    finally:
        for obj, name, fn in restore:
            if fn is None:
                delattr(obj, name)
            else:
                setattr(obj, name, fn)
    frames = batch * calls
    out = {label: 1e6 * t / frames for label, t in spent.items()}
    out["total"] = 1e6 * total / frames
    return out


def run(quick: bool = False) -> dict:
    seconds = 1.0 if quick else 4.0
    names = RADARS if RADARS is not None else radar.radar_names()
    out: dict[str, dict[str, float]] = {}
    print(f"threads env OMP={os.environ.get('OMP_NUM_THREADS')} "
          f"OPENBLAS={os.environ.get('OPENBLAS_NUM_THREADS')}; batch {BATCH}; targets: batch "
          + ", ".join(f"{s} {v:.0f} frames/s" for s, v in TARGET_BATCH_FPS.items())
          + "; latency " + ", ".join(f"{s} {v:g} ms" for s, v in TARGET_LATENCY_MS.items()))
    print(f"{'radar':>10} {'scene':>10} {'latency ms':>11} {'single fps':>11} {'batch fps':>10} "
          f"{'vs target':>15} {'peak MiB (batch)':>17}")
    notes = []
    with _one_thread():
        for name in names:
            for label, make in SCENES.items():
                scene = make()
                rdr = radar.make_radar(name)
                rng = np.random.default_rng(0)
                scenes = [scene] * BATCH
                single = _time(lambda r=rdr, s=scene, g=rng: r.observe(s, g), seconds)
                batch = _time(lambda r=rdr, s=scenes, g=rng: r.observe_batch(s, g), seconds)
                tracemalloc.start()
                rdr.observe_batch(scenes, rng)
                peak = tracemalloc.get_traced_memory()[1]
                tracemalloc.stop()
                fps = BATCH / batch
                row = {"latency_ms": single * 1e3, "single_fps": 1.0 / single,
                       "batch_fps": fps, "batch": BATCH, "peak_mib_batch": peak / 2**20}
                ratio = ""
                if label in TARGET_BATCH_FPS:
                    row["ratio_to_target"] = fps / TARGET_BATCH_FPS[label]
                    ratio = f"{row['ratio_to_target']:.2f}"
                if label in TARGET_LATENCY_MS:
                    row["latency_ratio_to_target"] = TARGET_LATENCY_MS[label] / (single * 1e3)
                    ratio += f" {row['latency_ratio_to_target']:.2f}(lat)"
                print(f"{name:>10} {label:>10} {single * 1e3:11.3f} {1.0 / single:11.0f} "
                      f"{fps:10.0f} {ratio:>15} {peak / 2**20:17.1f}")
                out[f"{name}/{label}"] = row
            scene = env_scene()
            rdr = radar.make_radar(name)
            for batch_size, calls in ((1, 100 if quick else 300), (BATCH, 3 if quick else 10)):
                top = profile_note(rdr, scene, batch_size, calls)
                notes.append(f"{name}, env scene, batch {batch_size}: "
                             + ", ".join(f"{fn} {share:.0%}" for fn, share in top))
                out[f"{name}/profile_env_batch{batch_size}"] = dict(top)
    print("profile (own time per function, cProfile; numpy work counts to its caller):")
    for note in notes:
        print("  " + note)
    if "fmcw_dbf" in names:
        rdr = radar.make_radar("fmcw_dbf")
        print("fmcw_dbf, env scene: CPU us per frame by stage")
        stages = {}
        for batch_size, calls in ((1, 200 if quick else 600), (BATCH, 4 if quick else 12)):
            with _one_thread():
                stages[batch_size] = fmcw_stage_times(rdr, env_scene(), batch_size, calls)
            out[f"fmcw_dbf/stages_env_batch{batch_size}"] = stages[batch_size]
        print(f"  {'stage':>16} {'batch 1':>9} {'batch ' + str(BATCH):>9}")
        for label in [lab for lab, _, _ in FMCW_STAGES] + ["total"]:
            print(f"  {label:>16} {stages[1][label]:9.1f} {stages[BATCH][label]:9.1f}")
    return out


if __name__ == "__main__":
    run()
