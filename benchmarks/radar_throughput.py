"""Throughput of synthesize + process on one core: frames/s single and batched, latency, memory.

Generic over radars: add a name to ``RADARS`` (any name ``make_radar`` knows).
Two scenes: three point targets (a car ahead, a roadside object, a car in
the next lane), and the same with the cars 1.8 m wide (extended echoes,
which send groups through the slower two-echo split fit). Threads: BLAS and
OpenMP pools are asked for one thread through the environment (effective
when this module is imported before numpy, as with
``python -m benchmarks.radar_throughput``; threadpoolctl is used when it is
installed). Target: 5,000 frames/s batched.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import contextlib  # noqa: E402
import importlib.util  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

import radar  # noqa: E402
from radar import Scene, Target  # noqa: E402

RADARS = ["fmcw_dbf"]
TARGET_FPS = 5000.0
BATCH = 64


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


def _time(fn, min_seconds: float) -> tuple[float, int]:
    fn()  # warm up
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_seconds:
            return elapsed / n, n


def run(quick: bool = False) -> dict:
    seconds = 1.0 if quick else 4.0
    out: dict[str, dict[str, float]] = {}
    print(f"threads env OMP={os.environ.get('OMP_NUM_THREADS')} "
          f"OPENBLAS={os.environ.get('OPENBLAS_NUM_THREADS')}; target {TARGET_FPS:.0f} frames/s")
    print(f"{'radar':>10} {'scene':>12} {'latency ms':>11} {'single fps':>11} {'batch fps':>10} "
          f"{'vs target':>9} {'peak MiB (batch)':>17}")
    with _one_thread():
        for name, (label, width) in (
            (n, s) for n in RADARS for s in (("point", 0.0), ("wide cars", 1.8))
        ):
            scene = typical_scene(width)
            rdr = radar.make_radar(name)
            rng = np.random.default_rng(0)
            scenes = [scene] * BATCH
            single, _ = _time(lambda r=rdr, s=scene, g=rng: r.observe(s, g), seconds)
            batch, _ = _time(lambda r=rdr, s=scenes, g=rng: r.observe_batch(s, g), seconds)
            tracemalloc.start()
            rdr.observe_batch(scenes, rng)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            fps = BATCH / batch
            print(f"{name:>10} {label:>12} {single * 1e3:11.3f} {1.0 / single:11.0f} {fps:10.0f} "
                  f"{fps / TARGET_FPS:9.2f} {peak / 2**20:17.1f}")
            out[f"{name}/{label}"] = {"latency_ms": single * 1e3, "single_fps": 1.0 / single,
                         "batch_fps": fps, "batch": BATCH, "ratio_to_target": fps / TARGET_FPS,
                         "peak_mib_batch": peak / 2**20}
    return out


if __name__ == "__main__":
    run()
