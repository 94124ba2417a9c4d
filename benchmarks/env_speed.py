"""Environment speed: steps per second of RadarBrake-v0, single and batched.

Figures (targets from issue 8):

- one environment with the FMCW-DBF radar and the Kalman tracker on one core:
  steps/s (target 2,500) and simulated seconds per wall second (dt = 50 ms,
  so 2,500 steps/s is 125 x real time), split into radar, tracker and the
  rest of the step (traffic, ego, scene, observation, reward, info);
- the environment's own cost with a radar that detects nothing (traffic, ego,
  scene, observation, reward, info, resets): the ceiling the radar and tracker
  leave room under;
- many environments stepped together with one batched radar call per step
  and radar instance (``BatchedRadarBrakeEnv``; the training distribution's
  four noise levels are four radar instances): steps/s over all environments
  (target 5,000), split into synthesis, processing, tracker and the rest;
- one environment with the CW radars (``mfcw``, ``dual2f``) and the tracker;
- the reward's truth rollout (``controller.oracle.rollout_min_gap``: coast
  0.5 s, then brake fully) on states recorded from the env without radar:
  microseconds a call, compiled (``env.traffic_kernels``) and its Python
  reference (``rollout_gap_python``) in the same run.

For comparison: highway-env's ``highway-fast-v0`` ran at 43 simulated s per
wall s under PPO on this machine (measured in the session that filed issue 8;
highway-env is not installed here: it would add pygame to the dependencies).

Episodes come from the training distribution (scenario="random", seed 0), the
action is "no brake" except for a brief brake every 25 steps, finished
episodes are reset (their cost counts).

Times are CPU time of this process (``time.process_time``; BLAS is held to one
thread), so that the other processes of a shared machine disturb them less.

    python -m benchmarks env_speed [--quick]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from env.batched_env import BatchedRadarBrakeEnv  # noqa: E402
from env.brake_env import RadarBrakeEnv  # noqa: E402
from radar.base import RadarFrontEnd  # noqa: E402
from radar.detections import Detections  # noqa: E402

#: CPU time of this process, s.
_clock = time.process_time

SINGLE_TARGET = 2500.0
#: highway-fast-v0 under PPO, simulated s per wall s (issue 8; not re-measured here).
HIGHWAY_FAST_SIM_S_PER_WALL_S = 43.0
BATCHED_TARGET = 5000.0


def _action(k: int) -> np.ndarray:
    return np.array([0.6 if k % 25 == 0 else -1.0], np.float32)


class _Timer:
    """Wraps a bound method and accumulates its wall time."""

    def __init__(self, obj: object, name: str) -> None:
        self.total = 0.0
        self.calls = 0
        inner = getattr(obj, name)

        def timed(*args, **kwargs):
            start = _clock()
            try:
                return inner(*args, **kwargs)
            finally:
                self.total += _clock() - start
                self.calls += 1

        setattr(obj, name, timed)


class _NullRadar(RadarFrontEnd):
    """Detects nothing: what the environment costs without any radar work."""

    signal_ndim = 1

    @property
    def cycle_time_s(self) -> float:
        return 1e-3

    half_field_of_view_rad = 0.17

    def _synthesize_batch(self, scenes, rng):
        return np.zeros((len(scenes), 1), np.complex64)

    def _process_batch(self, signals, return_intermediate):
        return [Detections.empty() for _ in range(signals.shape[0])]


def _warm(e: RadarBrakeEnv, n: int = 100, steps: int = 50) -> None:
    """Draw n scenarios first so the discretised actuators and radars are cached, then
    step a while so every compiled kernel is loaded (numba's cache loads on first call).
    The tracker's second update path (conflicting gates, about 1 cycle in 70) is loaded
    explicitly (``KalmanTracker.load_kernels``): stepping may not reach it, and its
    load (20-70 ms) would otherwise fall inside the timed window."""
    e.tracker.load_kernels()
    for seed in range(1000, 1000 + n):
        e.reset(seed=seed)
    for k in range(steps):
        _, _, term, trunc, _ = e.step(_action(k))
        if term or trunc:
            e.reset()


def env_only(steps: int) -> dict[str, float]:
    """The env's own per-step cost: a radar that detects nothing (the tracker idles)."""
    e = RadarBrakeEnv(scenario="random", radar=_NullRadar())
    _warm(e)
    e.reset(seed=0)
    start = _clock()
    for k in range(steps):
        _, _, term, trunc, _ = e.step(_action(k))
        if term or trunc:
            e.reset()
    wall = _clock() - start
    return {"steps": steps, "steps_per_s": steps / wall, "us_per_step": 1e6 * wall / steps,
            "sim_s_per_wall_s": steps * e.dt / wall}


def truth_rollout(steps: int, repeats: int = 3) -> dict[str, float]:
    """The truth rollout on every third state of ``steps`` env steps: the compiled call and
    the Python reference, best of ``repeats`` each (the same closest gaps)."""
    from controller.oracle import GroundTruth, rollout_gap, rollout_gap_python

    e = RadarBrakeEnv(scenario="random", radar=_NullRadar(), with_reward=False)
    e.reset(seed=0)
    states = []
    for k in range(steps):
        _, _, term, trunc, _ = e.step(_action(k))
        if k % 3 == 0:
            sc = e._sc
            states.append(GroundTruth(e._ego.clone(), e._traffic.clone(), sc.ego_length_m,
                                      sc.ego_width_m))
        if term or trunc:
            e.reset()
    out: dict[str, float] = {"states": len(states)}
    gaps = {}
    for name, fn in (("compiled", rollout_gap), ("python", rollout_gap_python)):
        fn(states[0], 9.0, 10)  # compiled: load the kernel
        best = math.inf
        for _ in range(repeats):
            start = _clock()
            gaps[name] = [fn(s, float(s.ego.params.nominal_brake_limit_mps2), 10)
                          for s in states]
            best = min(best, _clock() - start)
        out[f"{name}_us_per_call"] = 1e6 * best / len(states)
    if gaps["compiled"] != gaps["python"]:
        raise AssertionError("the compiled truth rollout differs from the Python reference")
    return out


def single_env(steps: int, radar: str = "fmcw_dbf") -> dict[str, float]:
    e = RadarBrakeEnv(scenario="random", radar=radar)
    _warm(e)
    radar_t = _Timer(e.radar_pool.get(0.0), "observe")  # noise offset 0
    radars = [e.radar_pool.get(off) for off in (-3.0, 3.0, 6.0)]
    extra = [_Timer(r, "observe") for r in radars]
    tracker_t = _Timer(e.tracker, "update")
    episodes = 0
    start = _clock()
    e.reset(seed=0)
    for k in range(steps):
        _, _, term, trunc, _ = e.step(_action(k))
        if term or trunc:
            e.reset()
            episodes += 1
    wall = _clock() - start
    radar_s = radar_t.total + sum(t.total for t in extra)
    radar_n = radar_t.calls + sum(t.calls for t in extra)
    rest = wall - radar_s - tracker_t.total
    return {
        "steps": steps,
        "episodes": episodes,
        "steps_per_s": steps / wall,
        "sim_s_per_wall_s": steps * e.dt / wall,
        "radar_ms_per_cycle": 1e3 * radar_s / max(radar_n, 1),
        "tracker_us_per_update": 1e6 * tracker_t.total / max(tracker_t.calls, 1),
        "rest_us_per_step": 1e6 * rest / steps,
        "radar_share": radar_s / wall,
    }


def batched(num_envs: int, steps: int, radar: str = "fmcw_dbf") -> dict[str, float]:
    """``num_envs`` envs stepped together (one radar call per radar instance and step),
    with the wall time split into synthesis, processing, tracker and the rest."""
    venv = BatchedRadarBrakeEnv(num_envs, scenario="random", radar=radar)
    for e in venv.envs[:1]:
        _warm(e)
    venv.reset(seed=0)
    acts = np.full((num_envs, 1), -1.0, np.float32)
    for _ in range(5):
        venv.step_lists(acts)
    pool = venv.envs[0].radar_pool
    radars = [pool.get(off) for off in (-3.0, 0.0, 3.0, 6.0)]
    synth = [_Timer(r, "_synthesize_batch") for r in radars]
    proc = [_Timer(r, "_process_batch") for r in radars]
    trackers = [_Timer(e.tracker, "update") for e in venv.envs]
    start = _clock()
    for k in range(steps):
        acts[:, 0] = _action(k)[0]
        venv.step_lists(acts)
    wall = _clock() - start
    n = steps * num_envs
    split = {"synthesis": sum(t.total for t in synth), "processing": sum(t.total for t in proc),
             "tracker": sum(t.total for t in trackers)}
    split["rest"] = wall - sum(split.values())
    return {"num_envs": num_envs, "steps": n, "steps_per_s": n / wall,
            "sim_s_per_wall_s": n * venv.envs[0].dt / wall,
            "radar_calls_per_step": sum(t.calls for t in proc) / steps,
            "us_per_env_step": {k: 1e6 * v / n for k, v in split.items()},
            "share": {k: v / wall for k, v in split.items()}}


def run(quick: bool = False) -> dict:
    single_steps = 100 if quick else 600
    batch_sizes = (8,) if quick else (8, 32)
    batch_steps = 10 if quick else 60
    one = single_env(single_steps)
    cw = {name: single_env(single_steps, name) for name in ("mfcw", "dual2f")}
    bare = env_only(2000 if quick else 10000)
    rollout = truth_rollout(600 if quick else 3000)
    many = [batched(n, batch_steps) for n in batch_sizes]
    print("RadarBrake-v0 speed (fmcw_dbf radar + Kalman tracker, scenario='random')")
    print(f"  one env: {one['steps_per_s']:8.1f} steps/s  "
          f"({one['steps_per_s'] / SINGLE_TARGET:.3f} x the 2,500 target), "
          f"{one['sim_s_per_wall_s']:.2f} simulated s per wall s")
    print(f"    radar {one['radar_ms_per_cycle']:.2f} ms/cycle ({100 * one['radar_share']:.0f} % "
          f"of the step), tracker {one['tracker_us_per_update']:.0f} us/update, "
          f"rest of the step {one['rest_us_per_step']:.0f} us")
    print(f"  the env itself (no radar work, tracker idle): {bare['steps_per_s']:8.0f} steps/s "
          f"({bare['us_per_step']:.0f} us/step, resets included; "
          f"{bare['sim_s_per_wall_s']:.0f} simulated s per wall s)")
    print(f"  the reward's truth rollout: {rollout['compiled_us_per_call']:.1f} us/call compiled, "
          f"{rollout['python_us_per_call']:.1f} us/call in Python "
          f"({rollout['states']:.0f} recorded states, the same gaps)")
    for name, r in cw.items():
        print(f"  one env, {name} + tracker: {r['steps_per_s']:8.1f} steps/s, radar "
              f"{r['radar_ms_per_cycle']:.2f} ms/cycle, tracker "
              f"{r['tracker_us_per_update']:.0f} us/update, rest {r['rest_us_per_step']:.0f} us")
    print(f"  for comparison, highway-env highway-fast-v0 under PPO: "
          f"{HIGHWAY_FAST_SIM_S_PER_WALL_S:.0f} simulated s per wall s (issue 8, not re-measured)")
    for m in many:
        print(f"  batched x{m['num_envs']:<3d}: {m['steps_per_s']:8.1f} steps/s "
              f"({m['steps_per_s'] / BATCHED_TARGET:.3f} x the 5,000 target), "
              f"{m['sim_s_per_wall_s']:.2f} simulated s per wall s, "
              f"{m['radar_calls_per_step']:.1f} radar calls a step")
        print("    per env step: " + ", ".join(
            f"{k} {m['us_per_env_step'][k]:.0f} us ({100 * m['share'][k]:.0f} %)"
            for k in ("synthesis", "processing", "tracker", "rest")))
    return {
        "single": one,
        "single_vs_target": one["steps_per_s"] / SINGLE_TARGET,
        "env_without_radar": bare,
        "truth_rollout": rollout,
        "cw_single": cw,
        "highway_fast_v0_sim_s_per_wall_s": HIGHWAY_FAST_SIM_S_PER_WALL_S,
        "batched": many,
        "batched_vs_target": max(m["steps_per_s"] for m in many) / BATCHED_TARGET,
    }


if __name__ == "__main__":
    run()
