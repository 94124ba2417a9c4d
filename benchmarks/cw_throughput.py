"""Throughput of the CW radars: frames per second, single-scene and batched calls.

Scene: three cars (1.8 m wide, five scatterers each) at different speeds and a
pedestrian-sized point target, all in the beam. "single" times ``observe`` in a
loop (the environment's call); "batched" times one ``observe_batch`` of B
scenes. The real-time ratio is frames/s times the 50 ms radar cycle of the
environment (how many sensors one core keeps up with). Rates are per second of
this process's CPU time (``time.process_time``), as in the other benchmarks,
so a loaded machine slows them less than wall time would.

``python -m benchmarks.cw_throughput [--quick]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from radar.dual2f import DualAntennaConfig, DualAntennaRadar
from radar.mfcw import MfcwConfig, MfcwRadar
from radar.scene import Scene, Target

ENV_CYCLE_S = 0.05


def scene() -> Scene:
    return Scene([
        Target(35.0, 0.3, -8.0, 0.0, 10.0, width_m=1.8),
        Target(60.0, -3.2, 4.0, 0.0, 10.0, width_m=1.8),
        Target(22.0, 3.0, -14.0, 0.0, 10.0, width_m=1.8),
        Target(15.0, -1.5, -2.0, 0.0, -5.0),
    ])


def radars() -> dict:
    return {
        "mfcw N=2": MfcwRadar(MfcwConfig(n_frequencies=2)),
        "mfcw N=3": MfcwRadar(MfcwConfig(n_frequencies=3)),
        "mfcw adaptive": MfcwRadar(MfcwConfig(mode="adaptive")),
        "dual2f fft": DualAntennaRadar(DualAntennaConfig()),
        "dual2f counter": DualAntennaRadar(DualAntennaConfig(phase_detector="counter")),
    }


def _rate(fn, frames: int, min_time_s: float) -> float:
    fn()  # warm-up (plans, caches)
    done, start = 0, time.process_time()
    while True:
        fn()
        done += frames
        elapsed = time.process_time() - start
        if elapsed >= min_time_s:
            return done / elapsed


def run(quick: bool = False) -> dict:
    """Frames/s per radar, single and batched; printed and returned."""
    rng = np.random.default_rng(0)
    sc = scene()
    min_time = 0.3 if quick else 2.0
    batch_sizes = (64,) if quick else (64, 256)
    out = {}
    header = f"{'radar':<16}{'single f/s':>12}" + "".join(f"{'B=' + str(b) + ' f/s':>14}"
                                                         for b in batch_sizes)
    print(header + f"{'x real time (B max)':>21}")
    for name, radar in radars().items():
        single = _rate(lambda r=radar: r.observe(sc, rng), 1, min_time)
        batched = {}
        for b in batch_sizes:
            scenes = [sc] * b
            batched[b] = _rate(lambda r=radar, s=scenes: r.observe_batch(s, rng), b, min_time)
        best = batched[batch_sizes[-1]]
        out[name] = {"single_fps": single, "batched_fps": batched,
                     "realtime_ratio_single": single * ENV_CYCLE_S,
                     "realtime_ratio_batched": best * ENV_CYCLE_S}
        print(f"{name:<16}{single:>12.0f}" + "".join(f"{batched[b]:>14.0f}" for b in batch_sizes)
              + f"{best * ENV_CYCLE_S:>21.0f}")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    run(quick=parser.parse_args().quick)
